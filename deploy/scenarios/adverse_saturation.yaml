# Adverse condition alone: laser brighter than the sensor range: flat-topped stripe
name: adverse_saturation
description: "laser brighter than the sensor range: flat-topped stripe"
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
  saturation:
    enabled: true
    gain: 4
