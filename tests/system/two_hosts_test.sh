#!/bin/bash
# system_two_hosts: the edge box and the control PC as two network namespaces joined by a veth pair
# rate-limited to 1 Gbit/s (tc tbf), UDP only (deploy/fastdds/two_hosts.xml), the services as real
# processes in their namespace (deploy/lib/netns.sh, deploy/lib/two_hosts.sh).
#   two_hosts_test.sh BIN_DIR SOURCE_DIR
# 1. Frames cross: acquisition in "edge" sending zlib-compressed frames at TWO_HOSTS_FPS
#    (default 50), extraction and integration in "control", multicast discovery: no frame lost,
#    every strip profile and speed sample delivered, flatness profiles out.
# 2. The discovery server variant (fastdds discovery in "control", every participant its client, no
#    multicast) with the extraction on the edge, and 5 % of the packets dropped on each side (nftables
#    numgen): every reliable topic crosses and loses nothing. Edge -> control: strip profiles and
#    speed (the integration's counts against the extraction's and acquisition's), recorder commands
#    (`flatsight record start/stop` run in "edge", a flatsight-recorder in "control" recording the
#    strip profiles and speed: each command answered by a status carrying its command_id, the
#    recording made and whole). Control -> edge: flatness profiles and strip events (the
#    integration's own counts against `flatsight echo` subscribers in "edge", exactly equal).
# 3. Frames cross again, as a region of interest of rows (the stripe's search band plus a margin,
#    frames.roi_top/roi_height), and the link is cut for 5 s (veth down, up): the ROI frames give
#    strip profiles (none refused), the frames lost are counted by the extraction and flagged in
#    the flatness profiles, and the chain resumes by itself.
# TWO_HOSTS_FPS (default 50) and TWO_HOSTS_STEPS (default "frames loss cut") for runs by hand.
# Skips (77) where network namespaces cannot be made (not root, no CAP_SYS_ADMIN, no veth), or
# without nft for step 2 (the other steps run).
set -uo pipefail
bin=$(cd "${1:?usage: two_hosts_test.sh BIN_DIR SOURCE_DIR}" && pwd)
source_dir=$(cd "${2:?usage: two_hosts_test.sh BIN_DIR SOURCE_DIR}" && pwd)
source "$source_dir/deploy/lib/netns.sh"
source "$source_dir/deploy/lib/two_hosts.sh"
fps=${TWO_HOSTS_FPS:-50}
steps=" ${TWO_HOSTS_STEPS:-frames loss cut} "  # a subset, to run one step by hand
failures=0
peer_pids=()  # step 2's further peers (loss_peers)
fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }
check_eq() {  # NAME GOT WANTED
  if [ -z "$2" ] || [ "$2" != "$3" ]; then fail "$1: got '${2}', expected '$3'"; else echo "ok: $1 = $2"; fi
}
check_gt() {  # NAME GOT MIN: GOT > MIN
  if [ -z "$2" ] || [ "$2" -le "$3" ]; then fail "$1: got '${2}', expected more than $3"; else echo "ok: $1 = $2 (> $3)"; fi
}

if ! why=$(netns_check); then
  echo "SKIP: network namespaces cannot be made here: $why"
  exit 77
fi
work=$(mktemp -d /tmp/flatsight-two-hosts-XXXXXX)
cleanup() {
  peers_stop
  two_hosts_kill
  netns_teardown
  if [ $failures -eq 0 ]; then rm -rf "$work"; else echo "logs kept in $work" >&2; fi
}
trap cleanup EXIT
trap 'exit 130' INT TERM

netns_setup 1gbit || { echo "FAIL: netns_setup"; exit 1; }
TH_BIN=$bin
TH_SCENARIO=$source_dir/deploy/scenarios/demo.yaml
TH_FPS=$fps
TH_CAL=$work/calibration
TH_OUT=$work
two_hosts_calibrate || exit 1

run() {  # NAME WAY DISCOVERY: prepares and starts a run in $work/NAME
  TH_OUT=$work/$1
  TH_WAY=$2
  TH_DISCOVERY=$3
  echo "== $1: $2 over the link, discovery $3, $TH_FPS frames/s ($(date +%T), load $(uptime | sed 's/.*load average: //'))"
  two_hosts_prepare && two_hosts_start
}
show() { sed 's/^/  /' "$TH_OUT/summary.txt"; }

# Step 2's further peers: an operator's subscribers in "edge" for the flatness profiles and strip
# events, a recorder in "control" (strip profiles and speed, commanded from "edge").
loss_peers() {
  mkdir -p "$TH_OUT/recordings"
  cat >"$TH_OUT/recorder.yaml" <<REC
recordings_dir: $TH_OUT/recordings
topics: [flatsight/strip_profiles, flatsight/speed]
min_free_mb: 64
REC
  th_spawn "$NETNS_EDGE" "$TH_BIN/flatsight" echo flatsight/flatness_profiles \
    >"$TH_OUT/edge-flatness.jsonl" 2>"$TH_OUT/logs/echo-flatness.log" &
  peer_pids+=($!)
  th_spawn "$NETNS_EDGE" "$TH_BIN/flatsight" echo flatsight/strip_events \
    >"$TH_OUT/edge-events.jsonl" 2>"$TH_OUT/logs/echo-events.log" &
  peer_pids+=($!)
  th_spawn "$NETNS_CONTROL" "$TH_BIN/flatsight-recorder" --config "$TH_OUT/recorder.yaml" \
    >"$TH_OUT/logs/recorder.log" 2>&1 &
  peer_pids+=($!)
}
peers_stop() {
  local p
  for p in "${peer_pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${peer_pids[@]}"; do wait "$p" 2>/dev/null || true; done
  peer_pids=()
}
json_field() {  # FILE KEY: a top-level value of the one JSON object in FILE (empty if absent)
  /usr/bin/python3 -c 'import json, sys
try:
    v = json.load(open(sys.argv[1])).get(sys.argv[2], "")
except (OSError, ValueError):
    v = ""
print(v)' "$1" "$2"
}

# 1. Frames cross, compressed.
if [[ $steps != *" frames "* ]]; then
  :
elif run frames compressed multicast; then
  sleep 8
  two_hosts_stop
  show
  # Lost: a gap in the frames' sequence seen by the extraction (DDS' lost samples) or a frame
  # dropped from its queue. The last frame published when the acquisition is stopped may still be
  # in its writer's queue and never leave: sent - received may be 1 (at the end, not a gap).
  check_eq "frames lost (sequence gaps and queue drops at the extraction)" "$(th_get frames_dropped)" 0
  lost=$(th_get frames_lost)
  if [ -n "$lost" ] && [ "$lost" -le 1 ] && [ "$lost" -ge 0 ]; then echo "ok: frames sent - received = $lost"; else
    fail "frames sent - received: got '$lost', expected 0 (or 1, the frame in flight at the stop)"; fi
  check_gt "frames received" "$(th_get frames_received)" $((fps * 4))
  check_eq "strip profiles received" "$(th_get strip_profiles_received)" "$(th_get strip_profiles_published)"
  check_eq "speed samples received" "$(th_get speed_received)" "$(th_get speed_sent)"
  check_gt "flatness profiles" "$(th_get flatness_profiles)" 0
  bpf=$(th_get frame_bytes_per_frame)
  check_gt "bytes per frame (compressed)" "$bpf" 0
  [ -n "$bpf" ] && [ "$bpf" -lt $((1280 * 1024)) ] || fail "compressed frames of $bpf bytes are not smaller than raw"
  # The frames went over the veth (not through shared memory or data sharing past the link).
  wire=$(th_get edge_tx_bytes)
  received=$(th_get frames_received)
  if [ -n "$bpf" ] && [ -n "$wire" ] && [ -n "$received" ] && [ "$wire" -ge $((bpf * received * 9 / 10)) ]; then
    echo "ok: $wire bytes over the link from the edge for $received frames of $bpf bytes"
  else
    fail "only '$wire' bytes over the link from the edge for '$received' frames of '$bpf' bytes"
  fi
else
  fail "the frames run did not start"
  two_hosts_kill
fi

# 2. Discovery server, extraction on the edge, 5 % loss each way.
if [[ $steps != *" loss "* ]]; then
  :
elif ! command -v nft >/dev/null; then
  echo "SKIP (step 2 only): nft not installed (Debian package nftables)"
elif TH_BEFORE_SERVICES=loss_peers run loss profiles server; then
  netns_loss 5 || fail "nftables refused the loss rule"
  sleep 1
  # The operator on the edge box commands the recorder on the control PC over the lossy link.
  t0=$(date +%s.%N)
  th_in "$NETNS_EDGE" "$TH_BIN/flatsight" record start --name loss --json --timeout 15 --origin test@edge \
    >"$TH_OUT/record-start.json" 2>"$TH_OUT/logs/record-start.log"
  start_rc=$?
  t1=$(date +%s.%N)
  sleep 4
  t2=$(date +%s.%N)
  th_in "$NETNS_EDGE" "$TH_BIN/flatsight" record stop --json --timeout 15 --origin test@edge \
    >"$TH_OUT/record-stop.json" 2>"$TH_OUT/logs/record-stop.log"
  stop_rc=$?
  t3=$(date +%s.%N)
  sleep 1
  dropped=$(netns_loss_dropped)
  netns_loss_off
  two_hosts_stop
  # The integration has stopped: what it published has reached the edge's readers, or never will.
  sleep 1
  peers_stop
  show
  echo "  packets dropped by the loss rules: $dropped"
  check_gt "packets dropped by the 5 % loss" "$dropped" 0
  check_gt "strip profiles published" "$(th_get strip_profiles_published)" $((fps * 4))
  check_eq "strip profiles received at 5 % loss" "$(th_get strip_profiles_received)" "$(th_get strip_profiles_published)"
  check_eq "strip profiles dropped" "$(th_get strip_profiles_dropped)" 0
  check_eq "speed samples received at 5 % loss" "$(th_get speed_received)" "$(th_get speed_sent)"
  # Flatness profiles and strip events cross back: the integration's counts against the edge's.
  # The integration's own counts, from its log: its last words (profiles published) and a line per
  # event it wrote (head in, tail out; a tail may be written as it stops, after its last report).
  flat=$(sed -n 's/.*stopping (\([0-9]*\) profiles published.*/\1/p' "$TH_OUT/logs/integration.log")
  events=$(grep -c -E '^strip .* (head in|tail out)' "$TH_OUT/logs/integration.log")
  check_eq "flatness profiles in the integration's last report and at its stop" "$(th_get flatness_profiles)" "$flat"
  check_gt "flatness profiles" "$flat" 0
  check_gt "strip events" "$events" 0
  check_eq "flatness profiles received in edge at 5 % loss" "$(grep -c '^{' "$TH_OUT/edge-flatness.jsonl")" "$flat"
  check_eq "strip events received in edge at 5 % loss" "$(grep -c '^{' "$TH_OUT/edge-events.jsonl")" "$events"
  # Each command answered by a status carrying its command_id (flatsight record exits 1 otherwise).
  check_eq "record start answered (exit status)" "$start_rc" 0
  check_eq "record stop answered (exit status)" "$stop_rc" 0
  awk -v a="$t0" -v b="$t1" -v c="$t2" -v d="$t3" \
    'BEGIN{printf "  record start answered in %.1f s, record stop in %.1f s (a new participant each)\n", b - a, d - c}'
  id_start=$(json_field "$TH_OUT/record-start.json" command_id)
  id_stop=$(json_field "$TH_OUT/record-stop.json" command_id)
  check_gt "command_id of the status answering start" "${id_start:-0}" 0
  check_gt "command_id of the status answering stop" "${id_stop:-0}" 0
  [ "$id_start" != "$id_stop" ] || fail "start and stop answered with the same command_id '$id_start'"
  check_eq "recorder state after start" "$(json_field "$TH_OUT/record-start.json" state)" RECORDING
  check_eq "recorder state after stop" "$(json_field "$TH_OUT/record-stop.json" state)" IDLE
  file=$(json_field "$TH_OUT/record-stop.json" file)
  messages=$(json_field "$TH_OUT/record-stop.json" messages)
  check_gt "messages recorded (strip profiles and speed from the edge)" "$messages" $((fps * 2))
  if [ -n "$file" ] && [ -f "$file" ] && [ "$(dirname "$file")" = "$TH_OUT/recordings" ] &&
    "$TH_BIN/flatsight" recording check "$file" >"$TH_OUT/logs/recording-check.log" 2>&1; then
    echo "ok: recording $file made and whole"
  else
    fail "recording '$file' missing or damaged in $TH_OUT/recordings (see $TH_OUT/logs/recording-check.log)"
  fi
  grep -q "discovery server" "$work/loss/logs/discovery-server.log" 2>/dev/null ||
    grep -qi "server" "$work/loss/logs/discovery-server.log" || fail "the discovery server did not run"
else
  fail "the loss run did not start"
  two_hosts_kill
  peers_stop
fi

# 3. A 5 s cut with frames crossing as rows of interest.
if [[ $steps != *" cut "* ]]; then
  :
elif run cut roi multicast; then
  sleep 3
  th_health "$NETNS_CONTROL" extraction integration >"$TH_OUT/health-before-cut.json"
  echo "  cutting the link for 5 s"
  netns_cut 5
  sleep 3
  th_health "$NETNS_CONTROL" extraction integration >"$TH_OUT/health-after-cut-1.json"
  sleep 1
  th_health "$NETNS_CONTROL" extraction integration >"$TH_OUT/health-after-cut-2.json"
  for f in before-cut after-cut-1 after-cut-2; do
    [ -s "$TH_OUT/health-$f.json" ] || fail "no health report read in the control namespace ($f)"
  done
  r1=$(th_counter "$TH_OUT/health-after-cut-1.json" extraction frames_received)
  r2=$(th_counter "$TH_OUT/health-after-cut-2.json" extraction frames_received)
  p1=$(th_counter "$TH_OUT/health-after-cut-1.json" integration strip_profiles_received)
  p2=$(th_counter "$TH_OUT/health-after-cut-2.json" integration strip_profiles_received)
  two_hosts_stop
  show
  if [ -n "$r1" ] && [ -n "$r2" ] && [ -n "$p1" ] && [ -n "$p2" ]; then
    check_gt "frames received between two reports after the link came back (about 5 s apart)" "$((r2 - r1))" $((fps))
    check_gt "strip profiles received in the same time" "$((p2 - p1))" $((fps))
  else
    fail "counters missing after the cut: frames_received '$r1' '$r2', strip_profiles_received '$p1' '$p2'"
  fi
  # At least 3 s of frames at the rate the acquisition reached (below fps on a loaded machine).
  reached=$(th_get frames_per_s)
  check_gt "frames lost in the 5 s cut (sent - received)" "$(th_get frames_lost)" $((${reached:-$fps} * 3))
  check_gt "frames counted lost by the extraction" "$(th_get frames_dropped)" 0
  check_gt "flatness profiles flagged" "$(th_get profiles_flagged)" 0
  # The rows of interest: each frame carries roi_height rows of 1280 pixels, none refused.
  roi_height=$(sed -n 's/^roi_height=//p' "$TH_OUT/roi.txt" 2>/dev/null)
  check_eq "bytes per frame (rows of interest: roi_height x 1280)" "$(th_get frame_bytes_per_frame)" $((${roi_height:-0} * 1280))
  for f in after-cut-1 after-cut-2; do
    refused=$(th_counter "$TH_OUT/health-$f.json" extraction frames_wrong_size)
    [ -z "$refused" ] || fail "the extraction refused $refused frames of rows of interest as wrong_size ($f)"
  done
else
  fail "the cut run did not start"
  two_hosts_kill
fi

if [ $failures -gt 0 ]; then
  echo "$failures check(s) failed"
  exit 1
fi
echo "PASS"
