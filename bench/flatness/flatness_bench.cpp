// Flatness profile computation per interval (the paper: 1.40 ms mean on a Pentium D; goal here
// <= 50 us with 200 fibres), with two simple references measured in the same run so that the
// ratio, not the noisy absolute time, is what is compared across machines:
//   BM_Eq9BareLoop   the bare sum of sqrt(dh^2 + ds^2) over the same frames and fibres (no
//                    validity, no clipping, no reference, steepness or shape);
//   BM_CopyInterval  memcpy of the interval's heights.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "flatsight/flatness/integration.hpp"

using namespace flatsight::flatness;

namespace {

constexpr int kFibres = 200;

// One interval of `frames` frames, 2 m long: waves of 0..100 I-units across the width + noise.
struct Interval {
  std::vector<FrameRecord> records;
  std::vector<double> heights;
  std::vector<std::uint8_t> valid;
  explicit Interval(int frames) {
    std::mt19937 rng(7);
    std::normal_distribution<double> noise(0.0, 0.05);
    records.resize(static_cast<std::size_t>(frames));
    heights.resize(static_cast<std::size_t>(frames) * kFibres);
    valid.assign(heights.size(), 1);
    for (int i = 0; i < frames; ++i) {
      const double s = 2.0 * i / (frames - 1);
      records[static_cast<std::size_t>(i)].s_m = s;
      records[static_cast<std::size_t>(i)].stamp_ns = i * 25'000'000LL;
      records[static_cast<std::size_t>(i)].speed_mps = 1.0;
      for (int j = 0; j < kFibres; ++j) {
        const double u = (2.0 * j + 1.0) / kFibres - 1.0;
        const double pp = 2.0 * 0.7 / M_PI * std::sqrt(100.0 * u * u * 1e-5) * 1e3;
        heights[static_cast<std::size_t>(i) * kFibres + static_cast<std::size_t>(j)] =
            5.0 + 0.5 * pp * std::sin(2.0 * M_PI * s / 0.7) + noise(rng);
      }
    }
    valid[5 * kFibres + 3] = 0;  // a few interpolated points, as in real data
    valid[9 * kFibres + 150] = 0;
  }
  FrameWindow window() const { return FrameWindow{records, heights, valid, {}, kFibres}; }
};

// Arguments: frames in the interval; 1 with the rigid-motion compensation (the default), 0 without.
void BM_ComputeProfile(benchmark::State& state) {
  const Interval data(static_cast<int>(state.range(0)));
  IntegrationParams params;
  params.rigid_motion_compensation = state.range(1) != 0;
  params.laser_tan = 1.0;  // the paper's 45-degree laser plane (the material-position correction)
  ProfileScratch scratch;
  FlatnessProfile profile;
  compute_profile(data.window(), 0, 0.0, 2.0, params, scratch, profile);  // warm the scratch
  for (auto _ : state) {
    compute_profile(data.window(), 0, 0.0, 2.0, params, scratch, profile);
    benchmark::DoNotOptimize(profile.iunits.data());
    benchmark::ClobberMemory();
  }
  state.counters["frames"] = static_cast<double>(state.range(0));
  state.counters["fibres"] = kFibres;
  state.counters["rigid_compensated"] = profile.rigid_reference_fibres > 0 ? 1.0 : 0.0;
}
BENCHMARK(BM_ComputeProfile)
    ->ArgsProduct({{24, 50, 100}, {1, 0}})
    ->ArgNames({"frames", "rigid"})
    ->Unit(benchmark::kMicrosecond);

void BM_Eq9BareLoop(benchmark::State& state) {
  const Interval data(static_cast<int>(state.range(0)));
  const std::size_t f = data.records.size();
  std::vector<double> len(kFibres);
  for (auto _ : state) {
    std::fill(len.begin(), len.end(), 0.0);
    // Frame by frame over contiguous rows, as the library does: the simplest fast eq. (9).
    for (std::size_t i = 1; i < f; ++i) {
      const double ds = data.records[i].s_m - data.records[i - 1].s_m;
      const double* h = &data.heights[i * kFibres];
      const double* hp = &data.heights[(i - 1) * kFibres];
      for (std::size_t j = 0; j < kFibres; ++j) {
        const double dh = (h[j] - hp[j]) * 1e-3;
        len[j] += std::sqrt(dh * dh + ds * ds);
      }
    }
    benchmark::DoNotOptimize(len.data());
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_Eq9BareLoop)->Arg(24)->Arg(50)->Arg(100)->Unit(benchmark::kMicrosecond);

void BM_CopyInterval(benchmark::State& state) {
  const Interval data(static_cast<int>(state.range(0)));
  std::vector<double> dst(data.heights.size());
  for (auto _ : state) {
    std::memcpy(dst.data(), data.heights.data(), data.heights.size() * sizeof(double));
    benchmark::DoNotOptimize(dst.data());
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_CopyInterval)->Arg(24)->Arg(50)->Arg(100)->Unit(benchmark::kMicrosecond);

// The streaming path per frame: add_speed + add_frame (copy, position, interval bookkeeping),
// with the profile computed on the frames that complete an interval (one in 80 here: 2 m at
// 1 m/s and 40 fps), overlap 0.5 (one profile every 40 frames).
void BM_StreamFrame(benchmark::State& state) {
  IntegrationParams params;
  params.overlap = 0.5;
  FlatnessIntegrator integ(params);
  integ.begin_strip("bench");
  // 28 frames = 0.7 m = one wavelength: cycle through precomputed frames.
  std::vector<double> h(28 * kFibres);
  for (int i = 0; i < 28; ++i)
    for (int j = 0; j < kFibres; ++j)
      h[static_cast<std::size_t>(i * kFibres + j)] = 2.0 * std::sin(2.0 * M_PI * i / 28.0 + j * 0.01);
  std::vector<std::uint8_t> ok(kFibres, 1);
  std::uint64_t i = 0;
  FlatnessProfile p;
  for (auto _ : state) {
    const std::int64_t t = static_cast<std::int64_t>(i) * 25'000'000LL;
    integ.add_speed(t, 1.0);
    integ.add_frame(i, t, std::span<const double>(h.data() + (i % 28) * kFibres, kFibres), ok);
    while (integ.pop_profile(p)) benchmark::DoNotOptimize(p.iunits.data());
    ++i;
  }
  state.counters["profiles"] = static_cast<double>(integ.profiles_completed());
}
BENCHMARK(BM_StreamFrame)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
