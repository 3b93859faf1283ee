// Rendering speed of the strip emulator, 1280x1024, one core, against a memcpy of the same frame
// in the same run (the machines are noisy: report the ratio).
#include <benchmark/benchmark.h>

#include <cstring>
#include <vector>

#include <opencv2/core.hpp>

#include "flatsight/sim/emulator.hpp"

using namespace flatsight::sim;

namespace {

Scenario base(int bit_depth) {
  Scenario s;
  s.camera.bit_depth = bit_depth;
  s.strip.head_gap_m = -10.0;
  DefectSpec d;
  d.type = DefectType::kWavyEdge;
  d.iunits = 30.0;
  d.wavelength_mm = 800.0;
  s.defects.push_back(d);
  d.type = DefectType::kCentreBuckle;
  d.iunits = 20.0;
  d.wavelength_mm = 1200.0;
  s.defects.push_back(d);
  return s;
}

Scenario all_adverse(int bit_depth) {
  Scenario s = base(bit_depth);
  auto& a = s.adverse;
  a.ambient.enabled = a.noise.enabled = a.saturation.enabled = a.specular.enabled =
      a.spots.enabled = a.haze.enabled = a.laser_degradation.enabled = a.motion_blur.enabled = true;
  return s;
}

void render(benchmark::State& state, const Scenario& s) {
  const StripEmulator emu(s, 1);
  cv::Mat image;
  FrameTruth truth;
  double t = 0.0;
  for (auto _ : state) {
    emu.render_into(t, image, truth);
    benchmark::DoNotOptimize(image.data);
    t += 0.025;
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * image.total() * image.elemSize());
}

void BM_MemcpyFrame8(benchmark::State& state) {
  std::vector<unsigned char> a(1280 * 1024, 7), b(1280 * 1024);
  for (auto _ : state) {
    std::memcpy(b.data(), a.data(), a.size());
    benchmark::DoNotOptimize(b.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * a.size());
}
void BM_MemcpyFrame16(benchmark::State& state) {
  std::vector<unsigned short> a(1280 * 1024, 7), b(1280 * 1024);
  for (auto _ : state) {
    std::memcpy(b.data(), a.data(), a.size() * 2);
    benchmark::DoNotOptimize(b.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * a.size() * 2);
}

void BM_RenderClean8(benchmark::State& state) { render(state, base(8)); }
void BM_RenderNoiseAmbient8(benchmark::State& state) {
  Scenario s = base(8);
  s.adverse.ambient.enabled = s.adverse.noise.enabled = true;
  render(state, s);
}
void BM_RenderAllAdverse8(benchmark::State& state) { render(state, all_adverse(8)); }
void BM_RenderAllAdverse16(benchmark::State& state) { render(state, all_adverse(16)); }
void BM_TruthOnly(benchmark::State& state) {
  const StripEmulator emu(base(8), 1);
  double t = 0.0;
  for (auto _ : state) {
    FrameTruth tr = emu.truth_at(t);
    benchmark::DoNotOptimize(tr.row.data());
    t += 0.025;
  }
}

}  // namespace

BENCHMARK(BM_MemcpyFrame8)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MemcpyFrame16)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderClean8)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderNoiseAmbient8)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderAllAdverse8)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderAllAdverse16)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TruthOnly)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
