# flatsight-hmi-bridge: example configuration (every key and the register map: docs/modbus.md).
# `flatsight-hmi-bridge --config FILE --print-register-map` prints the map this file gives.

role: server                  # server (the PLC polls the bridge) | client (the bridge writes into
                              # the PLC) | both
origin: plc                   # how the PLC's requests are named on DDS ("plc 10.0.0.20:49152")

server:
  transport: tcp              # tcp | rtu
  bind: 0.0.0.0               # address to listen on; 127.0.0.1: this machine only
  port: 502                   # the Modbus TCP port (502 needs root or CAP_NET_BIND_SERVICE)
  max_clients: 8              # connections served at once (PLC, SCADA, an engineer's tool ...)
  write_allowlist:            # only these client addresses may write (strip data, recorder coil);
    - 127.0.0.1               # everyone else's writes get exception 01 (illegal function)
  unit_id: 1                  # RTU: the bridge's slave address (TCP answers any unit id)
  rtu_writes: true            # RTU: the master may write
  rtu:
    device: ""                # e.g. /dev/ttyS1 (transport rtu)
    baud: 19200
    parity: E                 # N | E | O
    data_bits: 8
    stop_bits: 1

client:                       # used by role client or both
  transport: tcp              # tcp | rtu
  host: 192.168.0.10          # the PLC
  port: 502
  unit_id: 1
  timeout_ms: 500             # one request without an answer in this time: the link is dropped
  reconnect_initial_s: 0.5    # first wait after a failure, doubling up to reconnect_max_s
  reconnect_max_s: 10
  read_commands: true         # read the PLC's plc_* registers and coils every 100 ms
  rtu:
    device: ""
    baud: 19200
    parity: E
    data_bits: 8
    stop_bits: 1

registers:
  format: float32             # float32 (2 registers per value) | int16 (scaled, 1 register)
  word_order: ABCD            # 32-bit values: ABCD high word first | CDAB low word first
  zones: 16                   # zone slots in the block (1..64); the integration's `zones` fill them
  status_address: 0           # heartbeat, status, line speed, strip_data_ack, recorder_state
  profile_address: 100        # sequence_begin ... sequence_end
  command_address: 400        # plc_strip_commit, plc_strip_id, plc_width_mm, plc_thickness_mm
  coil_address: 0             # recorder_record
  addresses: {}               # per field, e.g. {zone_iunits: 150}: later fields of its area follow it

status:
  stale_periods: 2            # stale after this many profile periods without a profile ...
  stale_min_s: 0.5            # ... and never sooner than this
  speed_timeout_s: 1.0        # speed_valid needs a valid speed sample this fresh
  service_silent_s: 3.0       # a service without a health report this long counts as failed

web:                          # the operators' live flatness page (docs/hmi.md)
  enabled: false              # true: serve it
  bind: 127.0.0.1             # address to listen on; 0.0.0.0: every interface (the plant network)
  port: 8080                  # http://HOST:8080/ (0: any free port, printed at start)
  token_file: ""              # recorder start/stop need the token on this file's first line (at least 8
                              # characters; chmod 600); empty (and no `token:`): read only, no buttons
  max_clients: 16             # live pages open at once; more are answered 503
  map_rows: 4000              # profiles of the strip being rolled kept for a page opened mid-strip
  history: 50                 # strips listed in the page's history

archive:                      # the coil archive (SQLite, docs/archive.md); also without the page
  path: ""                    # e.g. /var/lib/flatsight/archive.db; empty: no archive
  retention_days: 90          # strips older than this are deleted (at start and hourly); 0: kept for ever
  queue: 4096                 # profiles and events waiting to be written; beyond it dropped and counted
