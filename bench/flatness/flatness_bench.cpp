// Flatness profile computation per interval (the paper: 1.40 ms mean on a Pentium D; goal here
// <= 50 us with 200 fibres), with two simple references measured in the same run so that the
// ratio, not the noisy absolute time, is what is compared across machines:
//   BM_Eq9BareLoop   the bare sum of sqrt(dh^2 + ds^2) over the same frames and fibres (no
//                    validity, no clipping, no reference, steepness or shape);
//   BM_CopyInterval  memcpy of the interval's heights.
// The profile and the bare loop are each measured in both builds of the library (`avx2` 0: the
// x86-64 baseline, 1: x86-64-v3, which compute_profile picks on processors that have it).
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
  // `lost`: the fraction of samples lost at random (laser gaps, spots), besides the two below.
  explicit Interval(int frames, double lost = 0.0) {
    std::bernoulli_distribution lose(lost);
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
        const std::size_t k = static_cast<std::size_t>(i) * kFibres + static_cast<std::size_t>(j);
        if (lost > 0.0 && lose(rng)) valid[k] = 0;
      }
    }
    valid[5 * kFibres + 3] = 0;  // a few interpolated points, as in real data
    valid[9 * kFibres + 150] = 0;
  }
  FrameWindow window() const { return FrameWindow{records, heights, valid, {}, kFibres}; }
};

// The build of compute_profile a benchmark argument names: 0 the baseline (SSE2), 1 x86-64-v3
// (AVX2; the one compute_profile uses on this processor when it has it).
ProfileBuild build_of(std::int64_t arg) {
  return arg != 0 ? ProfileBuild::kX86_64_v3 : ProfileBuild::kBaseline;
}

// The profile of `data`'s interval [0, 2] m computed again and again by one build; its last
// result in `profile`. False (the benchmark skipped) when this processor cannot run the build.
bool time_profile(benchmark::State& state, const Interval& data, const IntegrationParams& params,
                  ProfileBuild build, FlatnessProfile& profile) {
  ProfileScratch scratch;
  // Warm the scratch.
  if (!compute_profile_build(build, data.window(), 0, 0.0, 2.0, params, scratch, profile)) {
    state.SkipWithError("this processor cannot run the x86-64-v3 build");
    return false;
  }
  for (auto _ : state) {
    compute_profile_build(build, data.window(), 0, 0.0, 2.0, params, scratch, profile);
    benchmark::DoNotOptimize(profile.iunits.data());
    benchmark::ClobberMemory();
  }
  return true;
}

// Arguments: frames in the interval; 1 with the rigid-motion compensation (the default), 0
// without; the build.
void BM_ComputeProfile(benchmark::State& state) {
  const Interval data(static_cast<int>(state.range(0)));
  IntegrationParams params;
  params.rigid_motion_compensation = state.range(1) != 0;
  params.laser_tan = 1.0;  // the paper's 45-degree laser plane (the material-position correction)
  FlatnessProfile profile;
  if (!time_profile(state, data, params, build_of(state.range(2)), profile)) return;
  state.counters["frames"] = static_cast<double>(state.range(0));
  state.counters["fibres"] = kFibres;
  state.counters["rigid_compensated"] = profile.rigid_reference_fibres > 0 ? 1.0 : 0.0;
}
BENCHMARK(BM_ComputeProfile)
    ->ArgsProduct({{24, 40, 50, 100}, {1, 0}, {1, 0}})
    ->ArgNames({"frames", "rigid", "avx2"})
    ->Unit(benchmark::kMicrosecond);

// As BM_ComputeProfile with rigid-motion removal, 40 frames, and a share of the samples lost at
// random (per mille: 10 is one sample in a hundred, as with a degraded laser; then 87 % of the
// rows have a lost sample, 18 % at 1 per mille) and take the path that keeps track of each fibre.
void BM_ComputeProfileLost(benchmark::State& state) {
  const Interval data(40, static_cast<double>(state.range(0)) * 1e-3);
  IntegrationParams params;
  params.laser_tan = 1.0;
  FlatnessProfile profile;
  if (!time_profile(state, data, params, build_of(state.range(1)), profile)) return;
  state.counters["points_interpolated"] = profile.quality.points_interpolated;
  state.counters["fibres_invalid"] = profile.quality.fibres_invalid;
}
BENCHMARK(BM_ComputeProfileLost)
    ->ArgsProduct({{1, 10}, {1, 0}})
    ->ArgNames({"lost_per_mille", "avx2"})
    ->Unit(benchmark::kMicrosecond);

// Frame by frame over contiguous rows, as the library does: the simplest fast eq. (9). Built for
// the same instruction sets as compute_profile, so that each ratio compares like with like.
[[gnu::always_inline]] inline void eq9_bare_body(const Interval& data, std::vector<double>& len) {
  const std::size_t f = data.records.size();
  std::fill(len.begin(), len.end(), 0.0);
  for (std::size_t i = 1; i < f; ++i) {
    const double ds = data.records[i].s_m - data.records[i - 1].s_m;
    const double* h = &data.heights[i * kFibres];
    const double* hp = &data.heights[(i - 1) * kFibres];
    for (std::size_t j = 0; j < kFibres; ++j) {
      const double dh = (h[j] - hp[j]) * 1e-3;
      len[j] += std::sqrt(dh * dh + ds * ds);
    }
  }
}
void eq9_bare_baseline(const Interval& data, std::vector<double>& len) { eq9_bare_body(data, len); }
#if defined(__x86_64__)
[[gnu::target("arch=x86-64-v3")]] void eq9_bare_v3(const Interval& data, std::vector<double>& len) {
  eq9_bare_body(data, len);
}
#else
void eq9_bare_v3(const Interval& data, std::vector<double>& len) { eq9_bare_body(data, len); }
#endif

// Arguments: frames; the build (as BM_ComputeProfile).
void BM_Eq9BareLoop(benchmark::State& state) {
  const Interval data(static_cast<int>(state.range(0)));
  const bool v3 = build_of(state.range(1)) == ProfileBuild::kX86_64_v3;
  if (v3 && !x86_64_v3_supported()) {
    state.SkipWithError("this processor cannot run the x86-64-v3 build");
    return;
  }
  std::vector<double> len(kFibres);
  for (auto _ : state) {
    if (v3)
      eq9_bare_v3(data, len);
    else
      eq9_bare_baseline(data, len);
    benchmark::DoNotOptimize(len.data());
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_Eq9BareLoop)
    ->ArgsProduct({{24, 40, 50, 100}, {1, 0}})
    ->ArgNames({"frames", "avx2"})
    ->Unit(benchmark::kMicrosecond);

void BM_CopyInterval(benchmark::State& state) {
  const Interval data(static_cast<int>(state.range(0)));
  std::vector<double> dst(data.heights.size());
  for (auto _ : state) {
    std::memcpy(dst.data(), data.heights.data(), data.heights.size() * sizeof(double));
    benchmark::DoNotOptimize(dst.data());
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_CopyInterval)->Arg(24)->Arg(40)->Arg(50)->Arg(100)->Unit(benchmark::kMicrosecond);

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
