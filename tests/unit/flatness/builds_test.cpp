// The two builds of compute_profile (x86-64 baseline and x86-64-v3) give the same profiles to the
// bit, so that a recording replayed on any machine gives the profiles of the live run.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "flatsight/flatness/integration.hpp"

using namespace flatsight::flatness;

namespace {

constexpr double kPi = 3.14159265358979323846;

// How a test window is made.
struct Spec {
  int frames = 41;
  int fibres = 200;
  double lost = 0.01;      // fraction of samples lost at random
  bool nan_lost = false;   // lost samples hold NaN (as the services store them), else a number
  bool head = false;       // the window starts at the strip's head
  bool tail = false;       // the strip ends inside the window
};

// One window of `frames` rows over about [0, 2] m: waves on the edges, a flat middle (so that the
// rigid-motion removal has a reference), the strip's flutter, sensor noise, lost samples, whole
// lost rows, false points and a hole.
struct Window {
  std::vector<FrameRecord> records;
  std::vector<double> heights;
  std::vector<std::uint8_t> valid;
  std::vector<float> x_mm;
  Spec spec;

  Window(const Spec& sp, std::uint32_t seed) : spec(sp) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, 0.04);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    const auto f = static_cast<std::size_t>(sp.frames);
    const auto n = static_cast<std::size_t>(sp.fibres);
    const int frames = sp.frames;
    records.resize(f);
    heights.resize(f * n);
    valid.assign(f * n, 1);
    x_mm.resize(f * n);
    const double step = 2.2 / (frames - 1);
    for (std::size_t i = 0; i < f; ++i) {
      // Uneven frame spacing (speed changes; still increasing) and a start before the interval.
      const double k = static_cast<double>(i);
      const double s = -0.1 + step * (k + 0.3 * std::sin(k));
      records[i].s_m = s;
      records[i].stamp_ns = static_cast<std::int64_t>(i) * 25'000'000LL;
      records[i].speed_mps = 2.0;
      const double flutter =
          0.3 * std::sin(2.0 * kPi * s / 1.5) + 0.1 * std::sin(2.0 * kPi * s / 0.6);
      for (std::size_t j = 0; j < n; ++j) {
        const double u = (2.0 * static_cast<double>(j) + 1.0) / static_cast<double>(n) - 1.0;
        const double edge = std::max(0.0, std::fabs(u) - 0.5) * 2.0;  // 0 in the middle half
        const double wave = 4.0 * edge * edge * std::sin(2.0 * kPi * s / (u < 0 ? 0.8 : 1.1) + u);
        heights[i * n + j] = 5.0 + flutter + wave + noise(rng);
        x_mm[i * n + j] = static_cast<float>(750.0 * u);
        if (unit(rng) < sp.lost) valid[i * n + j] = 0;  // lost samples
        if (unit(rng) < 0.003) heights[i * n + j] += unit(rng) < 0.5 ? 3.0 : -3.0;  // false points
      }
    }
    // A lost run of one fibre; with frames close enough to bridge it, a row lost across the width;
    // a hole in the frames.
    for (std::size_t i = 10; i < 14 && i < f; ++i) valid[i * n + n / 5] = 0;
    if (f > 30) {
      std::fill_n(valid.begin() + static_cast<std::ptrdiff_t>(20 * n), n, std::uint8_t{0});
      records[30].hole_before = true;
    }
    // The strip's tail: nothing after the second-to-last row in the last fibres.
    if (sp.tail)
      for (std::size_t j = n - n / 4; j < n; ++j) valid[(f - 1) * n + j] = 0;
    if (sp.nan_lost)
      for (std::size_t k = 0; k < valid.size(); ++k)
        if (valid[k] == 0) heights[k] = k % 7 == 0 ? INFINITY : NAN;
  }

  FrameWindow window() const {
    FrameWindow w{records, heights, valid, x_mm, spec.fibres};
    w.strip_start = spec.head;
    w.strip_end = spec.tail;
    return w;
  }
};

// The first field in which two profiles differ in any bit, or "" when they are the same.
std::string first_difference(const FlatnessProfile& a, const FlatnessProfile& b) {
  std::ostringstream where;
  auto scalar = [&](const char* name, const auto& x, const auto& y) {
    if (where.tellp() == 0 && std::memcmp(&x, &y, sizeof(x)) != 0) where << name;
  };
  auto vec = [&](const char* name, const auto& x, const auto& y) {
    if (where.tellp() != 0) return;
    if (x.size() != y.size()) {
      where << name << " (size " << x.size() << " against " << y.size() << ")";
      return;
    }
    for (std::size_t k = 0; k < x.size(); ++k)
      if (std::memcmp(&x[k], &y[k], sizeof(x[k])) != 0) {
        where << name << "[" << k << "]";
        return;
      }
  };
  scalar("start_m", a.start_m, b.start_m);
  scalar("end_m", a.end_m, b.end_m);
  scalar("start_stamp_ns", a.start_stamp_ns, b.start_stamp_ns);
  scalar("end_stamp_ns", a.end_stamp_ns, b.end_stamp_ns);
  scalar("reference_fibre", a.reference_fibre, b.reference_fibre);
  scalar("reference_length_m", a.reference_length_m, b.reference_length_m);
  scalar("integrated_length_m", a.integrated_length_m, b.integrated_length_m);
  vec("fibre_x_mm", a.fibre_x_mm, b.fibre_x_mm);
  vec("length_m", a.length_m, b.length_m);
  vec("iunits", a.iunits, b.iunits);
  vec("steepness_pct", a.steepness_pct, b.steepness_pct);
  vec("wave_height_mm", a.wave_height_mm, b.wave_height_mm);
  vec("wavelength_m", a.wavelength_m, b.wavelength_m);
  vec("fibre_valid", a.fibre_valid, b.fibre_valid);
  vec("zone_iunits", a.zone_iunits, b.zone_iunits);
  vec("shape_coefficients", a.shape_coefficients, b.shape_coefficients);
  scalar("shape_residual_iu", a.shape_residual_iu, b.shape_residual_iu);
  scalar("defect", a.defect, b.defect);
  scalar("defect_score", a.defect_score, b.defect_score);
  scalar("max_iunits", a.max_iunits, b.max_iunits);
  scalar("range_iunits", a.range_iunits, b.range_iunits);
  scalar("rigid_motion_mm", a.rigid_motion_mm, b.rigid_motion_mm);
  scalar("rigid_reference_fibres", a.rigid_reference_fibres, b.rigid_reference_fibres);
  const ProfileQuality& p = a.quality;
  const ProfileQuality& q = b.quality;
  scalar("quality.flags", p.flags, q.flags);
  scalar("quality.frames", p.frames, q.frames);
  scalar("quality.holes", p.holes, q.holes);
  scalar("quality.points_interpolated", p.points_interpolated, q.points_interpolated);
  scalar("quality.points_despiked", p.points_despiked, q.points_despiked);
  scalar("quality.fibres_invalid", p.fibres_invalid, q.fibres_invalid);
  scalar("quality.coverage", p.coverage, q.coverage);
  scalar("quality.fibre_valid_fraction", p.fibre_valid_fraction, q.fibre_valid_fraction);
  scalar("quality.usable", p.usable, q.usable);
  return where.str();
}

}  // namespace

TEST_CASE("the baseline and x86-64-v3 builds of the profile give the same bits", "[flatness]") {
  if (!x86_64_v3_supported()) {
    // Then compute_profile only ever runs the baseline build here, and there is nothing to compare.
    WARN("this processor cannot run the x86-64-v3 build: not compared");
    return;
  }
  // Fibre counts that are not a multiple of four leave loop remainders; few lost samples leave
  // runs of complete rows (the fast paths); NaN and inf heights of lost samples must not leak.
  const Spec specs[] = {
      {.frames = 24, .fibres = 200, .lost = 0.01, .nan_lost = false, .head = false, .tail = false},
      {.frames = 41, .fibres = 200, .lost = 0.01, .nan_lost = true, .head = true, .tail = false},
      {.frames = 100, .fibres = 200, .lost = 0.01, .nan_lost = true, .head = false, .tail = true},
      {.frames = 41, .fibres = 203, .lost = 0.001, .nan_lost = true, .head = false, .tail = false},
      {.frames = 100, .fibres = 201, .lost = 0.0005, .nan_lost = false, .head = true, .tail = true},
      {.frames = 41, .fibres = 7, .lost = 0.001, .nan_lost = true, .head = false, .tail = false},
  };
  int compared = 0, windows_compensated = 0;
  std::uint32_t seed = 11;
  for (const Spec& spec : specs) {
    const Window data(spec, seed++);
    int compensated = 0, despiked = 0;
    for (const double laser_tan : {0.0, 1.0}) {
      for (const bool rigid : {true, false}) {
        for (const ReferenceFibre ref :
             {ReferenceFibre::kMean, ReferenceFibre::kShortest, ReferenceFibre::kCentre}) {
          IntegrationParams params;
          params.laser_tan = laser_tan;
          params.rigid_motion_compensation = rigid;
          params.reference = ref;
          params.max_gap_m = 0.3;  // a lost sample at 24 frames per interval is bridged
          ProfileScratch scratch_a, scratch_b;
          FlatnessProfile base, v3;
          REQUIRE(compute_profile_build(ProfileBuild::kBaseline, data.window(), 3, 0.0, 2.0,
                                        params, scratch_a, base));
          REQUIRE(compute_profile_build(ProfileBuild::kX86_64_v3, data.window(), 3, 0.0, 2.0,
                                        params, scratch_b, v3));
          INFO(spec.frames << " frames, " << spec.fibres << " fibres, lost " << spec.lost
                           << ", laser_tan " << laser_tan << ", rigid " << rigid
                           << ", reference " << static_cast<int>(ref));
          CHECK(first_difference(base, v3) == "");
          // And compute_profile itself runs that build on this processor.
          FlatnessProfile dispatched;
          compute_profile(data.window(), 3, 0.0, 2.0, params, scratch_a, dispatched);
          CHECK(first_difference(dispatched, v3) == "");
          ++compared;
          compensated += base.rigid_reference_fibres > 0 ? 1 : 0;
          despiked += base.quality.points_despiked > 0 ? 1 : 0;
          // The profiles are real ones, not empty ones that would agree trivially.
          CHECK(base.quality.usable);
          CHECK(base.quality.points_interpolated > 0);
          CHECK(base.max_iunits > 1.0);
          for (std::size_t j = 0; j < base.iunits.size(); ++j) CHECK(std::isfinite(base.iunits[j]));
        }
      }
    }
    INFO(spec.frames << " frames, " << spec.fibres << " fibres, lost " << spec.lost);
    // Each window exercised the false-point check.
    CHECK(despiked > 0);
    windows_compensated += compensated > 0 ? 1 : 0;
  }
  // And most windows the rigid-motion removal (whether a flat reference is found depends on the
  // lost samples; the 7-fibre window has too few fibres for one).
  CHECK(windows_compensated >= 3);
  CHECK(compared == 72);
}
