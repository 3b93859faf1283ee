# flatsight-acquisition: example configuration (every key and its default: docs/acquisition.md).
# Relative paths are taken from this file's directory.

emulator:                     # used by camera.source and speed.source "emulator"
  scenario: ../scenarios/clean.yaml
  seed: 1

camera:
  source: emulator            # emulator | aravis | video | recording
  frames_per_m: 20            # profiles per metre of strip; 0: fixed rate_hz
  rate_hz: 40                 # fixed rate, and the rate until the first valid speed
  min_rate_hz: 5              # the camera's range (narrowed further by what the device accepts)
  max_rate_hz: 250
  rate_tolerance: 0.02        # re-program the camera when the wanted rate moves by more than 2 %
  grab_timeout_ms: 1000
  lost_after_s: 3.0           # no frame for this long: the camera is taken as lost and reopened
  reconnect_initial_s: 0.5    # first retry delay, doubling up to reconnect_max_s
  reconnect_max_s: 8.0
  aravis:
    device: ""                # Aravis device id or IP address ("127.0.0.1"); empty: the first found
    pixel_format: Mono8       # Mono8 | Mono10 | Mono12 | Mono16; "": leave the camera's
    exposure_us: 0            # 0: leave the camera's
    buffers: 8
    packet_size: 0            # 0: automatic
  video:
    device: "0"               # device number, file path or URL
    loop: true                # a file starts again at its end
    bits_per_pixel: 8         # significant bits of 16-bit sources
  recording:                  # camera.source "recording": a recording played as the camera
    file: ""                  # the recording (MCAP), e.g. /var/lib/flatsight/recordings/coil.mcap
    rate: 1                   # a factor on the recorded timing, or max (as fast as the chain takes them)
    loop: false               # start again at the end
    flow_window: 2            # rate max: frames without their strip profile before the next waits; 0: none
    credit_timeout_s: 2.0     # rate max: the longest wait for a frame's strip profile

speed:
  source: emulator            # emulator | modbus | none | recording
  poll_hz: 50
  modbus:
    host: 127.0.0.1
    port: 502
    unit_id: 1
    table: holding            # holding (function 3) | input (function 4)
    address: 0                # zero-based register address
    format: uint16            # uint16 | int16 | uint32 | int32 | float32
    word_order: big           # 32-bit values: big = high word first
    scale: 0.001              # speed_mps = raw * scale + offset (here: the register holds mm/s)
    offset: 0.0
    timeout_ms: 200
    max_speed_mps: 10.0       # larger |speed| is implausible: valid = false
  recording:
    file: ""                  # speed.source "recording"; empty: camera.recording.file

frames:
  encoding: raw               # raw | zlib (each frame's pixels one zlib stream, for a narrow link)
  zlib_level: 1               # ISA-L's level 0..3
  roi_top: 0                  # region of interest: first sensor row sent (Frame.row_offset)
  roi_height: 0               # rows sent from roi_top; 0: every row (a full frame)

health:
  period_ms: 1000
