# A short strip: frames with the roll path only, the head arriving, the strip, the tail leaving.
name: head_tail
description: "Short strip: head and tail pass within the run"
seed: 1
camera: {frames: 200, frame_rate_hz: 40}
strip: {length_m: 4, head_gap_m: 1.0}
speed: {initial_mps: 1.5, max_mps: 1.5, hold_s: 1000}
defects:
  - {type: centre_buckle, iunits: 30, wavelength_mm: 1000, extent: 0.5}
integration: {length_m: 1.0, step_m: 1.0}
