#!/bin/sh
# Builds the configuration loader fuzzer (tests/fuzz/config_loader_fuzz.cpp) with clang and
# libFuzzer and runs it.
#
#   tests/fuzz/config_build_and_run.sh [SECONDS] [CORPUS_DIR]
#
# SECONDS (default 60) is libFuzzer's -max_total_time. CORPUS_DIR (default
# /tmp/flatsight-fuzz/config) is kept between runs and seeded, when empty, with the example
# configurations of deploy/config/. The fuzzer and crash artifacts go to FUZZ_BUILD_DIR (default
# <repo>/build-fuzz). Needs clang-14 and libyaml-cpp-dev.
set -eu

seconds=${1:-60}
repo=$(cd "$(dirname "$0")/../.." && pwd)
corpus=${2:-/tmp/flatsight-fuzz/config}
out=${FUZZ_BUILD_DIR:-$repo/build-fuzz}
cxx=${CXX_FUZZ:-clang++-14}
mkdir -p "$out/artifacts" "$corpus"

"$cxx" -std=c++20 -g -O1 -fno-omit-frame-pointer -fno-sanitize-recover=all -fsanitize=fuzzer,address,undefined \
  -Wall -Wextra -Wpedantic \
  -I"$repo/libs/common/include" -I"$repo/libs/recording/include" -I"$repo/services/recorder/include" \
  -I"$repo/services/hmi-bridge/src" \
  "$repo/tests/fuzz/config_loader_fuzz.cpp" "$repo/libs/common/src/config.cpp" \
  "$repo/services/recorder/src/config.cpp" "$repo/services/hmi-bridge/src/config.cpp" \
  "$repo/services/hmi-bridge/src/register_map.cpp" \
  -lyaml-cpp -o "$out/config_loader_fuzz"

if [ -z "$(ls -A "$corpus")" ]; then
  cp "$repo"/deploy/config/*.yaml "$corpus/"
fi

cd "$out/artifacts"
exec "$out/config_loader_fuzz" -max_total_time="$seconds" -max_len=8192 -print_final_stats=1 \
  -rss_limit_mb=2048 -artifact_prefix="$out/artifacts/config-" "$corpus"
