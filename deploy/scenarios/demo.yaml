# The main job's emulated strip (./deploy/demo): a 60 m strip with a mix of defects, under every
# adverse condition at moderate strength, running at up to 2.5 m/s (150 m/min). Head after about
# 1 s, tail after about 30 s, then the next strip would follow (the demo ends at --duration).
name: demo
description: "Demo: 60 m strip, centre buckle + wavy edges + tilt, adverse conditions on"
seed: 7
strip:
  width_mm: 1500
  length_m: 60
  head_gap_m: 1.0
  lateral_drift_mm: 20
  lateral_drift_period_s: 20
speed: {initial_mps: 1.0, max_mps: 2.5, accel_mps2: 0.5, hold_s: 1000}
defects:
  - {type: centre_buckle, iunits: 25, wavelength_mm: 1300, extent: 0.4}
  - {type: wavy_edge, side: both, iunits: 35, wavelength_mm: 700, extent: 0.2, phase_deg: 90}
  - {type: tilt, side: left, iunits: 10, wavelength_mm: 1700}
adverse:
  ambient: {enabled: true, level: 0.2}
  noise: {enabled: true}
  specular: {enabled: true}
  spots: {enabled: true}
  laser_degradation: {enabled: true}
