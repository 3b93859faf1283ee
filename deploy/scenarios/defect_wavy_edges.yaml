# Flatness defect: wavy edges on both sides (clean image).
name: defect_wavy_edges
description: "wavy edges on both sides"
seed: 1
strip:
  head_gap_m: -5
defects:
  - {type: wavy_edge, side: both, iunits: 40, wavelength_mm: 800, extent: 0.25}
