# Stray-light family (tuning): thin segments parallel to the stripe at its brightness, above and below it, on a saturated stripe. Placement, length, offset, side and brightness are drawn per frame.
name: stray_lines
description: "thin bright segments parallel to the stripe, above and below, saturated stripe"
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
  saturation: {enabled: true, gain: 3}
  stray:
    enabled: true
    lines_per_frame: 4
    line_length_px: 160
    line_offset_min_px: 4
    line_offset_max_px: 40
    line_sigma_px: 0.6
    line_above_fraction: 0.7
    line_brightness: 1.0
