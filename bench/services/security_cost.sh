#!/bin/bash
# security_cost.sh: the cost of DDS Security on the frames' path, measured in one run.
#   bench/services/security_cost.sh [BUILD_DIR] [--seconds S] [--rate HZ] [--rounds N] [--out FILE]
# Runs bench_extraction_service (the extraction as its own process, fed emulator frames over DDS)
# with security off, on with the frames unprotected (the default of make-site: access control and
# encrypted discovery, every other topic encrypted) and on with the frames encrypted, interleaved
# N rounds, and writes one JSON document: per mode and round the frames lost, the service's
# received -> published latency p50/p99, the end-to-end frame written -> profile received p50/p99,
# whether frames went through data sharing, and the memcpy of a frame in the same run.
set -euo pipefail
build=$(cd "$(dirname "$0")/../.." && pwd)/build
if [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; then build=$1; shift; fi
seconds=10; rate=250; rounds=2; out=""
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --rate) rate=$2; shift 2 ;;
    --rounds) rounds=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "security_cost.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
bench=$build/bench/bench_extraction_service
[ -x "$bench" ] || { echo "security_cost.sh: $bench not built" >&2; exit 1; }
root=$(cd "$(dirname "$0")/../.." && pwd)
work=$(mktemp -d /tmp/flatsight-security-cost-XXXXXX)
"$root/deploy/security/make-site" --out "$work/none" --frames-protection none >/dev/null
"$root/deploy/security/make-site" --out "$work/encrypt" --frames-protection encrypt >/dev/null
results=()
for ((r = 1; r <= rounds; r++)); do
  for mode in off none encrypt; do
    args=(--seconds "$seconds" --rate "$rate" --out "$work/$mode-$r.json")
    if [ "$mode" != off ]; then
      # This end publishes frames and reads profiles and health: the recorder's grant allows that.
      args+=(--dds-profiles "$work/$mode/recorder/profile.xml" --service-dds-profiles "$work/$mode/extraction/profile.xml")
    fi
    echo "security_cost.sh: round $r, security $mode" >&2
    "$bench" "${args[@]}" 2>"$work/$mode-$r.log" || { cat "$work/$mode-$r.log" >&2; exit 1; }
    results+=("$mode-$r")
  done
done
/usr/bin/python3 - "$work" "$out" "${results[@]}" <<'PY'
import json, sys
work, out, names = sys.argv[1], sys.argv[2], sys.argv[3:]
runs = []
for n in names:
    mode, rnd = n.rsplit("-", 1)
    r = json.load(open(f"{work}/{n}.json"))
    s = r["service"]
    runs.append({
        "security": {"off": "off", "none": "on, frames unprotected", "encrypt": "on, frames encrypted"}[mode],
        "round": int(rnd), "frames_sent": r["frames_sent"], "frames_lost": r["frames_lost"],
        "service_latency_us": {"p50": s["latency_p50_us"], "p99": s["latency_p99_us"]},
        "end_to_end_us": {k: r["end_to_end_us"].get(k) for k in ("p50", "p99")},
        "frames_via_data_sharing": r["data_sharing"]["frames_via_data_sharing"],
        "memcpy_frame_us": r["memcpy_frame_us"]["used"],
        "load_average_start": r["load_average_start"]})
doc = {"bench": "security_cost", "rate_hz": json.load(open(f"{work}/{names[0]}.json"))["rate_hz_requested"], "runs": runs}
text = json.dumps(doc, indent=1)
if out:
    open(out, "w").write(text + "\n")
print(text)
PY
