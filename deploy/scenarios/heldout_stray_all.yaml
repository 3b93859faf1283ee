# Stray-light family HELD OUT from tuning: every stray-light kind (slanted and dashed segments included) with the emulator's older conditions (spots, sparks, haze, specular reflections, motion blur), laser gaps, a saturated wide stripe and noise. Never looked at while tuning the extraction.
name: heldout_stray_all
description: "held out: every stray-light kind with every older adverse condition"
seed: 1
strip:
  head_gap_m: -5
defects:
  - type: wavy_edge
    side: both
    iunits: 25
    wavelength_mm: 900
    extent: 0.25
laser:
  stripe_sigma_px: 1.5
adverse:
  ambient: {enabled: true, level: 0.2, edge_ratio: 0.25, variation: 0.4, period_s: 2}
  noise: {enabled: true, read: 0.01, shot: 0.003}
  saturation: {enabled: true, gain: 3}
  specular: {enabled: true, count: 2, intensity: 0.4, offset_px: 45, span: 0.3}
  spots: {enabled: true, spots_per_frame: 20, spot_radius_px: 2.5, streaks_per_frame: 3, streak_length_px: 60, intensity: 0.8}
  haze: {enabled: true, attenuation: 0.4, glow: 0.1, glow_sigma_px: 14, cloud_size_mm: 350, drift_mps: 0.4}
  laser_degradation: {enabled: true, gaps: 3, gap_width_mm: 30, weak: 2, weak_width_mm: 150, weak_factor: 0.3}
  motion_blur: {enabled: true, exposure_us: 1500, samples: 4}
  stray:
    enabled: true
    lines_per_frame: 5
    line_length_px: 180
    line_offset_min_px: 4
    line_offset_max_px: 35
    line_sigma_px: 0.7
    line_above_fraction: 0.6
    line_brightness: 1.0
    line_slant_deg: 3
    line_dash_fraction: 0.3
    specular_per_frame: 1
    specular_offset_min_px: 10
    specular_offset_max_px: 35
    specular_brightness: 0.9
    blobs_per_frame: 3
    blob_radius_px: 5
    blob_brightness: 1.0
