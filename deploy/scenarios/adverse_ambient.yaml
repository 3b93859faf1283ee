# Adverse condition alone: uneven, variable stray light, stronger at the image centre
name: adverse_ambient
description: "uneven, variable stray light, stronger at the image centre"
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
  ambient:
    enabled: true
    level: 0.3
    edge_ratio: 0.2
    variation: 0.4
    period_s: 2
