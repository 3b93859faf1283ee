// Run-time mapping cost: 2048 stripe points through the look-up table (goal: <= 20 us), next to
// a copy of the same 2048 points (the memory floor) and the exact model (what the table saves).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "flatsight/geometry/laser_lut.hpp"

namespace {

using namespace flatsight::geometry;

struct Fixture {
  CameraModel cam = make_installation();
  LaserPlaneLut lut = LaserPlaneLut::build(cam);
  std::vector<StripePoint> points;
  Fixture() {
    // Two stripes across the image (strip surface and roll path): 2048 points, wavy rows.
    points.reserve(2048);
    for (int i = 0; i < 2048; ++i) {
      const int col = (i * 5) % 1280;
      const float row = 420.0f + (i < 1024 ? 0.0f : 90.0f) + 12.0f * std::sin(col * 0.01f) +
                        0.37f * static_cast<float>(i % 7);
      points.push_back({col, row});
    }
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

void BM_LutMap2048(benchmark::State& state) {
  Fixture& f = fixture();
  std::vector<LaserPointF> out(f.points.size());
  for (auto _ : state) {
    benchmark::DoNotOptimize(f.lut.map(f.points, out));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * 2048);
}
BENCHMARK(BM_LutMap2048);

void BM_Copy2048(benchmark::State& state) {
  Fixture& f = fixture();
  std::vector<StripePoint> out(f.points.size());
  for (auto _ : state) {
    std::memcpy(out.data(), f.points.data(), f.points.size() * sizeof(StripePoint));
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_Copy2048);

void BM_ExactModel2048(benchmark::State& state) {
  Fixture& f = fixture();
  for (auto _ : state) {
    double sum = 0.0;
    for (const StripePoint& p : f.points) sum += f.cam.image_to_laser_plane(p.col, p.row)->z_mm;
    benchmark::DoNotOptimize(sum);
  }
}
BENCHMARK(BM_ExactModel2048)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
