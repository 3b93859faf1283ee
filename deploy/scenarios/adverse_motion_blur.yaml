# Adverse condition alone: motion blur from a long exposure at full speed
name: adverse_motion_blur
description: "motion blur from a long exposure at full speed"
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
  motion_blur:
    enabled: true
    exposure_us: 4000
    samples: 6
