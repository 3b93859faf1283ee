# Flatness defect: flat strip (clean image).
name: defect_flat
description: "flat strip"
seed: 1
strip:
  head_gap_m: -5
defects:
  []
