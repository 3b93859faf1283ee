// compute_profile's passes on small hand-made windows: rows.hpp, ends.hpp, coverage.hpp.
#include <catch2/catch.hpp>

#include "profile/coverage.hpp"
#include "profile/ends.hpp"
#include "profile/rows.hpp"
#include "profile_window.hpp"

using namespace flatsight::flatness;
using flatsight::flatness::test::HandWindow;

TEST_CASE("mark_full_rows marks a row with one lost sample as not complete", "[flatness][passes]") {
  HandWindow hw(4, 3);
  hw.valid(1, 2) = 0;
  std::vector<std::uint8_t> full;
  profile::mark_full_rows(hw.window(), full);
  REQUIRE(full.size() == 3);
  CHECK(full[0] == 1);
  CHECK(full[1] == 0);
  CHECK(full[2] == 1);
}

TEST_CASE("start_profile sizes the output and refuses a window whose sizes do not agree",
          "[flatness][passes]") {
  HandWindow hw(5, 4);
  hw.start(0.0, 0.3);
  CHECK(hw.out.iunits.size() == 5);
  CHECK(hw.out.quality.flags == 0);
  CHECK(hw.sc.row_full.size() == 4);

  HandWindow bad(5, 4);
  bad.h.pop_back();
  profile::ProfileState sb{bad.window(), 5, 4, 0.0, 0.3, 0.3, 0.0, 0, bad.params, bad.sc, bad.out};
  CHECK_FALSE(profile::start_profile(sb, 0));
  CHECK((bad.out.quality.flags & quality_flags::kIntervalInvalid) != 0);
  CHECK(bad.out.zone_iunits.size() == static_cast<std::size_t>(bad.params.shape.zone_count));

  HandWindow empty(5, 4);
  profile::ProfileState se{empty.window(), 5, 4, 0.3, 0.3, 0.0, 0.0, 0, empty.params, empty.sc, empty.out};
  CHECK_FALSE(profile::start_profile(se, 0));
}

TEST_CASE("common_material starts the strip's first interval where the last fibre was first seen",
          "[flatness][passes]") {
  HandWindow hw(3, 6);  // rows at 0, 0.1, ... 0.5 m
  hw.strip_start = true;
  hw.params.max_gap_m = 0.25;  // fibre 2, first seen 0.2 m after the head, counts
  // Fibre 0 is seen from row 0, fibre 1 from row 1, fibre 2 from row 2.
  hw.valid(0, 1) = 0;
  hw.valid(0, 2) = 0;
  hw.valid(1, 2) = 0;
  auto st = hw.start(0.0, 0.5);
  REQUIRE(profile::common_material(st));
  CHECK(st.a == 0.2);
  CHECK(hw.out.start_m == 0.2);
  CHECK(st.b == 0.5);

  // Without the strip's head in the window nothing moves.
  hw.strip_start = false;
  auto st2 = hw.start(0.0, 0.5);
  REQUIRE(profile::common_material(st2));
  CHECK(st2.a == 0.0);
}

TEST_CASE("common_end takes the material position under an oblique laser", "[flatness][passes]") {
  HandWindow hw(2, 4);
  hw.strip_end = true;
  hw.height(3, 0) = 10.0;  // mm: the material 10 * tan lies behind the line
  hw.height(3, 1) = 0.0;
  const double k_tan = 1e-3;  // laser_tan 1 (45 degrees), m per mm
  const double b = profile::common_end(hw.window(), false, k_tan, 0.15, 0.35, hw.sc.have_prev);
  CHECK(b == Approx(0.29));
  // A fibre last seen more than the gap before the data's end does not count.
  hw.valid(3, 1) = 0;
  hw.valid(2, 1) = 0;
  hw.valid(1, 1) = 0;
  const double b2 = profile::common_end(hw.window(), false, 0.0, 0.15, 0.35, hw.sc.have_prev);
  CHECK(b2 == Approx(0.3));
}

TEST_CASE("common_material leaves an interval the data never reached invalid", "[flatness][passes]") {
  HandWindow hw(2, 3);
  hw.strip_start = true;
  hw.strip_end = true;
  for (std::size_t i = 0; i < 3; ++i) hw.valid(i, 0) = 0;
  hw.valid(0, 1) = 0;
  hw.valid(2, 1) = 0;  // fibre 1 only at row 1: its trace starts and ends at 0.1 m
  auto st = hw.start(0.0, 0.2);
  CHECK_FALSE(profile::common_material(st));
  CHECK((hw.out.quality.flags & quality_flags::kIntervalInvalid) != 0);
}

TEST_CASE("interval_coverage counts the faults and holes of the stretches inside the interval",
          "[flatness][passes]") {
  HandWindow hw(2, 5);  // rows at 0 .. 0.4 m, 1 ms apart
  hw.frames[2].hole_before = true;  // the stretch 0.1 .. 0.2 m is a hole
  hw.frames[2].flags = quality_flags::kSpeedMissing;
  hw.frames[2].speed_missing = true;
  hw.frames[4].frames_missing = 3;
  hw.frames[4].flags = quality_flags::kFrameGap;
  hw.frames[1].frames_rejected = 7;  // the stretch 0 .. 0.1 m, outside [0.1, 0.35]
  auto st = hw.start(0.1, 0.35);
  profile::interval_coverage(st);
  const ProfileQuality& q = hw.out.quality;
  CHECK(q.frames == 3);  // rows at 0.1, 0.2 and 0.3 m
  CHECK(q.holes == 1);
  CHECK(q.frames_speed_missing == 1);
  CHECK(q.frames_missing == 3);
  CHECK(q.frames_rejected == 0);
  CHECK(q.flags == (quality_flags::kSpeedMissing | quality_flags::kFrameGap));
  CHECK(st.covered_m == Approx(0.15));
  CHECK(q.coverage == Approx(0.15 / 0.25));
  CHECK(hw.out.start_stamp_ns == 1000000);
  CHECK(hw.out.end_stamp_ns == 3500000);
}
