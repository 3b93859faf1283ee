# Adverse condition alone: laser degradation: weak stretches and gaps
name: adverse_laser_degradation
description: "laser degradation: weak stretches and gaps"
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
  laser_degradation:
    enabled: true
    gaps: 3
    gap_width_mm: 30
    weak: 3
    weak_width_mm: 150
    weak_factor: 0.25
