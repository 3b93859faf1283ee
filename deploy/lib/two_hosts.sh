# The chain split over two hosts (network namespaces from deploy/lib/netns.sh): acquisition in
# "edge", integration in "control", extraction in either. Shared by deploy/demo --two-hosts and the
# system test system_two_hosts (tests/system/two_hosts_test.sh).
# shellcheck shell=bash
#
#   source deploy/lib/netns.sh; source deploy/lib/two_hosts.sh
#   TH_BIN=build/bin TH_OUT=DIR TH_SCENARIO=FILE TH_FPS=250 TH_WAY=compressed TH_DISCOVERY=multicast
#   netns_setup 1gbit && two_hosts_calibrate && two_hosts_prepare && two_hosts_start && sleep 20 &&
#     two_hosts_stop
#   cat "$TH_OUT/summary.txt"        # key=value lines (below); trap two_hosts_kill + netns_teardown
#
# TH_WAY, how the frames' content crosses the link:
#   raw         frames as grabbed (1280x1024 8-bit: 1.3 MB each)
#   compressed  frames zlib-compressed by the acquisition (frames.encoding: zlib)
#   roi         only the rows of the stripe's search band (plus a margin) of each frame, raw
#               (frames.roi_top/roi_height, chosen from the calibration by th_roi_rows)
#   profiles    the extraction runs in "edge": only strip profiles (and speed) cross
# TH_MAX_MESSAGE: the UDP datagram size instead of two_hosts.xml's 1472 (8972 for jumbo frames).
# TH_BEFORE_SERVICES: a command two_hosts_start runs before it starts the services (unset: none).
# TH_DISCOVERY: multicast (Fast DDS' simple discovery) or server (a discovery server, `fastdds
# discovery`, in "control"; every participant a client of it, no multicast).
#
# summary.txt: frames_per_s (the acquisition's, in its last report before the stop) frames_sent frames_received frames_dropped frames_lost frame_bytes_per_frame
# strip_profiles_published strip_profiles_received speed_sent speed_received flatness_profiles
# profiles_flagged edge_cpu_percent seconds edge_tx_bytes control_tx_bytes edge_qdisc_dropped
# control_qdisc_dropped, and load (uptime's load average at the end).

TH_BIN=${TH_BIN:-}
TH_OUT=${TH_OUT:-}
TH_SCENARIO=${TH_SCENARIO:-}
TH_FPS=${TH_FPS:-250}
TH_WAY=${TH_WAY:-compressed}
TH_DISCOVERY=${TH_DISCOVERY:-multicast}
TH_DOMAIN=${TH_DOMAIN:-0}
TH_SOURCE=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
th_pids=()
th_acq=""
th_ext=""
th_int=""
th_server=""

th_log() { printf '[two-hosts] %s\n' "$*" >&2; }

# Runs CMD in namespace NS with the run's DDS profile and domain.
th_in() {
  local ns=$1
  shift
  ip netns exec "$ns" env FLATSIGHT_DDS_PROFILES="$TH_OUT/dds.xml" FLATSIGHT_DOMAIN="$TH_DOMAIN" "$@"
}
# The same in the background: `th_spawn NS CMD... &` (the subshell becomes CMD, so that $! is its
# pid: signals reach it and its CPU time is read from /proc/$!).
th_spawn() {
  local ns=$1
  shift
  exec ip netns exec "$ns" env FLATSIGHT_DDS_PROFILES="$TH_OUT/dds.xml" FLATSIGHT_DOMAIN="$TH_DOMAIN" "$@"
}

# The emulator's calibration and roll-path stripe in TH_CAL (default TH_OUT/calibration): once for
# several runs of one scenario.
two_hosts_calibrate() {
  TH_CAL=${TH_CAL:-$TH_OUT/calibration}
  mkdir -p "$TH_CAL"
  "$TH_BIN/flatsight" simulate --scenario "$TH_SCENARIO" --frames 1 --out "$TH_CAL" >"$TH_CAL/simulate.log" 2>&1 ||
    { cat "$TH_CAL/simulate.log" >&2; return 1; }
  "$TH_BIN/flatsight" chain --scenario "$TH_SCENARIO" --frames 1 --out "$TH_CAL/roll" >"$TH_CAL/roll-path.log" 2>&1 ||
    { cat "$TH_CAL/roll-path.log" >&2; return 1; }
}

# The configurations and the DDS profile of a run in TH_OUT (after two_hosts_calibrate).
two_hosts_prepare() {
  case "$TH_WAY" in raw|compressed|roi|profiles) ;; *) th_log "unknown way '$TH_WAY' (raw, compressed, roi, profiles)"; return 2 ;; esac
  case "$TH_DISCOVERY" in multicast|server) ;; *) th_log "unknown discovery '$TH_DISCOVERY' (multicast, server)"; return 2 ;; esac
  TH_CAL=${TH_CAL:-$TH_OUT/calibration}
  [ -f "$TH_CAL/calibration.yaml" ] || { th_log "$TH_CAL/calibration.yaml: run two_hosts_calibrate first"; return 1; }
  mkdir -p "$TH_OUT/logs" "$TH_OUT/strips"
  cat >"$TH_OUT/extraction.yaml" <<EXT
calibration: $TH_CAL/calibration.yaml
stripe_params: $TH_CAL/roll/stripe.yaml
EXT
  local encoding=raw roi="" roi_lines=""
  [ "$TH_WAY" = compressed ] && encoding=zlib
  if [ "$TH_WAY" = roi ]; then
    roi=$(th_roi_rows) || return 1
    roi_lines=$(printf '  roi_top: %s\n  roi_height: %s' $roi)
    # shellcheck disable=SC2086
    set -- $roi
    th_log "region of interest: rows $1 to $(($1 + $2 - 1)) of the sensor ($2 rows) sent"
    printf 'roi_top=%s\nroi_height=%s\n' "$1" "$2" >"$TH_OUT/roi.txt"
  fi
  cat >"$TH_OUT/acquisition.yaml" <<ACQ
# The emulated camera at a fixed $TH_FPS frames/s, frames sent $encoding.
emulator:
  scenario: $TH_SCENARIO
  seed: 1
camera:
  source: emulator
  frames_per_m: 0
  rate_hz: $TH_FPS
  max_rate_hz: $TH_FPS
speed:
  source: emulator
frames:
  encoding: $encoding
${roi_lines}
ACQ
  local xml="$TH_SOURCE/deploy/fastdds/two_hosts.xml"
  if [ -n "${TH_MAX_MESSAGE:-}" ]; then
    # Another datagram size (jumbo frames: 8972 with NETNS_MTU=9000).
    sed "s|<maxMessageSize>1472</maxMessageSize>|<maxMessageSize>$TH_MAX_MESSAGE</maxMessageSize>|" "$xml" >"$TH_OUT/base.xml"
    grep -q "<maxMessageSize>$TH_MAX_MESSAGE</maxMessageSize>" "$TH_OUT/base.xml" ||
      { th_log "$xml: no <maxMessageSize>1472</maxMessageSize> to replace"; return 1; }
    xml="$TH_OUT/base.xml"
  fi
  if [ "$TH_DISCOVERY" = multicast ]; then
    cp "$xml" "$TH_OUT/dds.xml"
  else
    # A copy of two_hosts.xml whose default profile is the discovery server's client, with the
    # control namespace's address in place of the 127.0.0.1 the file ships for a server on this host.
    sed -e 's/profile_name="flatsight_two_hosts" is_default_profile="true"/profile_name="flatsight_two_hosts"/' \
        -e 's/profile_name="flatsight_two_hosts_client"/profile_name="flatsight_two_hosts_client" is_default_profile="true"/' \
        -e "s|<address>127.0.0.1</address>|<address>$NETNS_CONTROL_IP</address>|" "$xml" >"$TH_OUT/dds.xml"
    grep -q "flatsight_two_hosts_client\" is_default_profile=\"true\"" "$TH_OUT/dds.xml" &&
      grep -q "<address>$NETNS_CONTROL_IP</address>" "$TH_OUT/dds.xml" ||
      { th_log "$xml: no profile flatsight_two_hosts_client with a server at 127.0.0.1 to point at $NETNS_CONTROL_IP"; return 1; }
  fi
}

# th_roi_rows: "TOP HEIGHT", the sensor rows the extraction searches: from the roll-path stripe
# (TH_CAL/roll/stripe.yaml) up by strip_max_height_px (the global area, 128 unless stripe.yaml sets
# it) and down by roll_search_max_half_px (the local windows, 16), each plus TH_ROI_MARGIN rows
# (16) for the background rows next to a peak, within the image (TH_CAL/calibration.yaml).
th_roi_rows() {
  /usr/bin/python3 - "$TH_CAL/roll/stripe.yaml" "$TH_CAL/calibration.yaml" "${TH_ROI_MARGIN:-16}" <<'PY'
import math, re, sys
stripe = open(sys.argv[1]).read()
cal = open(sys.argv[2]).read()
margin = int(sys.argv[3])
def num(text, key, default=None):
    m = re.search(r"\b" + key + r"\s*:\s*([-+0-9.eE]+)", text)
    if m is None:
        if default is None:
            sys.exit("th_roi_rows: no %s in %s" % (key, sys.argv[2] if text is cal else sys.argv[1]))
        return default
    return float(m.group(1))
m = re.search(r"roll_path\s*:\s*\{([^}]*)\}", stripe)
if m is None:
    sys.exit("th_roi_rows: no roll_path {a, b, c} in " + sys.argv[1])
a, b, c = num(m.group(1), "a"), num(m.group(1), "b"), num(m.group(1), "c")
up = int(num(stripe, "strip_max_height_px", 128))
down = int(num(stripe, "roll_search_max_half_px", 16))
width, height = int(num(cal, "image_width")), int(num(cal, "image_height"))
rows = [(a * x + b) * x + c for x in range(width)]
top = max(0, math.floor(min(rows)) - up - margin)
bottom = min(height, math.ceil(max(rows)) + down + margin + 1)
if bottom <= top:
    sys.exit("th_roi_rows: the roll-path stripe (rows %.1f..%.1f) is outside the image's %d rows" % (min(rows), max(rows), height))
print(top, bottom - top)
PY
}

# th_health NS [SERVICE...]: the last health report of each service seen in NS within 2.5 s (a new
# participant's discovery plus a report period), as JSON lines. Read up to four times until every
# SERVICE named has reported: on a machine with a load of 8 a read sometimes ends before discovery.
th_health() {
  local ns=$1 out="" i s complete
  shift
  for i in 1 2 3 4; do
    out=$(th_in "$ns" "$TH_BIN/flatsight" health --wait 2.5 --json 2>/dev/null) || out=""
    complete=1
    [ -n "$out" ] || complete=0
    for s in "$@"; do
      grep -q "\"service\":\"$s\"" <<<"$out" || complete=0
    done
    [ $complete -eq 1 ] && break
  done
  [ -n "$out" ] && printf '%s\n' "$out"
  return 0
}

# th_counter FILE SERVICE COUNTER: the counter's value in a th_health capture (empty if absent).
th_counter() {
  /usr/bin/python3 - "$@" <<'PY'
import json, sys
value = ""
for line in open(sys.argv[1]):
    try:
        h = json.loads(line)
    except ValueError:
        continue
    if h.get("service") == sys.argv[2] and sys.argv[3] in h.get("counters", {}):
        value = h["counters"][sys.argv[3]]
print(value)
PY
}

# CPU seconds (user + system) the processes PIDS used so far.
th_cpu_s() {
  local ticks=0 p
  for p in "$@"; do
    [ -r "/proc/$p/stat" ] || continue
    ticks=$((ticks + $(awk '{print $14 + $15}' "/proc/$p/stat")))
  done
  awk -v t="$ticks" -v hz="$(getconf CLK_TCK)" 'BEGIN{printf "%.2f", t / hz}'
}

th_alive() {
  local p
  for p in "${th_pids[@]}"; do kill -0 "$p" 2>/dev/null || return 1; done
  return 0
}

two_hosts_start() {
  local ext_ns=$NETNS_CONTROL
  [ "$TH_WAY" = profiles ] && ext_ns=$NETNS_EDGE
  if [ "$TH_DISCOVERY" = server ]; then
    exec_server() { exec ip netns exec "$NETNS_CONTROL" fastdds discovery -i 0 -l "$NETNS_CONTROL_IP" -p 11811; }
    exec_server >"$TH_OUT/logs/discovery-server.log" 2>&1 &
    th_server=$!
    th_pids+=("$th_server")
  fi
  # TH_BEFORE_SERVICES: a command run here (after the discovery server, before the services), to
  # start further peers (operator tools, a recorder) that must see the chain's first samples.
  if [ -n "${TH_BEFORE_SERVICES:-}" ]; then
    $TH_BEFORE_SERVICES || { th_log "$TH_BEFORE_SERVICES failed"; return 1; }
  fi
  th_spawn "$NETNS_CONTROL" "$TH_BIN/flatsight-integration" --config "$TH_SOURCE/deploy/config/integration.yaml" \
    --out "$TH_OUT/strips" --calibration "$TH_CAL/calibration.yaml" >"$TH_OUT/logs/integration.log" 2>&1 &
  th_int=$!
  th_pids+=("$th_int")
  th_spawn "$ext_ns" "$TH_BIN/flatsight-extraction" --config "$TH_OUT/extraction.yaml" >"$TH_OUT/logs/extraction.log" 2>&1 &
  th_ext=$!
  th_pids+=("$th_ext")
  # The camera starts once the extraction's profiles reach the integration (the link is up).
  local deadline=$(($(date +%s) + 40))
  until th_health "$NETNS_CONTROL" | grep -q '"strip_profiles_writers":[1-9]'; do
    th_alive || { th_log "a service stopped; see $TH_OUT/logs/"; return 1; }
    [ "$(date +%s)" -ge "$deadline" ] && { th_log "no link extraction -> integration after 40 s"; return 1; }
  done
  th_spawn "$NETNS_EDGE" "$TH_BIN/flatsight-acquisition" --config "$TH_OUT/acquisition.yaml" --wait-for-readers 30 \
    >"$TH_OUT/logs/acquisition.log" 2>&1 &
  th_acq=$!
  th_pids+=("$th_acq")
  # Counted from the first frame: the edge's CPU and the link's bytes.
  deadline=$(($(date +%s) + 40))
  until grep -q "camera .* connected" "$TH_OUT/logs/acquisition.log" 2>/dev/null; do
    th_alive || { th_log "a service stopped; see $TH_OUT/logs/"; return 1; }
    [ "$(date +%s)" -ge "$deadline" ] && { th_log "the camera did not start within 40 s"; return 1; }
    sleep 0.2
  done
  th_t0=$(date +%s.%N)
  th_edge_pids=("$th_acq")
  [ "$TH_WAY" = profiles ] && th_edge_pids+=("$th_ext")
  th_cpu0=$(th_cpu_s "${th_edge_pids[@]}")
  th_link0=$(netns_counters)
  th_log "running: acquisition in edge at $TH_FPS frames/s ($TH_WAY), extraction in $([ "$TH_WAY" = profiles ] && echo edge || echo control), integration in control, discovery $TH_DISCOVERY"
}

# Stops upstream first, each stage after what it read has drained, and writes summary.txt.
two_hosts_stop() {
  local s="$TH_OUT/summary.txt"
  th_health "$NETNS_CONTROL" acquisition extraction integration >"$TH_OUT/health-running.json"
  local cpu1 t1 link1
  cpu1=$(th_cpu_s "${th_edge_pids[@]}")
  t1=$(date +%s.%N)
  link1=$(netns_counters)
  kill -TERM "$th_acq" 2>/dev/null; wait "$th_acq" 2>/dev/null || true
  sleep 1.5
  th_health "$NETNS_CONTROL" extraction >"$TH_OUT/health-drained.json"
  kill -TERM "$th_ext" 2>/dev/null; wait "$th_ext" 2>/dev/null || true
  sleep 1.5
  th_health "$NETNS_CONTROL" integration >"$TH_OUT/health-end.json"
  kill -TERM "$th_int" 2>/dev/null; wait "$th_int" 2>/dev/null || true
  if [ -n "$th_server" ]; then kill -TERM "$th_server" 2>/dev/null; wait "$th_server" 2>/dev/null || true; fi
  th_pids=()
  local sent speed_sent frames bytes rate received dropped published sp_received sp_dropped sp_in speed_dropped flat flagged
  sent=$(sed -n 's/.*acquisition: \([0-9]*\) frames, \([0-9]*\) speed samples.*/\1/p' "$TH_OUT/logs/acquisition.log")
  speed_sent=$(sed -n 's/.*acquisition: \([0-9]*\) frames, \([0-9]*\) speed samples.*/\2/p' "$TH_OUT/logs/acquisition.log")
  frames=$(th_counter "$TH_OUT/health-running.json" acquisition frames)
  bytes=$(th_counter "$TH_OUT/health-running.json" acquisition frame_bytes)
  rate=$(th_counter "$TH_OUT/health-running.json" acquisition frames_per_s)
  received=$(th_counter "$TH_OUT/health-drained.json" extraction frames_received)
  dropped=$(th_counter "$TH_OUT/health-drained.json" extraction frames_dropped)
  published=$(sed -n 's/.*stopping (\([0-9]*\) profiles published.*/\1/p' "$TH_OUT/logs/extraction.log")
  sp_received=$(th_counter "$TH_OUT/health-end.json" integration strip_profiles_received)
  sp_dropped=$(th_counter "$TH_OUT/health-end.json" integration strip_profiles_dropped)
  sp_in=$(th_counter "$TH_OUT/health-end.json" integration speed_received)
  speed_dropped=$(th_counter "$TH_OUT/health-end.json" integration speed_dropped)
  flat=$(th_counter "$TH_OUT/health-end.json" integration profiles_published)
  flagged=$(th_counter "$TH_OUT/health-end.json" integration profiles_flagged)
  {
    echo "way=$TH_WAY"
    echo "discovery=$TH_DISCOVERY"
    echo "fps=$TH_FPS"
    echo "frames_per_s=${rate:-}"
    echo "frames_sent=${sent:-}"
    echo "frames_received=${received:-}"
    echo "frames_dropped=${dropped:-}"
    [ -n "$sent" ] && [ -n "$received" ] && echo "frames_lost=$((sent - received))"
    [ -n "$frames" ] && [ -n "$bytes" ] && [ "$frames" -gt 0 ] && echo "frame_bytes_per_frame=$((bytes / frames))"
    echo "strip_profiles_published=${published:-}"
    echo "strip_profiles_received=${sp_received:-}"
    echo "strip_profiles_dropped=${sp_dropped:-}"
    echo "speed_sent=${speed_sent:-}"
    echo "speed_received=${sp_in:-}"
    echo "speed_dropped=${speed_dropped:-}"
    echo "flatness_profiles=${flat:-}"
    echo "profiles_flagged=${flagged:-}"
    awk -v c0="$th_cpu0" -v c1="$cpu1" -v t0="$th_t0" -v t1="$t1" \
      'BEGIN{printf "seconds=%.1f\nedge_cpu_percent=%.0f\n", t1 - t0, 100 * (c1 - c0) / (t1 - t0)}'
    # Bytes and packets over the link while frames flowed (tx of each end = rx of the other).
    local k
    for k in edge_tx_bytes edge_tx_packets control_tx_bytes control_tx_packets edge_qdisc_dropped control_qdisc_dropped; do
      awk -v k="$k" -v a="$th_link0" -v b="$link1" 'BEGIN{
        n = split(a, x, " "); for (i = 1; i <= n; i++) { split(x[i], kv, "="); v0[kv[1]] = kv[2] }
        n = split(b, y, " "); for (i = 1; i <= n; i++) { split(y[i], kv, "="); v1[kv[1]] = kv[2] }
        printf "%s=%d\n", k, v1[k] - v0[k] }'
    done
    echo "load=$(uptime | sed 's/.*load average: //')"
  } >"$s"
}

# Kills whatever two_hosts_start left running (for traps).
two_hosts_kill() {
  local p
  for p in "${th_pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${th_pids[@]}"; do wait "$p" 2>/dev/null || true; done
  th_pids=()
}

# th_get KEY: a value of summary.txt.
th_get() { sed -n "s/^$1=//p" "$TH_OUT/summary.txt"; }
