# Flatness defect: centre buckle (clean image).
name: defect_centre_buckle
description: "centre buckle"
seed: 1
strip:
  head_gap_m: -5
defects:
  - {type: centre_buckle, iunits: 40, wavelength_mm: 1200, extent: 0.5}
