# Adverse condition alone: sensor read and shot noise
name: adverse_noise
description: "sensor read and shot noise"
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
  noise:
    enabled: true
    read: 0.02
    shot: 0.004
