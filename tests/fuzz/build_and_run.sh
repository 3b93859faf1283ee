#!/bin/sh
# Builds the Modbus request fuzzer with clang and libFuzzer and runs it.
#
#   tests/fuzz/build_and_run.sh [SECONDS] [CORPUS_DIR]
#
# SECONDS (default 60) is libFuzzer's -max_total_time. CORPUS_DIR (default
# /tmp/flatsight-fuzz/modbus_request) is kept between runs and seeded with a few valid frames when
# empty; keep it outside the repository. The binary and crash artifacts go to FUZZ_BUILD_DIR
# (default <repo>/build-fuzz, which .gitignore keeps out of git). Not part of the CMake build: CI
# builds with g++, and libFuzzer needs clang.
set -eu

seconds=${1:-60}
repo=$(cd "$(dirname "$0")/../.." && pwd)
corpus=${2:-/tmp/flatsight-fuzz/modbus_request}
out=${FUZZ_BUILD_DIR:-$repo/build-fuzz}
cxx=${CXX_FUZZ:-clang++-14}
src=$repo/services/hmi-bridge/src

mkdir -p "$out/artifacts" "$corpus"

# shellcheck disable=SC2046 # pkg-config prints several words on purpose
"$cxx" -std=c++20 -g -O1 -fno-omit-frame-pointer \
  -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
  -Wall -Wextra -Wpedantic \
  -I"$src" $(pkg-config --cflags libmodbus) \
  "$repo/tests/fuzz/modbus_request_fuzz.cpp" \
  "$src/register_map.cpp" "$src/bridge_state.cpp" "$src/modbus_server.cpp" \
  $(pkg-config --libs libmodbus) -pthread \
  -o "$out/modbus_request_fuzz"

# Seeds, as hex bytes: the first byte 01 is a client on the write allowlist, 00 one that is not;
# then MBAP frames (transaction id, protocol 0, length, unit 1, PDU) against the default map.
seed() {
  file=$corpus/seed_$1
  : > "$file"
  # shellcheck disable=SC2086 # split into bytes on purpose
  for byte in $2; do
    # shellcheck disable=SC2059 # the format is the byte, as an octal escape
    printf "\\$(printf %03o "0x$byte")" >> "$file"
  done
}
if [ -z "$(ls -A "$corpus")" ]; then
  read_block='00 01 00 00 00 06 01 03 00 64 00 63'           # FC 03: the block, 100..198
  read_input='00 02 00 00 00 06 01 04 00 00 00 06'           # FC 04: the status area, 0..5
  commit='00 03 00 00 00 09 01 10 01 90 00 01 02 00 07'      # FC 16: plc_strip_commit = 7
  strip_id='00 04 00 00 00 0b 01 10 01 91 00 02 04 41 42 31 32'  # FC 16: plc_strip_id "AB12"
  coil_on='00 05 00 00 00 06 01 05 00 00 ff 00'              # FC 05: recorder_record on
  coils_off='00 06 00 00 00 08 01 0f 00 00 00 01 01 00'      # FC 15: recorder_record off
  mask='00 07 00 00 00 08 01 16 01 90 00 f2 00 25'           # FC 22: on plc_strip_commit
  write_read='00 08 00 00 00 0d 01 17 00 00 00 06 01 90 00 01 02 00 09'  # FC 23: read 0..5, commit 9
  read_only='00 09 00 00 00 06 01 06 00 00 12 34'            # FC 06: into the heartbeat (refused)
  seed read_block "01 $read_block"
  seed read_input "00 $read_input"
  seed commit "01 $strip_id $commit"
  seed commit_refused "00 $commit"
  seed coil "01 $coil_on $coils_off"
  seed mask "01 $mask"
  seed write_read "01 $write_read"
  seed read_only "01 $read_only"
  seed session "01 $read_block $strip_id $commit $coil_on $mask $write_read $coils_off $read_input"
fi

cd "$out/artifacts"
exec "$out/modbus_request_fuzz" -max_total_time="$seconds" -max_len=2048 -print_final_stats=1 \
  -artifact_prefix="$out/artifacts/" "$corpus"
