# Stray-light family (tuning): strong second (specular) stripes following the stripe a few to tens of pixels away, mostly below it, as bright as the stripe or nearly.
name: stray_specular
description: "strong second specular stripes following the stripe"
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
  stray:
    enabled: true
    lines_per_frame: 0
    specular_per_frame: 1.5
    specular_offset_min_px: 8
    specular_offset_max_px: 40
    specular_brightness: 0.8
    specular_span: 0.3
