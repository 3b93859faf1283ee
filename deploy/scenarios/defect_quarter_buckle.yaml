# Flatness defect: quarter buckles (clean image).
name: defect_quarter_buckle
description: "quarter buckles"
seed: 1
strip:
  head_gap_m: -5
defects:
  - {type: quarter_buckle, iunits: 40, wavelength_mm: 1000, extent: 0.3}
