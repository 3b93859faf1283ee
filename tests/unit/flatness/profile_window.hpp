#pragma once

// A small hand-made window for the tests of compute_profile's passes (libs/flatness/src/profile/):
// N fibres x F rows, rows `ds_m` apart, every sample valid and 0 mm until a test sets it.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "flatsight/flatness/integration.hpp"
#include "profile/rows.hpp"
#include "profile/state.hpp"

namespace flatsight::flatness::test {

struct HandWindow {
  std::size_t n, f;
  std::vector<FrameRecord> frames;
  std::vector<double> h;
  std::vector<std::uint8_t> v;
  std::vector<float> x;
  bool strip_start = false, strip_end = false;
  IntegrationParams params;
  ProfileScratch sc;
  FlatnessProfile out;

  HandWindow(std::size_t fibres, std::size_t rows, double ds_m = 0.1)
      : n(fibres), f(rows), frames(rows), h(fibres * rows, 0.0), v(fibres * rows, 1) {
    for (std::size_t i = 0; i < rows; ++i) {
      frames[i].s_m = static_cast<double>(i) * ds_m;
      frames[i].stamp_ns = static_cast<std::int64_t>(i) * 1000000;
    }
    params.fibre_count = static_cast<int>(fibres);
  }
  double& height(std::size_t i, std::size_t j) { return h[i * n + j]; }
  std::uint8_t& valid(std::size_t i, std::size_t j) { return v[i * n + j]; }
  FrameWindow window() const {
    FrameWindow w;
    w.frames = frames;
    w.heights_mm = h;
    w.valid = v;
    w.fibre_x_mm = x;
    w.fibre_count = static_cast<int>(n);
    w.strip_start = strip_start;
    w.strip_end = strip_end;
    return w;
  }
  /// The state of interval [a, b], after the first pass (output sized, complete rows marked).
  profile::ProfileState start(double a, double b) {
    profile::ProfileState st{window(), n, f, a, b, b - a, 0.0, 0, params, sc, out};
    profile::start_profile(st, 0);
    return st;
  }
};

}  // namespace flatsight::flatness::test
