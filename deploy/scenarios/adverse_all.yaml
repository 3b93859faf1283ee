# All adverse conditions together, at the levels of the single-condition scenarios (a little
# milder), on a strip with wavy edges.
name: adverse_all
description: "All adverse conditions together"
seed: 1
strip:
  head_gap_m: -5
defects:
  - type: wavy_edge
    side: both
    iunits: 25
    wavelength_mm: 900
    extent: 0.25
adverse:
  ambient: {enabled: true, level: 0.25, edge_ratio: 0.2, variation: 0.4, period_s: 2}
  noise: {enabled: true, read: 0.012, shot: 0.003}
  saturation: {enabled: true, gain: 2}
  specular: {enabled: true, count: 2, intensity: 0.4, offset_px: 45, span: 0.3}
  spots: {enabled: true, spots_per_frame: 25, spot_radius_px: 2.5, streaks_per_frame: 4, streak_length_px: 60, intensity: 0.8}
  haze: {enabled: true, attenuation: 0.5, glow: 0.15, glow_sigma_px: 14, cloud_size_mm: 350, drift_mps: 0.4}
  laser_degradation: {enabled: true, gaps: 3, gap_width_mm: 25, weak: 2, weak_width_mm: 150, weak_factor: 0.3}
  motion_blur: {enabled: true, exposure_us: 2000, samples: 4}
