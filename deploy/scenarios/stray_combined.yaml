# Stray-light family (tuning): every stray-light kind at once on a wide saturated stripe with laser gaps, weak stretches, sensor noise and ambient light.
name: stray_combined
description: "stray lines, specular stripes, blobs, gaps, saturated wide stripe, noise"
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
  stripe_sigma_px: 1.6
adverse:
  ambient: {enabled: true, level: 0.15, edge_ratio: 0.3, variation: 0.3, period_s: 2}
  noise: {enabled: true, read: 0.008, shot: 0.002}
  saturation: {enabled: true, gain: 3}
  laser_degradation: {enabled: true, gaps: 3, gap_width_mm: 25, weak: 2, weak_width_mm: 150, weak_factor: 0.3}
  stray:
    enabled: true
    lines_per_frame: 5
    line_length_px: 160
    line_offset_min_px: 4
    line_offset_max_px: 40
    line_above_fraction: 0.7
    line_brightness: 1.0
    specular_per_frame: 1
    specular_brightness: 0.8
    blobs_per_frame: 3
    blob_brightness: 0.9
