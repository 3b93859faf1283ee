#!/bin/sh
# Builds the frame decoder fuzzer (tests/fuzz/frame_decoder_fuzz.cpp) with clang and libFuzzer and
# runs it.
#
#   tests/fuzz/frame_build_and_run.sh [SECONDS] [CORPUS_DIR]
#
# SECONDS (default 60) is libFuzzer's -max_total_time. CORPUS_DIR (default
# /tmp/flatsight-fuzz/frame) is kept between runs and seeded, when empty, with four Frame samples
# in CDR (16 x 8 MONO8 RAW and zlib, MONO16 12-bit RAW, a saturated one). Needs clang-14, the
# packages of the normal build, and the normal build in BUILD_DIR (default <repo>/build) for the
# IDL code fastddsgen generated. The fuzzer and crash artifacts go to FUZZ_BUILD_DIR (default
# <repo>/build-fuzz).
set -eu

seconds=${1:-60}
repo=$(cd "$(dirname "$0")/../.." && pwd)
corpus=${2:-/tmp/flatsight-fuzz/frame}
out=${FUZZ_BUILD_DIR:-$repo/build-fuzz}
build=${BUILD_DIR:-$repo/build}
cxx=${CXX_FUZZ:-clang++-14}
idl=$build/idl/generated/flatsight_idl/include
mkdir -p "$out/artifacts" "$corpus"

flags="-g -O1 -fno-omit-frame-pointer -fno-sanitize-recover=all"
# The generated IDL code (fastddsgen's, not ours) as C++17, as in mcap_build_and_run.sh.
objects=""
for type in Frame StripProfile; do
  for unit in "$type" "${type}PubSubTypes" "${type}TypeObject"; do
    "$cxx" -std=c++17 $flags -fsanitize=fuzzer-no-link,address,undefined -w -I"$idl" \
      -c "$idl/flatsight/idl/$unit.cxx" -o "$out/$unit.o"
    objects="$objects $out/$unit.o"
  done
done
# shellcheck disable=SC2086 # the object list is split on purpose
"$cxx" -std=c++20 $flags -fsanitize=fuzzer,address,undefined -Wall -Wextra \
  -I"$repo/services/common/include" -I"$repo/services/recorder/include" -I"$repo/services/extraction/src" \
  -I"$repo/libs/pipeline/include" -I"$repo/libs/stripe/include" -I"$repo/libs/geometry/include" \
  -I"$repo/libs/flatness/include" -I"$repo/libs/common/include" -I"$repo/libs/recording/include" \
  -I"$idl" -I"$idl/flatsight/idl" -I/usr/include/opencv4 -I/usr/include/eigen3 \
  "$repo/tests/fuzz/frame_decoder_fuzz.cpp" "$repo/services/extraction/src/mapping.cpp" \
  "$repo/services/recorder/src/frame_cdr.cpp" "$repo/libs/recording/src/frame_codec.cpp" $objects \
  -lfastrtps -lfastcdr -lopencv_core -lisal -pthread -o "$out/frame_decoder_fuzz"

if [ -z "$(ls -A "$corpus")" ]; then
  /usr/bin/python3 - "$corpus" <<'PY'
import struct, sys, zlib
corpus = sys.argv[1]
def frame(w, h, encoding, pixels, pixel_format=0, bits=8):
    step = w * (1 if pixel_format == 0 else 2)
    b = bytearray(b'\x00\x01\x00\x00')  # CDR little endian
    def align(n):
        while (len(b) - 4) % n:
            b.append(0)
    align(8); b += struct.pack('<Q', 7)
    align(8); b += struct.pack('<q', 123456789)
    align(4); b += struct.pack('<III', w, h, step)
    align(2); b += struct.pack('<H', bits)
    align(4); b += struct.pack('<II', pixel_format, encoding)
    align(8); b += struct.pack('<dd', 500.0, 250.0)
    source = b'emulator\x00'
    align(4); b += struct.pack('<I', len(source)) + source
    align(4); b += struct.pack('<I', len(pixels)) + pixels
    return bytes(b)
raw = bytes((x * 7 + y * 3) % 256 for y in range(8) for x in range(16))
open(f'{corpus}/raw8.bin', 'wb').write(frame(16, 8, 0, raw))
open(f'{corpus}/zlib8.bin', 'wb').write(frame(16, 8, 1, zlib.compress(raw)))
raw16 = b''.join(struct.pack('<H', (i * 37) % 4096) for i in range(16 * 8))
open(f'{corpus}/raw16.bin', 'wb').write(frame(16, 8, 0, raw16, pixel_format=1, bits=12))
open(f'{corpus}/saturated.bin', 'wb').write(frame(16, 8, 0, b'\xff' * 128))
PY
fi

cd "$out/artifacts"
exec "$out/frame_decoder_fuzz" -max_total_time="$seconds" -max_len=65536 -print_final_stats=1 \
  -rss_limit_mb=2048 -artifact_prefix="$out/artifacts/frame-" "$corpus"
