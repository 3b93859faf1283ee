// bench_frame_codec: lossless encoders that write zlib streams (RFC 1950), side by side on the same
// emulated camera frames, for the recorder's frames (FrameEncoding ZLIB: pixels are a zlib stream
// that plain zlib inflates). Per encoder and scenario: time per frame, that time as a ratio to a
// memcpy of the same frame (measured in the same run), and the compression ratio (raw / encoded).
// Every encoded frame is inflated once with plain zlib and compared with the raw bytes before
// timing: an encoder whose output zlib does not give back bit for bit fails the run.
//
// Run: build/bench/bench_frame_codec --benchmark_format=json   (about a minute; one core)
//   FLATSIGHT_CODEC_FRAMES=N   frames per scenario (default 8)
#include <benchmark/benchmark.h>

#include <libdeflate.h>
#include <zlib.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "flatsight/recording/frame_codec.hpp"
#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/scenario.hpp"

namespace fs = flatsight;

namespace {

using Bytes = std::vector<unsigned char>;

/// Frames of a scenario with the strip in view, 8-bit raw bytes.
const std::vector<Bytes>& frames_of(const std::string& scenario) {
  static std::map<std::string, std::vector<Bytes>> cache;
  auto& frames = cache[scenario];
  if (!frames.empty()) return frames;
  const std::string path = std::string(FLATSIGHT_SCENARIO_DIR) + "/" + scenario + ".yaml";
  const fs::sim::ScenarioLoad load = fs::sim::load_scenario_file(path);
  if (!load.ok()) {
    std::fprintf(stderr, "bench_frame_codec: %s: %s\n", path.c_str(), load.errors.front().c_str());
    std::exit(2);
  }
  const fs::sim::StripEmulator emulator(load.scenario, load.scenario.seed);
  const char* env = std::getenv("FLATSIGHT_CODEC_FRAMES");
  const int wanted = env != nullptr ? std::max(1, std::atoi(env)) : 8;
  for (double t = 0.05; static_cast<int>(frames.size()) < wanted && t < 600.0; t += 0.37) {
    if (!emulator.strip_present_at(t)) continue;
    const fs::sim::EmulatedFrame f = emulator.render_at(t);
    if (f.image.elemSize() != 1 || !f.image.isContinuous()) {
      std::fprintf(stderr, "bench_frame_codec: %s: expected 8-bit frames\n", scenario.c_str());
      std::exit(2);
    }
    frames.emplace_back(f.image.data, f.image.data + f.image.total());
  }
  return frames;
}

/// One encoder: raw bytes in, a zlib stream out (appended to `out`, which is cleared first).
using Encoder = std::function<void(const Bytes& in, Bytes& out)>;

void zlib_encode(const Bytes& in, Bytes& out, int level, int strategy) {
  z_stream z{};
  deflateInit2(&z, level, Z_DEFLATED, 15, 8, strategy);
  out.resize(deflateBound(&z, in.size()));
  z.next_in = const_cast<unsigned char*>(in.data());
  z.avail_in = static_cast<uInt>(in.size());
  z.next_out = out.data();
  z.avail_out = static_cast<uInt>(out.size());
  deflate(&z, Z_FINISH);
  out.resize(z.total_out);
  deflateEnd(&z);
}

Encoder zlib_encoder(int level, int strategy) {
  return [level, strategy](const Bytes& in, Bytes& out) { zlib_encode(in, out, level, strategy); };
}

Encoder libdeflate_encoder(int level) {
  return [level](const Bytes& in, Bytes& out) {
    thread_local libdeflate_compressor* c = nullptr;
    thread_local int c_level = -1;
    if (c == nullptr || c_level != level) {
      if (c != nullptr) libdeflate_free_compressor(c);
      c = libdeflate_alloc_compressor(level);
      c_level = level;
    }
    out.resize(libdeflate_zlib_compress_bound(c, in.size()));
    out.resize(libdeflate_zlib_compress(c, in.data(), in.size(), out.data(), out.size()));
  };
}

/// ISA-L's igzip, as the recorder uses it (flatsight/recording/frame_codec.hpp).
Encoder isal_encoder(int level) {
  return [level](const Bytes& in, Bytes& out) {
    if (!fs::recording::encode_zlib(in, out, level)) out.clear();
  };
}

/// Plain zlib's inflate gives back `raw` from `encoded`, bit for bit.
bool inflates_to(const Bytes& encoded, const Bytes& raw) {
  Bytes back(raw.size());
  uLongf n = back.size();
  if (uncompress(back.data(), &n, encoded.data(), encoded.size()) != Z_OK) return false;
  return n == raw.size() && std::memcmp(back.data(), raw.data(), raw.size()) == 0;
}

/// A memcpy of the same frames, the reference for the ratios (same run).
double memcpy_ns_per_frame(const std::vector<Bytes>& frames) {
  Bytes copy(frames.front().size());
  const auto start = std::chrono::steady_clock::now();
  int rounds = 0;
  do {
    for (const auto& f : frames) {
      std::memcpy(copy.data(), f.data(), f.size());
      benchmark::DoNotOptimize(copy.data());
      benchmark::ClobberMemory();
    }
    ++rounds;
  } while (std::chrono::steady_clock::now() - start < std::chrono::milliseconds(200));
  const double ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - start).count();
  return ns / (static_cast<double>(rounds) * static_cast<double>(frames.size()));
}

void BM_Encode(benchmark::State& state, const std::string& scenario, const Encoder& encode) {
  const auto& frames = frames_of(scenario);
  Bytes out;
  std::size_t raw = 0, encoded = 0;
  for (const auto& f : frames) {
    encode(f, out);
    if (out.empty() || !inflates_to(out, f)) {
      state.SkipWithError("the encoder's output does not inflate with zlib to the frame");
      return;
    }
    raw += f.size();
    encoded += out.size();
  }
  std::size_t k = 0;
  for (auto _ : state) {
    encode(frames[k++ % frames.size()], out);
    benchmark::DoNotOptimize(out.data());
  }
  const double memcpy_ns = memcpy_ns_per_frame(frames);
  state.counters["ratio"] = static_cast<double>(raw) / static_cast<double>(encoded);
  state.counters["memcpy_us"] = memcpy_ns / 1000.0;
  state.counters["frames_per_s"] = benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["bytes_per_frame"] = static_cast<double>(encoded) / static_cast<double>(frames.size());
  state.counters["frame_bytes"] = static_cast<double>(frames.front().size());
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(frames.front().size()));
}

const int registered = [] {
  const std::vector<std::pair<std::string, Encoder>> encoders = {
      {"zlib_1", zlib_encoder(1, Z_DEFAULT_STRATEGY)},   {"zlib_1_rle", zlib_encoder(1, Z_RLE)},
      {"zlib_6", zlib_encoder(6, Z_DEFAULT_STRATEGY)},   {"libdeflate_1", libdeflate_encoder(1)},
      {"libdeflate_6", libdeflate_encoder(6)},           {"isal_0", isal_encoder(0)},
      {"isal_1", isal_encoder(1)},                       {"isal_3", isal_encoder(3)}};
  for (const std::string scenario : {"demo", "adverse_all"}) {
    for (const auto& [name, encoder] : encoders) {
      benchmark::RegisterBenchmark(("BM_Encode/" + scenario + "/" + name).c_str(), BM_Encode, scenario, encoder)
          ->Unit(benchmark::kMillisecond)
          ->MinTime(0.5);
    }
  }
  return 0;
}();

}  // namespace

BENCHMARK_MAIN();
