# Adverse condition alone: specular reflections: secondary stripes
name: adverse_specular
description: "specular reflections: secondary stripes"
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
  specular:
    enabled: true
    count: 3
    intensity: 0.5
    offset_px: 50
    span: 0.35
