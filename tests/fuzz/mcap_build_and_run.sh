#!/bin/sh
# Builds the recording reader fuzzer (tests/fuzz/mcap_reader_fuzz.cpp) with clang and libFuzzer
# and runs it.
#
#   tests/fuzz/mcap_build_and_run.sh [SECONDS] [CORPUS_DIR]
#
# SECONDS (default 60) is libFuzzer's -max_total_time. CORPUS_DIR (default
# /tmp/flatsight-fuzz/mcap_reader) is kept between runs and seeded, when empty, with small
# recordings written by `flatsight simulate --record` (whole, cut short, with RAW frames).
# Needs the normal build in BUILD_DIR (default <repo>/build) for the generated IDL code and the
# flatsight binary. The fuzzer and crash artifacts go to FUZZ_BUILD_DIR (default <repo>/build-fuzz).
set -eu

seconds=${1:-60}
repo=$(cd "$(dirname "$0")/../.." && pwd)
corpus=${2:-/tmp/flatsight-fuzz/mcap_reader}
out=${FUZZ_BUILD_DIR:-$repo/build-fuzz}
build=${BUILD_DIR:-$repo/build}
cxx=${CXX_FUZZ:-clang++-14}
idl=$build/idl/generated/flatsight_idl/include
rec=$repo/libs/recording

mkdir -p "$out/artifacts" "$corpus"

flags="-g -O1 -fno-omit-frame-pointer -fno-sanitize-recover=all"
# The generated IDL code (fastddsgen's, not ours) as C++17: in C++20 clang 14 finds Fast CDR's
# comparisons of an octet with an Endianness ambiguous.
objects=""
for type in Frame StripEvent; do
  for unit in "$type" "${type}PubSubTypes" "${type}TypeObject"; do
    "$cxx" -std=c++17 $flags -fsanitize=fuzzer-no-link,address,undefined -w -I"$idl" \
      -c "$idl/flatsight/idl/$unit.cxx" -o "$out/$unit.o"
    objects="$objects $out/$unit.o"
  done
done
# shellcheck disable=SC2086 # the object list is split on purpose
"$cxx" -std=c++20 $flags -fsanitize=fuzzer,address,undefined \
  -Wall -Wextra -Wpedantic -DFLATSIGHT_VERSION='"fuzz"' \
  -I"$rec/include" -I"$rec/src" -I"$repo/services/common/include" -I"$repo/tools/flatsight" -I"$idl" \
  "$repo/tests/fuzz/mcap_reader_fuzz.cpp" "$repo/tools/flatsight/recording_file.cpp" \
  "$rec/src/mcap_format.cpp" "$rec/src/mcap_reader.cpp" "$rec/src/mcap_writer.cpp" "$rec/src/recover.cpp" \
  "$rec/src/frame_codec.cpp" $objects \
  -lfastrtps -lfastcdr -lz -lisal -pthread \
  -o "$out/mcap_reader_fuzz"

if [ -z "$(ls -A "$corpus")" ]; then
  # Seeds: a whole recording of one emulated frame (zlib) and its speed samples, the same with the
  # frame RAW cut at -max_len (truncated in its chunk), and its first records only (Header,
  # schemas, channels, metadata; no chunk).
  scenario=$repo/deploy/scenarios/clean.yaml
  "$build/bin/flatsight" simulate --scenario "$scenario" --frames 1 --record "$corpus/seed_one_frame.mcap" 2>/dev/null
  "$build/bin/flatsight" simulate --scenario "$scenario" --frames 1 --record-raw-every 1 \
    --record "$out/raw.mcap" 2>/dev/null
  head -c 500000 "$out/raw.mcap" > "$corpus/seed_raw_cut.mcap"
  head -c 6000 "$corpus/seed_one_frame.mcap" > "$corpus/seed_header.mcap"
fi

cd "$out/artifacts"
exec "$out/mcap_reader_fuzz" -max_total_time="$seconds" -max_len=524288 -print_final_stats=1 \
  -rss_limit_mb=2048 -artifact_prefix="$out/artifacts/mcap-" "$corpus"
