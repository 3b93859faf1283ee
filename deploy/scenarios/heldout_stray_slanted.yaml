# Stray-light family HELD OUT from tuning: dashed and slanted segments (up to 4 degrees to the stripe, so some cross near it), longer and closer, above and below, on a saturated wide stripe. Never looked at while tuning the extraction.
name: heldout_stray_slanted
description: "held out: dashed, slanted stray segments close to a saturated wide stripe"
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
  stripe_sigma_px: 1.8
adverse:
  saturation: {enabled: true, gain: 4}
  stray:
    enabled: true
    lines_per_frame: 5
    line_length_px: 220
    line_offset_min_px: 5
    line_offset_max_px: 30
    line_sigma_px: 0.8
    line_above_fraction: 0.6
    line_brightness: 1.1
    line_slant_deg: 4
    line_dash_fraction: 0.5
