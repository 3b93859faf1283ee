# Flatness defect: bad leveling: I-units rising linearly to the right edge (clean image).
name: defect_tilt
description: "bad leveling: I-units rising linearly to the right edge"
seed: 1
strip:
  head_gap_m: -5
defects:
  - {type: tilt, side: right, iunits: 40, wavelength_mm: 1200}
