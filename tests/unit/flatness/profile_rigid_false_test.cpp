// compute_profile's passes on small hand-made windows: rigid_motion.hpp, false_points.hpp.
#include <catch2/catch.hpp>

#include <cmath>

#include "profile/false_points.hpp"
#include "profile/rigid_motion.hpp"
#include "profile_window.hpp"

using namespace flatsight::flatness;
using flatsight::flatness::test::HandWindow;

namespace {

// 20 fibres x 12 rows: every fibre carries the flutter 0.3 sin(i) mm; fibres 0..4 also wave
// (2 mm, their own phase), the others are flat at their own height.
HandWindow flutter_window() {
  HandWindow hw(20, 12);
  hw.params.rigid_min_fibres = 5;
  for (std::size_t i = 0; i < hw.f; ++i)
    for (std::size_t j = 0; j < hw.n; ++j) {
      const double wave = j < 5 ? 2.0 * std::sin(1.3 * static_cast<double>(i) + static_cast<double>(j)) : 0.0;
      hw.height(i, j) = 10.0 + 0.1 * static_cast<double>(j) + 0.3 * std::sin(static_cast<double>(i)) + wave;
    }
  return hw;
}

}  // namespace

TEST_CASE("accumulate_differences counts a sample only where both ends are valid, in both builds",
          "[flatness][passes]") {
  for (bool wide : {false, true}) {
    HandWindow hw(3, 4);
    for (std::size_t i = 0; i < 4; ++i)
      for (std::size_t j = 0; j < 3; ++j) hw.height(i, j) = static_cast<double>(i + 2 * j);
    hw.valid(2, 1) = 0;
    auto st = hw.start(0.0, 1.0);
    const profile::RowRange all{0, 4};
    if (wide) {
      profile::accumulate_differences<true>(st, all, profile::kNeighbours, 2);
    } else {
      profile::accumulate_differences<false>(st, all, profile::kNeighbours, 2);
    }
    // x = h[j] - h[j + 1] = -2 in every row; the pairs (0, 1) and (1, 2) lose row 2.
    CHECK(hw.sc.pair_count[0] == 3.0);
    CHECK(hw.sc.pair_count[1] == 3.0);
    CHECK(hw.sc.pair_sum[0] == -6.0);
    CHECK(hw.sc.pair_sum2[1] == 12.0);
  }
}

TEST_CASE("remove_rigid_motion subtracts the flat fibres' common trace from every fibre",
          "[flatness][passes]") {
  HandWindow hw = flutter_window();
  auto st = hw.start(0.0, 1.2);
  profile::remove_rigid_motion<false>(st);
  REQUIRE(st.w.heights_mm.data() == hw.sc.corrected.data());
  CHECK(hw.out.rigid_reference_fibres == 15);
  // The flutter's RMS over the rows: 0.3 sin(i), i = 0..11, less its mean.
  double mean = 0.0, ss = 0.0;
  for (std::size_t i = 0; i < hw.f; ++i) mean += std::sin(static_cast<double>(i)) / static_cast<double>(hw.f);
  for (std::size_t i = 0; i < hw.f; ++i) ss += std::pow(0.3 * (std::sin(static_cast<double>(i)) - mean), 2.0);
  CHECK(hw.out.rigid_motion_mm == Approx(std::sqrt(ss / static_cast<double>(hw.f))).epsilon(1e-9));
  for (std::size_t j = 5; j < hw.n; ++j)
    for (std::size_t i = 1; i < hw.f; ++i)
      CHECK(hw.sc.corrected[i * hw.n + j] == Approx(hw.sc.corrected[j]).margin(1e-9));
}

TEST_CASE("remove_rigid_motion leaves a strip waving all across as it is", "[flatness][passes]") {
  HandWindow hw(20, 12);
  hw.params.rigid_min_fibres = 5;
  for (std::size_t i = 0; i < hw.f; ++i)
    for (std::size_t j = 0; j < hw.n; ++j) hw.height(i, j) = 3.0 * std::sin(static_cast<double>(i));
  auto st = hw.start(0.0, 1.2);
  profile::remove_rigid_motion<true>(st);
  // Every fibre agrees with its neighbours, but the common trace is as large as any fibre's: no
  // flat part to take as the reference.
  CHECK(st.w.heights_mm.data() == hw.h.data());
  CHECK(hw.out.rigid_reference_fibres == 0);
}

TEST_CASE("fill_trace_gaps interpolates between rows and holds beyond them", "[flatness][passes]") {
  std::vector<double> t = {NAN, 1.0, NAN, NAN, 4.0, NAN};
  REQUIRE(profile::fill_trace_gaps(t, t.size()));
  CHECK(t == std::vector<double>{1.0, 1.0, 2.0, 3.0, 4.0, 4.0});
  std::vector<double> none = {NAN, NAN};
  CHECK_FALSE(profile::fill_trace_gaps(none, 2));
}

TEST_CASE("leave_out_false_points drops a spike in an inner row and keeps a wave",
          "[flatness][passes]") {
  for (bool wide : {false, true}) {
    HandWindow hw(3, 8, 0.05);
    for (std::size_t i = 0; i < hw.f; ++i) {
      hw.height(i, 0) = 5.0 * std::sin(0.6 * static_cast<double>(i));  // a wave, 10 mm p-p
      hw.height(i, 2) = 1.0;
    }
    hw.height(4, 2) = 9.0;  // a reflection 8 mm above its neighbours
    auto st = hw.start(0.0, 0.35);
    if (wide) {
      profile::leave_out_false_points<true>(st);
    } else {
      profile::leave_out_false_points<false>(st);
    }
    CHECK(hw.out.quality.points_despiked == 1);
    REQUIRE(st.w.valid.data() == hw.sc.despiked.data());
    CHECK(st.w.valid[4 * 3 + 2] == 0);
    CHECK(hw.sc.row_full[4] == 0);
    CHECK(hw.v[4 * 3 + 2] == 1);  // the window's own validity is left alone
  }
}

TEST_CASE("leave_out_false_points looks past a lost neighbour and judges the end rows",
          "[flatness][passes]") {
  HandWindow hw(2, 8);
  for (std::size_t i = 0; i < hw.f; ++i) hw.height(i, 0) = hw.height(i, 1) = 2.0;
  hw.valid(3, 0) = 0;
  hw.height(4, 0) = 8.0;  // its neighbour before is lost: judged against rows 2 and 5
  hw.height(0, 1) = -6.0;  // first row: 8 mm off the line through rows 1 and 2 (> twice 3 mm)
  auto st = hw.start(0.0, 0.7);
  profile::leave_out_false_points<false>(st);
  CHECK(hw.out.quality.points_despiked == 2);
  CHECK(st.w.valid[4 * 2 + 0] == 0);
  CHECK(st.w.valid[0 * 2 + 1] == 0);

  // 5 mm off the line is not false in an end row (the threshold there is 6 mm).
  HandWindow soft(1, 4);
  soft.height(0, 0) = 5.0;
  auto s2 = soft.start(0.0, 0.3);
  profile::leave_out_false_points<true>(s2);
  CHECK(soft.out.quality.points_despiked == 0);
}
