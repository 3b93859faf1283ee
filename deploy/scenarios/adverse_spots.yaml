# Adverse condition alone: spurious bright spots (scale) and streaks (sparks)
name: adverse_spots
description: "spurious bright spots (scale) and streaks (sparks)"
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
  spots:
    enabled: true
    spots_per_frame: 40
    spot_radius_px: 3
    streaks_per_frame: 6
    streak_length_px: 80
    intensity: 0.9
