# Flatness defect: wavy edge on the left side (clean image).
name: defect_wavy_edge_left
description: "wavy edge on the left side"
seed: 1
strip:
  head_gap_m: -5
defects:
  - {type: wavy_edge, side: left, iunits: 40, wavelength_mm: 800, extent: 0.25}
