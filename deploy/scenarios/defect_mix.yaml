# Flatness defect: mix: centre buckle, wavy edges and a little tilt (clean image).
name: defect_mix
description: "mix: centre buckle, wavy edges and a little tilt"
seed: 1
strip:
  head_gap_m: -5
defects:
  - {type: centre_buckle, iunits: 25, wavelength_mm: 1300, extent: 0.4}
  - {type: wavy_edge, side: both, iunits: 35, wavelength_mm: 700, extent: 0.2, phase_deg: 90}
  - {type: tilt, side: left, iunits: 10, wavelength_mm: 1700}
