#!/usr/bin/env bash
# The operators' page over a long run: the chain as deploy/demo starts it (its configurations and
# its strip, made 1600 m long so that it lasts the run), the bridge's page and archive on, and
# Debian's chromium on the page for MINUTES. Figures in docs/hmi.md. Not part of ctest.
# usage: bench/hmi_web/page_bench.sh [--minutes N] [--out DIR] [--domain N] [--web-port N]
# Needs puppeteer-core in build/tests/hmi_web_npm (the system test installs it there).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
minutes=10; out=$root/out/page-bench; domain=43; web_port=18080
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) minutes=${2:?}; shift 2 ;;
    --out) out=${2:?}; shift 2 ;;
    --domain) domain=${2:?}; shift 2 ;;
    --web-port) web_port=${2:?}; shift 2 ;;
    -h|--help) sed -n 2,7p "$0"; exit 0 ;;
    *) echo "page_bench.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
bin=$root/build/bin
npm_dir=$root/build/tests/hmi_web_npm
[ -d "$npm_dir/node_modules/puppeteer-core" ] || {
  echo "page_bench.sh: no puppeteer-core in $npm_dir (run: ctest -R system_hmi_web)" >&2; exit 1; }
mkdir -p "$out/logs" "$out/strips"
out=$(cd "$out" && pwd)
export FLATSIGHT_DOMAIN=$domain FLATSIGHT_DDS_PROFILES=$root/deploy/fastdds/one_host.xml
sed 's/^  length_m: 60$/  length_m: 1600/' "$root/deploy/scenarios/demo.yaml" >"$out/scenario.yaml"
grep -q 'length_m: 1600' "$out/scenario.yaml" || { echo "page_bench.sh: cannot lengthen the demo strip" >&2; exit 1; }
"$bin/flatsight" simulate --scenario "$out/scenario.yaml" --frames 1 --out "$out/calibration" >"$out/logs/simulate.log" 2>&1
"$bin/flatsight" chain --scenario "$out/scenario.yaml" --frames 1 --out "$out/calibration/roll" >"$out/logs/roll.log" 2>&1
printf 'calibration: %s\nstripe_params: %s\n' "$out/calibration/calibration.yaml" "$out/calibration/roll/stripe.yaml" \
  >"$out/extraction.yaml"
printf 'server:\n  bind: 127.0.0.1\n  port: 0\nweb:\n  enabled: true\n  port: %s\n  token: %s\narchive:\n  path: %s\n' \
  "$web_port" "bench-token-$$" "$out/archive.db" >"$out/hmi-bridge.yaml"
printf 'emulator:\n  scenario: %s\n  seed: 1\ncamera:\n  source: emulator\n  frames_per_m: 20\n  max_rate_hz: 100\nspeed:\n  source: emulator\n' \
  "$out/scenario.yaml" >"$out/acquisition.yaml"
pids=()
stop_all() { for ((i = ${#pids[@]} - 1; i >= 0; i--)); do kill -TERM "${pids[$i]}" 2>/dev/null || true; wait "${pids[$i]}" 2>/dev/null || true; done; }
trap 'stop_all' EXIT
"$bin/flatsight-hmi-bridge" --config "$out/hmi-bridge.yaml" --quiet >"$out/logs/hmi-bridge.log" 2>&1 & pids+=($!)
"$bin/flatsight-integration" --config "$root/deploy/config/integration.yaml" --out "$out/strips" \
  --calibration "$out/calibration/calibration.yaml" --quiet >"$out/logs/integration.log" 2>&1 & pids+=($!)
"$bin/flatsight-extraction" --config "$out/extraction.yaml" >"$out/logs/extraction.log" 2>&1 & pids+=($!)
sleep 8
"$bin/flatsight-acquisition" --config "$out/acquisition.yaml" --wait-for-readers 30 >"$out/logs/acquisition.log" 2>&1 & pids+=($!)
cp "$(dirname "$0")/page_bench.mjs" "$npm_dir/page_bench.mjs"
/usr/bin/node "$npm_dir/page_bench.mjs" "http://127.0.0.1:$web_port/" "$minutes" "$out/screenshot.png" >"$out/page-bench.json"
"$bin/flatsight" health --wait 1.5 >"$out/health.txt" 2>/dev/null || true
echo "page_bench.sh: $out/page-bench.json, $out/screenshot.png" >&2
