# Adverse condition alone: steam and smoke: attenuation in drifting clouds and a glow around the stripe
name: adverse_haze
description: "steam and smoke: attenuation in drifting clouds and a glow around the stripe"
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
  haze:
    enabled: true
    attenuation: 0.7
    glow: 0.2
    glow_sigma_px: 14
    cloud_size_mm: 350
    drift_mps: 0.4
