# Flatness defect: herringbone: uniform waves with chevron crests (clean image).
name: defect_herringbone
description: "herringbone: uniform waves with chevron crests"
seed: 1
strip:
  head_gap_m: -5
defects:
  - {type: herringbone, iunits: 30, wavelength_mm: 700, chevron_angle_deg: 30}
