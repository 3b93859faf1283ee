# Stray-light family (tuning): bright blobs touching the stripe (scale flakes lit by the laser), up to as bright as the stripe.
name: stray_blobs
description: "bright blobs touching the stripe"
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
  stray:
    enabled: true
    lines_per_frame: 0
    blobs_per_frame: 5
    blob_radius_px: 4
    blob_reach_px: 6
    blob_brightness: 1.0
