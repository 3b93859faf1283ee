# Clean conditions: no adverse condition, a moderate centre buckle, the strip head arriving
# after about 0.8 s. Every key not given here takes its default (see docs/simulator.md).
name: clean
description: "Clean image, centre buckle of 20 I-units, head arriving early in the run"
seed: 1
strip:
  width_mm: 1500
  thickness_mm: 2
  length_m: 200
  head_gap_m: 0.5
defects:
  - type: centre_buckle
    iunits: 20
    wavelength_mm: 1000
    extent: 0.5
