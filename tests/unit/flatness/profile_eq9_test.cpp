// compute_profile's passes on small hand-made windows: eq9.hpp, waves.hpp, iunits.hpp.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>

#include "profile/coverage.hpp"
#include "profile/eq9.hpp"
#include "profile/iunits.hpp"
#include "profile/waves.hpp"
#include "profile_window.hpp"

using namespace flatsight::flatness;
using flatsight::flatness::test::HandWindow;

namespace {

constexpr double kPi = 3.14159265358979323846;

// 2 fibres x 5 rows 0.1 m apart over [0, 0.4]: fibre 0 flat, fibre 1 rising 10 mm per row.
HandWindow ramp_window() {
  HandWindow hw(2, 5);
  for (std::size_t i = 0; i < hw.f; ++i) hw.height(i, 1) = 10.0 * static_cast<double>(i);
  return hw;
}

template <bool kWide>
void lengths(HandWindow& hw, double a, double b) {
  auto st = hw.start(a, b);
  profile::interval_coverage(st);
  profile::fibre_lengths<kWide>(st);
}

}  // namespace

TEST_CASE("fibre_lengths sums the chords' excess over the flat length", "[flatness][passes]") {
  HandWindow hw = ramp_window();
  lengths<false>(hw, 0.0, 0.4);
  const double chord = std::sqrt(0.01 * 0.01 + 0.1 * 0.1) - 0.1;  // per row, m
  CHECK(hw.sc.excess_m[0] == 0.0);
  CHECK(hw.sc.excess_m[1] == Approx(4.0 * chord).epsilon(1e-9));
  CHECK(hw.sc.fibre_ok[0] == 1);
  CHECK(hw.sc.fibre_ok[1] == 1);
  CHECK(hw.sc.count[1] == 5.0);  // the trace sums: every row inside [a, b]
  CHECK(hw.sc.sum_h[1] == Approx(100.0));
}

TEST_CASE("fibre_lengths bridges a lost sample and clips the chords to the interval",
          "[flatness][passes]") {
  HandWindow hw = ramp_window();
  hw.params.max_gap_m = 0.25;  // the bridged chord is 0.2 m long
  hw.valid(2, 1) = 0;
  lengths<false>(hw, 0.05, 0.4);
  const double chord = std::sqrt(0.01 * 0.01 + 0.1 * 0.1) - 0.1;
  CHECK(hw.sc.interpolated[1] == 1);
  CHECK(hw.sc.fibre_ok[1] == 1);
  CHECK(hw.sc.excess_m[1] == Approx(3.5 * chord).epsilon(1e-9));  // half of the first chord
}

TEST_CASE("fibre_lengths makes a fibre invalid across a gap longer than max_gap_m",
          "[flatness][passes]") {
  HandWindow hw = ramp_window();
  hw.valid(1, 1) = 0;
  hw.valid(2, 1) = 0;  // rows 0 .. 3: 0.3 m, above the default 0.15 m
  lengths<true>(hw, 0.0, 0.4);
  CHECK(hw.sc.fibre_ok[0] == 1);
  CHECK(hw.sc.fibre_ok[1] == 0);
  CHECK(hw.sc.interpolated[1] == 2);
}

TEST_CASE("fibre_lengths gives the same bits in both builds", "[flatness][passes]") {
  HandWindow narrow = ramp_window(), wide = ramp_window();
  for (HandWindow* hw : {&narrow, &wide}) {
    hw->params.laser_tan = 1.0;
    hw->valid(2, 0) = 0;
    hw->valid(3, 1) = 0;
    hw->frames[4].hole_before = true;
  }
  lengths<false>(narrow, 0.0, 0.4);
  lengths<true>(wide, 0.0, 0.4);
  CHECK(std::memcmp(narrow.sc.excess_m.data(), wide.sc.excess_m.data(), 2 * sizeof(double)) == 0);
  CHECK(narrow.sc.interpolated == wide.sc.interpolated);
  CHECK(narrow.sc.fibre_ok == wide.sc.fibre_ok);
  CHECK(std::memcmp(narrow.sc.sum_h2.data(), wide.sc.sum_h2.data(), 2 * sizeof(double)) == 0);
}

TEST_CASE("waves gives a sinusoid's height, wavelength and steepness", "[flatness][passes]") {
  for (bool wide : {false, true}) {
    HandWindow hw(2, 41, 0.05);  // 2 m
    for (std::size_t i = 0; i < hw.f; ++i) {
      const double s = hw.frames[i].s_m;
      hw.height(i, 0) = 2.0 * std::sin(2.0 * kPi * s / 0.5 + 0.3);  // 4 mm p-p, 0.5 m
      hw.height(i, 1) = 0.01 * std::sin(2.0 * kPi * s / 0.5);      // below the wave floor
    }
    auto st = hw.start(0.0, 2.0);
    profile::interval_coverage(st);
    if (wide) {
      profile::fibre_lengths<true>(st);
      profile::waves<true>(st);
    } else {
      profile::fibre_lengths<false>(st);
      profile::waves<false>(st);
    }
    CHECK(hw.out.wave_height_mm[0] == Approx(4.0).epsilon(0.03));
    CHECK(hw.out.wavelength_m[0] == Approx(0.5).epsilon(0.02));
    CHECK(hw.out.steepness_pct[0] == Approx(0.8).epsilon(0.04));
    CHECK(hw.out.wave_height_mm[1] == 0.0);
    CHECK(hw.out.steepness_pct[1] == 0.0);
  }
}

TEST_CASE("steepness falls back to the fibre's elongation with less than a wave",
          "[flatness][passes]") {
  HandWindow hw(1, 11);  // 1 m, a quarter of a 4 m wave: one crossing
  for (std::size_t i = 0; i < hw.f; ++i) hw.height(i, 0) = 3.0 * std::sin(0.5 * kPi * hw.frames[i].s_m - 0.7);
  auto st = hw.start(0.0, 1.0);
  profile::interval_coverage(st);
  profile::fibre_lengths<false>(st);
  profile::waves<false>(st);
  const double e = hw.sc.excess_m[0] / st.covered_m;
  CHECK(hw.out.steepness_pct[0] == Approx((200.0 / kPi) * std::sqrt(e)));
  CHECK(hw.out.wavelength_m[0] == Approx(kPi * hw.out.wave_height_mm[0] * 1e-3 / (2.0 * std::sqrt(e))));
}

TEST_CASE("iunits takes each reference over the valid fibres", "[flatness][passes]") {
  for (ReferenceFibre ref : {ReferenceFibre::kShortest, ReferenceFibre::kCentre, ReferenceFibre::kMean}) {
    HandWindow hw(4, 2);
    hw.params.reference = ref;
    auto st = hw.start(0.0, 2.0);
    st.covered_m = 2.0;
    hw.sc.excess_m = {1e-5, 2e-5, 0.0, 4e-5};
    hw.sc.fibre_ok = {1, 1, 0, 1};
    hw.sc.interpolated = {0, 3, 0, 1};
    profile::iunits(st);
    const double ref_excess = ref == ReferenceFibre::kShortest ? 1e-5 : ref == ReferenceFibre::kCentre ? 2e-5 : 7e-5 / 3.0;
    CHECK(hw.out.reference_fibre == (ref == ReferenceFibre::kShortest ? 0 : ref == ReferenceFibre::kCentre ? 1 : -1));
    CHECK(hw.out.reference_length_m == Approx(2.0 + ref_excess));
    CHECK(hw.out.iunits[3] == Approx((4e-5 - ref_excess) / (2.0 + ref_excess) * 1e5));
    CHECK(hw.out.iunits[2] == 0.0);
    CHECK(hw.out.fibre_valid == std::vector<std::uint8_t>{1, 1, 0, 1});
    CHECK(hw.out.quality.fibres_invalid == 1);
    CHECK(hw.out.quality.points_interpolated == 4);
    CHECK(hw.out.quality.flags == (quality_flags::kFibresInvalid | quality_flags::kFibresInterpolated));
    CHECK(hw.out.quality.fibre_valid_fraction == 0.75);
    CHECK(hw.out.range_iunits == Approx(3e-5 / (2.0 + ref_excess) * 1e5));
  }
}

TEST_CASE("fibre_positions averages the rows inside the interval", "[flatness][passes]") {
  HandWindow hw(2, 3);
  hw.x = {0.0F, 10.0F, 2.0F, 12.0F, 100.0F, 100.0F};
  auto st = hw.start(0.0, 0.15);
  profile::fibre_positions(st);
  CHECK(hw.out.fibre_x_mm == std::vector<float>{1.0F, 11.0F});
}

TEST_CASE("shape_and_usability marks a profile with too few valid fibres not usable",
          "[flatness][passes]") {
  HandWindow hw(4, 2);
  auto st = hw.start(0.0, 0.1);
  st.covered_m = 0.1;
  hw.out.quality.coverage = 1.0;
  hw.sc.excess_m.assign(4, 0.0);
  hw.sc.fibre_ok = {1, 1, 1, 0};
  hw.sc.interpolated.assign(4, 0);
  profile::iunits(st);
  profile::shape_and_usability(st);
  CHECK_FALSE(hw.out.quality.usable);  // 3 of 4 fibres, below min_valid_fibre_fraction 0.9
  CHECK((hw.out.quality.flags & quality_flags::kIntervalInvalid) != 0);
  CHECK(hw.out.zone_iunits.size() == static_cast<std::size_t>(hw.params.shape.zone_count));
}
