#!/bin/bash
# The chain's soak: bench_chain at one rate for a long run, evaluated minute by minute (frames
# lost, the extraction's latency, CPU, resident memory of each service), the services and this
# publisher under SCHED_FIFO as the systemd units run them. Writes the JSON report and prints the
# minute table and the memory growth.
set -euo pipefail

usage() {
  cat <<EOF
usage: $0 [--rate FPS] [--minutes N] [--memory-warmup S] [--rt-priority P] [--out FILE] [--build DIR]
          [-- extra bench_chain options]
  --rate FPS          frames per second (default 250, the paper's rate)
  --minutes N         measured minutes (default 30)
  --memory-warmup S   memory growth from this many seconds in (default 120)
  --rt-priority P     SCHED_FIFO priority of the publisher and the extraction, integration at P/2
                      (default 20, as deploy/systemd; 0: normal scheduling)
  --out FILE          the JSON report (default build/bench/bench-soak.json)
  --build DIR         the build directory (default build)
Runs as root, or as a user allowed real-time priorities (ulimit -r), unless --rt-priority 0.
EOF
}

rate=250 minutes=30 warmup=120 prio=20 build=build out=""
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --rate) rate=$2; shift 2 ;;
    --minutes) minutes=$2; shift 2 ;;
    --memory-warmup) warmup=$2; shift 2 ;;
    --rt-priority) prio=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    --) shift; extra=("$@"); break ;;
    *) echo "$0: unknown option '$1'" >&2; usage >&2; exit 2 ;;
  esac
done
bench="$build/bench/bench_chain"
[ -x "$bench" ] || { echo "$0: $bench not found: cmake --build $build --target bench_chain" >&2; exit 2; }
[ -n "$out" ] || out="$build/bench/bench-soak.json"
command -v jq >/dev/null || { echo "$0: needs jq to print the table" >&2; exit 2; }

echo "$0: $minutes min at $rate fps, SCHED_FIFO $prio; load at the start: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
"$bench" --rate "$rate" --seconds $((minutes * 60)) --warmup 10 --minute-table --memory-warmup "$warmup" \
  --rt-priority "$prio" --out "$out" "${extra[@]}"

echo "minute | frames | lost | ext dropped | int dropped | over 1 ms | window p99 max (us) | e2e p99 (us) | ext RSS/PSS (MB) | int RSS/PSS (MB) | load"
jq -r '.minutes[] | [.minute, .frames_sent, .frames_lost, .extraction.frames_dropped,
  .integration.strip_profiles_dropped, .extraction.profiles_over_1ms,
  (.extraction.latency_p99_us_windows_max | round), (.frame_to_strip_profile_us.p99 | round),
  "\(.memory_at_end.extraction.rss_kb / 1024 | . * 10 | round / 10)/\(.memory_at_end.extraction.pss_kb / 1024 | . * 10 | round / 10)",
  "\(.memory_at_end.integration.rss_kb / 1024 | . * 10 | round / 10)/\(.memory_at_end.integration.pss_kb / 1024 | . * 10 | round / 10)",
  .memory_at_end.load_1min] | map(tostring) | join(" | ")' "$out"
echo "memory growth after ${warmup} s:"
jq -r '.memory_growth | to_entries[] | "  \(.key): RSS \(.value.rss_kb_from) -> \(.value.rss_kb_to) kB (\(.value.rss_growth_pct | . * 100 | round / 100) %), PSS \(.value.pss_kb_from) -> \(.value.pss_kb_to) kB (\(.value.pss_growth_pct | . * 100 | round / 100) %): \(if .value.met then "met" else "NOT met" end)"' "$out"
