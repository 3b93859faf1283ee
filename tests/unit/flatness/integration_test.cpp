// Eq. (9) fibre lengths, intervals, reference fibres and faults of the streaming integrator.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <vector>

#include "flatsight/flatness/integration.hpp"

using namespace flatsight::flatness;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Constant-speed strip passing at `fps`, frames every 1/fps s; heights from `height(j, s)` (mm).
struct Line {
  IntegrationParams params;
  double speed_mps = 1.0;
  double fps = 100.0;
  double length_m = 10.005;
  std::int64_t t0_ns = 1'000'000'000;
  std::function<double(int, double)> height = [](int, double) { return 0.0; };
  std::function<bool(int, std::size_t)> valid = [](int, std::size_t) { return true; };
  // Hooks to break the input: return false to skip the frame / speed sample.
  std::function<bool(std::size_t)> send_frame = [](std::size_t) { return true; };
  std::function<double(std::size_t, double)> speed_of = [](std::size_t, double v) { return v; };

  std::int64_t stamp(std::size_t i) const {
    return t0_ns + static_cast<std::int64_t>(std::llround(static_cast<double>(i) * 1e9 / fps));
  }

  std::vector<FlatnessProfile> run() const {
    FlatnessIntegrator integ(params);
    integ.begin_strip("S1");
    const int n = params.fibre_count;
    std::vector<double> h(static_cast<std::size_t>(n));
    std::vector<std::uint8_t> ok(static_cast<std::size_t>(n));
    std::vector<FlatnessProfile> out;
    const auto frames = static_cast<std::size_t>(std::floor(length_m / speed_mps * fps)) + 1;
    for (std::size_t i = 0; i < frames; ++i) {
      const double s = speed_mps * static_cast<double>(i) / fps;
      integ.add_speed(stamp(i), speed_of(i, speed_mps));
      if (!send_frame(i)) continue;
      for (int j = 0; j < n; ++j) {
        h[static_cast<std::size_t>(j)] = height(j, s);
        ok[static_cast<std::size_t>(j)] = valid(j, i) ? 1 : 0;
      }
      integ.add_frame(i, stamp(i), h, ok);
      FlatnessProfile p;
      while (integ.pop_profile(p)) out.push_back(p);
    }
    integ.end_strip();
    FlatnessProfile p;
    while (integ.pop_profile(p)) out.push_back(p);
    return out;
  }
};

// Closed form of the paper's relation: sinusoid of peak-to-peak H, wavelength lambda.
double closed_form_iu(double h_mm, double lambda_m) {
  const double r = kPi * h_mm * 1e-3 / (2.0 * lambda_m);
  return r * r * 1e5;
}

// Exact arc length excess of the same sinusoid (complete elliptic integral), I-units.
double exact_iu(double h_mm, double lambda_m) {
  const double a = kPi * h_mm * 1e-3 / lambda_m;  // maximum slope
  const double k = std::sqrt(a * a / (1.0 + a * a));
  return ((2.0 / kPi) * std::sqrt(1.0 + a * a) * std::comp_ellint_2(k) - 1.0) * 1e5;
}

bool all_finite(const FlatnessProfile& p) {
  for (double v : p.iunits) if (!std::isfinite(v)) return false;
  for (double v : p.steepness_pct) if (!std::isfinite(v)) return false;
  for (double v : p.shape_coefficients) if (!std::isfinite(v)) return false;
  for (double v : p.zone_iunits) if (!std::isfinite(v)) return false;
  return std::isfinite(p.max_iunits) && std::isfinite(p.range_iunits) && std::isfinite(p.quality.coverage);
}

// Fibre j of 40: wavelengths 0.5, 1, 2 m in turn, amplitudes giving 0..500 closed-form I-units.
struct Waves {
  int n = 40;
  double lambda(int j) const { return j % 3 == 0 ? 0.5 : (j % 3 == 1 ? 1.0 : 2.0); }
  double target_iu(int j) const { return 500.0 * j / (n - 1); }
  double pp_mm(int j) const { return 2.0 * lambda(j) / kPi * std::sqrt(target_iu(j) * 1e-5) * 1e3; }
  double height(int j, double s) const {
    return 10.0 + 0.5 * pp_mm(j) * std::sin(2.0 * kPi * s / lambda(j));
  }
};

// Four fibres with the same 1 m, 8 mm peak-to-peak waves (so every fibre's I-units are 0 when
// all are integrated over the same material), mean reference.
Line identical_waves() {
  Line line;
  line.params.fibre_count = 4;
  line.params.reference = ReferenceFibre::kMean;
  line.height = [](int, double s) { return 4.0 * std::sin(2.0 * kPi * s); };
  return line;
}

}  // namespace

TEST_CASE("eq. (9) gives the closed-form I-units of sinusoidal waves of 0 to 500 I-units", "[flatness]") {
  Waves w;
  Line line;
  line.params.fibre_count = w.n;
  line.params.reference = ReferenceFibre::kShortest;  // fibre 0 is flat: I_j is its own elongation
  line.length_m = 4.0;
  line.height = [&](int j, double s) { return w.height(j, s); };
  const auto profiles = line.run();
  REQUIRE(profiles.size() == 2);
  for (const auto& p : profiles) {
    REQUIRE(p.quality.usable);
    CHECK(p.reference_fibre == 0);
    for (int j = 0; j < w.n; ++j) {
      const double lam = w.lambda(j);
      const double a = kPi * w.pp_mm(j) * 1e-3 / lam;
      const double k = 2.0 * kPi / lam;
      const double step = line.speed_mps / line.fps;
      const double closed = closed_form_iu(w.pp_mm(j), lam);
      const double exact = exact_iu(w.pp_mm(j), lam);
      // Against the exact arc length, the only error is eq. (9)'s chords: each chord of length d
      // misses about d^2 h''^2 / 24 of its length, i.e. a fraction (d k)^2 / 12 of the excess
      // (0.13 % at d = 1 cm, lambda = 0.5 m); allow 1.5x that plus 1e-6 I for rounding.
      const double chord_tol = exact * 1.5 * (step * k) * (step * k) / 12.0 + 1e-6;
      CHECK(std::fabs(p.iunits[static_cast<std::size_t>(j)] - exact) <= chord_tol);
      // Against the closed form (pi H / 2 lambda)^2 1e5, add its own truncation: the next term of
      // the series of the arc length is -3 a^4 / 64, a fraction 3 a^2 / 16 of the result (0.37 %
      // at 500 I-units).
      const double closed_tol = chord_tol + closed * 1.5 * 3.0 * a * a / 16.0;
      CHECK(std::fabs(p.iunits[static_cast<std::size_t>(j)] - closed) <= closed_tol);
    }
  }
}

TEST_CASE("steepness and wavelength of sinusoidal fibres follow eq. (2)", "[flatness]") {
  Waves w;
  Line line;
  line.params.fibre_count = w.n;
  line.length_m = 2.5;
  line.height = [&](int j, double s) { return w.height(j, s); };
  const auto profiles = line.run();
  REQUIRE(profiles.size() == 1);
  const auto& p = profiles[0];
  CHECK(p.steepness_pct[0] == 0.0);  // a flat fibre has no wave
  for (int j = 1; j < w.n; ++j) {
    const auto jj = static_cast<std::size_t>(j);
    // Whole wavelengths in the interval: H from the RMS and lambda from the crossings are exact up
    // to sampling (100 samples per wavelength or more); 2 % covers it.
    CHECK(p.wavelength_m[jj] == Approx(w.lambda(j)).epsilon(0.02));
    CHECK(p.wave_height_mm[jj] == Approx(w.pp_mm(j)).epsilon(0.02));
    CHECK(p.steepness_pct[jj] == Approx(100.0 * w.pp_mm(j) * 1e-3 / w.lambda(j)).epsilon(0.03));
  }
}

TEST_CASE("1 % steepness is about 24.7 I-units", "[flatness]") {
  // The house rule of thumb, from the closed form: (pi * 0.01 / 2)^2 * 1e5 = 24.67.
  CHECK(closed_form_iu(10.0, 1.0) == Approx(24.674).epsilon(1e-4));
}

TEST_CASE("overlapping intervals give the expected number and positions of profiles", "[flatness]") {
  for (double overlap : {0.0, 0.5, 0.75}) {
    Line line;
    line.params.fibre_count = 8;
    line.params.interval_m = 2.0;
    line.params.overlap = overlap;
    line.length_m = 10.05;
    const auto profiles = line.run();
    const double step = 2.0 * (1.0 - overlap);
    const auto expected = static_cast<std::size_t>(std::floor((10.05 - 2.0) / step + 1e-9)) + 1;
    INFO("overlap " << overlap);
    REQUIRE(profiles.size() == expected);
    for (std::size_t k = 0; k < profiles.size(); ++k) {
      CHECK(profiles[k].interval == k);
      CHECK(profiles[k].start_m == Approx(k * step).margin(1e-12));
      CHECK(profiles[k].end_m == Approx(k * step + 2.0).margin(1e-12));
      CHECK(profiles[k].quality.coverage == Approx(1.0).margin(1e-9));
      CHECK(profiles[k].strip_id == "S1");
    }
  }
}

TEST_CASE("an overlapping interval sees half of each interval it straddles (Fig. 4)", "[flatness]") {
  // Fibre 1 is flat over the first 2 m and wavy after: i1 = [0,2] flat, i1' = [1,3] half wavy,
  // i2 = [2,4] wavy.
  Line line;
  line.params.fibre_count = 2;
  line.params.overlap = 0.5;
  line.params.reference = ReferenceFibre::kShortest;
  line.length_m = 4.005;
  line.height = [](int j, double s) { return j == 1 && s >= 2.0 ? 5.0 * std::sin(2.0 * kPi * (s - 2.0) / 0.5) : 0.0; };
  const auto p = line.run();
  REQUIRE(p.size() == 3);
  CHECK(p[0].iunits[1] == Approx(0.0).margin(1e-9));
  CHECK(p[2].iunits[1] == Approx(closed_form_iu(10.0, 0.5)).epsilon(0.01));
  // I-units are relative to the (same flat) length: half the wavy length gives half the I-units.
  CHECK(p[1].iunits[1] == Approx(0.5 * p[2].iunits[1]).epsilon(1e-3));
}

TEST_CASE("each reference fibre choice sets the zero of the profile as documented", "[flatness]") {
  // Fibre j of 11 carries a 1 m wave of 10*j I-units, except fibre 3 which is flat.
  auto target = [](int j) { return j == 3 ? 0.0 : 10.0 * (j + 1); };
  Line line;
  line.params.fibre_count = 11;
  line.length_m = 2.005;
  line.height = [&](int j, double s) {
    const double pp = 2.0 * 1.0 / kPi * std::sqrt(target(j) * 1e-5) * 1e3;
    return 0.5 * pp * std::sin(2.0 * kPi * s);
  };
  std::vector<FlatnessProfile> by_ref;
  for (ReferenceFibre r : {ReferenceFibre::kShortest, ReferenceFibre::kCentre, ReferenceFibre::kMean}) {
    line.params.reference = r;
    const auto p = line.run();
    REQUIRE(p.size() == 1);
    CHECK(p[0].reference == r);
    by_ref.push_back(p[0]);
  }
  const auto& shortest = by_ref[0];
  const auto& centre = by_ref[1];
  const auto& mean = by_ref[2];
  CHECK(shortest.reference_fibre == 3);
  CHECK(shortest.iunits[3] == 0.0);
  for (double v : shortest.iunits) CHECK(v >= 0.0);
  CHECK(centre.reference_fibre == 5);
  CHECK(centre.iunits[5] == 0.0);
  CHECK(mean.reference_fibre == -1);
  double sum = 0.0;
  for (double v : mean.iunits) sum += v;
  CHECK(sum == Approx(0.0).margin(1e-9));
  // The shape does not depend on the reference: (I_j - I_0) * L_ref = (L_j - L_0) * 1e5 whatever
  // the reference (differences of I-units alone differ by the ratio of the L_ref, ~1e-3 here).
  for (std::size_t j = 0; j < 11; ++j) {
    const double d_mean = (mean.iunits[j] - mean.iunits[0]) * mean.reference_length_m;
    CHECK((shortest.iunits[j] - shortest.iunits[0]) * shortest.reference_length_m == Approx(d_mean).margin(1e-9));
    CHECK((centre.iunits[j] - centre.iunits[0]) * centre.reference_length_m == Approx(d_mean).margin(1e-9));
    CHECK(shortest.length_m[j] == mean.length_m[j]);
  }
}

TEST_CASE("a centre reference skips an invalid centre fibre for its nearest valid neighbour", "[flatness]") {
  Line line;
  line.params.fibre_count = 11;
  line.params.reference = ReferenceFibre::kCentre;
  line.params.min_valid_fibre_fraction = 0.5;
  line.length_m = 2.005;
  line.valid = [](int j, std::size_t) { return j != 5; };
  const auto p = line.run();
  REQUIRE(p.size() == 1);
  CHECK(p[0].reference_fibre == 4);
  CHECK(p[0].fibre_valid[5] == 0);
  CHECK(p[0].iunits[5] == 0.0);
  CHECK((p[0].quality.flags & quality_flags::kFibresInvalid) != 0);
}

TEST_CASE("short gaps in a fibre are interpolated and long ones invalidate the fibre", "[flatness]") {
  Line line;
  line.params.fibre_count = 4;
  line.params.reference = ReferenceFibre::kShortest;
  line.params.min_valid_fibre_fraction = 0.5;
  line.length_m = 2.005;
  // 1 m waves on every fibre; fibre 1 loses 5 cm (5 frames), fibre 2 loses 30 cm.
  line.height = [](int j, double s) { return j == 0 ? 0.0 : 4.0 * std::sin(2.0 * kPi * s); };
  line.valid = [](int j, std::size_t i) {
    if (j == 1) return !(i >= 50 && i < 55);
    if (j == 2) return !(i >= 100 && i < 130);
    return true;
  };
  const auto p = line.run();
  REQUIRE(p.size() == 1);
  const auto& q = p[0].quality;
  CHECK((q.flags & quality_flags::kFibresInterpolated) != 0);
  CHECK((q.flags & quality_flags::kFibresInvalid) != 0);
  CHECK(q.points_interpolated >= 5);
  CHECK(q.fibres_invalid == 1);
  CHECK(p[0].fibre_valid[1] == 1);
  CHECK(p[0].fibre_valid[2] == 0);
  CHECK(p[0].iunits[2] == 0.0);
  // The 5-frame chord shortens fibre 1 a little: within 1 % of the full fibre 3.
  CHECK(p[0].iunits[1] == Approx(p[0].iunits[3]).epsilon(0.01));
  CHECK(q.usable);
}

TEST_CASE("speed samples that are NaN, negative or missing are flagged and never give a NaN", "[flatness]") {
  Line line;
  line.params.fibre_count = 5;
  line.length_m = 6.005;
  line.height = [](int j, double s) { return j * std::sin(2.0 * kPi * s); };
  SECTION("NaN speed samples are rejected; the frames interpolate the neighbours") {
    line.speed_of = [](std::size_t i, double v) { return i % 10 == 3 ? std::nan("") : v; };
    const auto p = line.run();
    REQUIRE(p.size() == 3);
    for (const auto& x : p) {
      CHECK(all_finite(x));
      CHECK((x.quality.flags & quality_flags::kSpeedMissing) != 0);
      CHECK(x.quality.speed_samples_rejected >= 19);
      CHECK(x.quality.usable);  // interpolation bridged every one-sample hole
    }
  }
  SECTION("negative speed samples are rejected and flagged as non-positive") {
    line.speed_of = [](std::size_t i, double v) { return i == 250 ? -v : v; };
    const auto p = line.run();
    REQUIRE(p.size() == 3);
    CHECK((p[1].quality.flags & quality_flags::kSpeedNonPositive) != 0);
    CHECK((p[0].quality.flags & quality_flags::kSpeedNonPositive) == 0);
    for (const auto& x : p) CHECK(all_finite(x));
  }
  SECTION("a speed outage longer than max_speed_age leaves a hole and an unusable profile") {
    // No speed from 2.5 s to 3.5 s (frames 250..350): frames wait, then go without speed.
    line.speed_of = [](std::size_t i, double v) { return i > 250 && i < 350 ? std::nan("") : v; };
    const auto p = line.run();
    REQUIRE(p.size() == 3);
    CHECK((p[1].quality.flags & quality_flags::kSpeedMissing) != 0);
    CHECK(p[1].quality.frames_speed_missing > 0);
    CHECK(p[1].quality.holes > 0);
    CHECK(p[1].quality.coverage < 0.9);
    CHECK_FALSE(p[1].quality.usable);
    CHECK((p[1].quality.flags & quality_flags::kIntervalInvalid) != 0);
    CHECK(p[0].quality.usable);
    for (const auto& x : p) CHECK(all_finite(x));
    // The position kept advancing with the held speed: the strip still ends near 6 m.
    CHECK(p[2].end_m == Approx(6.0));
  }
  SECTION("a standstill (zero speed) adds no length and is flagged") {
    // The strip stops for 1 s at 3 m and its heights jitter meanwhile.
    Line stop = line;
    stop.length_m = 7.005;
    stop.speed_of = [](std::size_t i, double v) { return i >= 300 && i < 400 ? 0.0 : v; };
    stop.height = [](int j, double s) { return j * std::sin(2.0 * kPi * s); };
    const auto p = stop.run();
    REQUIRE(p.size() >= 2);
    CHECK((p[1].quality.flags & quality_flags::kSpeedNonPositive) != 0);
    CHECK(p[1].quality.frames_speed_zero > 0);
    CHECK(p[1].quality.frames_standstill > 0);
    const auto moving = line.run();
    // Same surface, so the interval before the stop agrees exactly.
    CHECK(p[0].iunits[4] == moving[0].iunits[4]);
    for (const auto& x : p) CHECK(all_finite(x));
  }
}

TEST_CASE("frame stamps going backwards are rejected and flagged", "[flatness]") {
  IntegrationParams params;
  params.fibre_count = 3;
  FlatnessIntegrator integ(params);
  integ.begin_strip("S");
  std::vector<double> h(3, 0.0);
  std::vector<std::uint8_t> ok(3, 1);
  const std::int64_t dt = 10'000'000;
  std::int64_t t = 0;
  FlatnessProfile p;
  std::vector<FlatnessProfile> out;
  for (std::uint64_t i = 0; i < 260; ++i) {
    t += dt;
    integ.add_speed(t, 1.0);
    CHECK(integ.add_frame(i, t, h, ok) == FrameStatus::kAccepted);
    if (i == 100) {
      CHECK(integ.add_frame(i + 1, t - 5 * dt, h, ok) == FrameStatus::kRejectedStamp);
      CHECK(integ.add_frame(i + 1, t, h, ok) == FrameStatus::kRejectedStamp);  // duplicate stamp
    }
    while (integ.pop_profile(p)) out.push_back(p);
  }
  REQUIRE(out.size() == 1);
  CHECK((out[0].quality.flags & quality_flags::kTimeBackwards) != 0);
  CHECK(out[0].quality.frames_rejected == 2);
  CHECK(integ.frames_rejected() == 2);
  CHECK(out[0].quality.usable);
  CHECK(integ.add_frame(0, t, std::vector<double>(2), std::vector<std::uint8_t>(2)) == FrameStatus::kRejectedSize);
}

TEST_CASE("gaps in the frame sequence are counted; short ones interpolated, long ones holes", "[flatness]") {
  Line line;
  line.params.fibre_count = 3;
  line.params.reference = ReferenceFibre::kShortest;
  line.length_m = 4.005;
  line.height = [](int j, double s) { return j * 3.0 * std::sin(2.0 * kPi * s); };
  const auto clean = line.run();
  SECTION("5 missing frames (5 cm) are bridged") {
    line.send_frame = [](std::size_t i) { return !(i >= 60 && i < 65); };
    const auto p = line.run();
    REQUIRE(p.size() == 2);
    CHECK((p[0].quality.flags & quality_flags::kFrameGap) != 0);
    CHECK(p[0].quality.frames_missing == 5);
    CHECK(p[0].quality.holes == 0);
    CHECK(p[0].quality.usable);
    CHECK(p[0].iunits[2] == Approx(clean[0].iunits[2]).epsilon(0.01));
    CHECK((p[1].quality.flags & quality_flags::kFrameGap) == 0);
  }
  SECTION("50 missing frames (50 cm) leave a hole left out of every fibre") {
    line.send_frame = [](std::size_t i) { return !(i >= 260 && i < 310); };
    const auto p = line.run();
    REQUIRE(p.size() == 2);
    CHECK(p[1].quality.frames_missing == 50);
    CHECK(p[1].quality.holes == 1);
    CHECK(p[1].quality.coverage == Approx(1.5 / 2.0).margin(0.011));
    CHECK_FALSE(p[1].quality.usable);
    // The I-units of what was integrated are still those of the waves (whole 1 m waves lost: the
    // remaining 1.5 m carry the same relative elongation).
    CHECK(p[1].iunits[2] == Approx(clean[1].iunits[2]).epsilon(0.02));
    CHECK(all_finite(p[1]));
  }
}

TEST_CASE("profiles are bit-identical whether speed arrives before or after its frames", "[flatness]") {
  // Velocimeter at 50 Hz (every other frame time + 3 ms), frames at 100 Hz: once with each speed
  // sample delivered as soon as it exists, once delivered late (after two more frames).
  IntegrationParams params;
  params.fibre_count = 16;
  params.overlap = 0.5;
  const double fps = 100.0;
  auto heights = [](int j, double s) { return 0.2 * j * std::sin(2.0 * kPi * s / 0.8) + 0.01 * std::cos(37.0 * s); };
  auto speed = [](double t) { return 1.0 + 0.2 * std::sin(t); };
  auto run = [&](int delay_frames) {
    FlatnessIntegrator integ(params);
    integ.begin_strip("B");
    std::vector<double> h(16);
    std::vector<std::uint8_t> ok(16, 1);
    std::vector<FlatnessProfile> out;
    std::vector<std::pair<std::int64_t, double>> queue;
    double s = 0.0;
    for (std::size_t i = 0; i < 1000; ++i) {
      const std::int64_t t = static_cast<std::int64_t>(i) * 10'000'000;
      if (i % 2 == 0) queue.emplace_back(t + 3'000'000, speed((t + 3e6) * 1e-9));
      while (!queue.empty() && (delay_frames == 0 || queue.front().first + delay_frames * 10'000'000 <= t)) {
        integ.add_speed(queue.front().first, queue.front().second);
        queue.erase(queue.begin());
      }
      if (i > 0) s += speed(t * 1e-9) / fps;
      for (int j = 0; j < 16; ++j) h[static_cast<std::size_t>(j)] = heights(j, s);
      integ.add_frame(i, t, h, ok);
      FlatnessProfile p;
      while (integ.pop_profile(p)) out.push_back(p);
    }
    for (auto& q : queue) integ.add_speed(q.first, q.second);
    integ.end_strip();
    FlatnessProfile p;
    while (integ.pop_profile(p)) out.push_back(p);
    return out;
  };
  const auto early = run(0);
  const auto late = run(2);
  REQUIRE(early.size() >= 8);
  REQUIRE(early.size() == late.size());
  for (std::size_t k = 0; k < early.size(); ++k) {
    CHECK(early[k].start_m == late[k].start_m);
    CHECK(early[k].start_stamp_ns == late[k].start_stamp_ns);
    CHECK(early[k].iunits == late[k].iunits);
    CHECK(early[k].steepness_pct == late[k].steepness_pct);
    CHECK(early[k].quality.flags == late[k].quality.flags);
  }
}

TEST_CASE("invalid integration parameters are refused with the field named", "[flatness]") {
  IntegrationParams p;
  std::string error;
  CHECK(p.validate(&error));
  p.overlap = 0.99;
  CHECK_FALSE(p.validate(&error));
  CHECK(error.find("overlap") != std::string::npos);
  p = IntegrationParams{};
  p.interval_m = std::nan("");
  CHECK_FALSE(p.validate(&error));
  CHECK(error.find("interval_m") != std::string::npos);
  CHECK_THROWS_AS(FlatnessIntegrator(p), std::invalid_argument);
  p = IntegrationParams{};
  p.shape.zone_count = 0;
  CHECK_FALSE(p.validate(&error));
  CHECK(error.find("zone_count") != std::string::npos);
}

TEST_CASE("noise biases the shortest reference upward and leaves the mean reference unbiased", "[flatness]") {
  // The reason the mean is the default (docs/flatness.md): on a flat strip with height noise, the
  // shortest of 200 noisy fibres is 2-3 standard deviations short (2.75 for normal samples; the
  // excess lengths are sums of squares, with a lighter lower tail), so every value of a
  // "shortest" profile is biased up by that much (here 2.3 SD).
  Line line;
  line.params.fibre_count = 200;
  line.length_m = 2.005;
  line.fps = 50.0;
  std::mt19937 rng(42);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::vector<double> table(200 * 101);
  for (auto& v : table) v = noise(rng);
  line.height = [&](int j, double s) {
    return table[static_cast<std::size_t>(std::lround(s * 50.0)) * 200 + static_cast<std::size_t>(j)];
  };
  line.params.reference = ReferenceFibre::kMean;
  const auto mean_ref = line.run();
  line.params.reference = ReferenceFibre::kShortest;
  const auto shortest_ref = line.run();
  REQUIRE(mean_ref.size() == 1);
  REQUIRE(shortest_ref.size() == 1);
  double m_mean = 0.0, m_short = 0.0, var = 0.0;
  for (std::size_t j = 0; j < 200; ++j) {
    m_mean += mean_ref[0].iunits[j] / 200.0;
    m_short += shortest_ref[0].iunits[j] / 200.0;
  }
  for (std::size_t j = 0; j < 200; ++j) var += std::pow(mean_ref[0].iunits[j] - m_mean, 2) / 199.0;
  const double sd = std::sqrt(var);
  INFO("fibre-to-fibre SD " << sd << " I-units, mean of the shortest-reference profile " << m_short);
  CHECK(std::fabs(m_mean) < 1e-9);
  // 2..3.5 SD brackets the expected minimum of 200 samples of either distribution.
  CHECK(m_short > 2.0 * sd);
  CHECK(m_short < 3.5 * sd);
}

TEST_CASE("speed samples between strips do not pile up", "[flatness]") {
  IntegrationParams params;
  params.fibre_count = 2;
  FlatnessIntegrator integ(params);
  // An hour of velocimeter readings at 100 Hz with no strip in the mill.
  for (std::int64_t i = 0; i < 360'000; ++i) integ.add_speed(i * 10'000'000, 1.0);
  // Only the samples within 2 x hold age + wait of the newest remain (110 here).
  CHECK(integ.speed_samples_kept() <= static_cast<std::size_t>(2 * params.max_speed_age_ns / 10'000'000 + params.speed_wait_ns / 10'000'000 + 2));
  // And the next strip still gets its speed from them.
  integ.begin_strip("S");
  const std::vector<double> h(2, 0.0);
  const std::vector<std::uint8_t> ok(2, 1);
  for (std::int64_t i = 0; i < 300; ++i) {
    const std::int64_t t = 3'600'000'000'000 + i * 10'000'000;
    integ.add_speed(t, 1.0);
    integ.add_frame(static_cast<std::uint64_t>(i), t - 5'000'000, h, ok);
  }
  FlatnessProfile p;
  REQUIRE(integ.pop_profile(p));
  CHECK(p.quality.usable);
  CHECK(p.quality.frames_speed_missing == 0);
}

namespace {
// The emulator's flutter: two incommensurate sinusoids of the whole strip, 0.5 mm peak (mm).
double flutter_mm(double t_s) {
  return 0.3 * std::sin(2.0 * kPi * 1.3 * t_s) + 0.2 * std::sin(2.0 * kPi * 2.9 * t_s + 1.0);
}
}  // namespace

TEST_CASE("the rigid vertical motion of the strip is removed when part of it is flat", "[flatness]") {
  // A centre buckle (fibres 70..129 wave at 1.7 m, up to 30 I-units) on a strip that flutters.
  // Uncompensated, the cross term of flutter and wave moves the buckle's I-units by about 1 I
  // per interval; compensated, the flat fibres carry the flutter and it is taken out.
  Line line;
  line.params.fibre_count = 200;
  line.speed_mps = 2.0;
  line.fps = 40.0;
  line.length_m = 20.01;
  const double lambda = 1.7;
  auto pp = [&](int j) {
    if (j < 70 || j > 129) return 0.0;
    const double t = 1.0 - std::fabs(j - 99.5) / 30.0;  // bump: I-units t^2 * 30
    return 2.0 * lambda / kPi * std::sqrt(30.0 * t * t * 1e-5) * 1e3;
  };
  line.height = [&](int j, double s) {
    return 2.0 + 0.5 * pp(j) * std::sin(2.0 * kPi * s / lambda) + flutter_mm(s / line.speed_mps);
  };
  const auto with = line.run();
  line.params.rigid_motion_compensation = false;
  const auto without = line.run();
  line.height = [&](int j, double s) { return 2.0 + 0.5 * pp(j) * std::sin(2.0 * kPi * s / lambda); };
  const auto truth = line.run();  // no flutter at all
  REQUIRE(with.size() == 10);
  REQUIRE(without.size() == 10);
  REQUIRE(truth.size() == 10);
  double worst_with = 0.0, worst_without = 0.0;
  for (std::size_t k = 0; k < with.size(); ++k) {
    CHECK(with[k].rigid_reference_fibres >= 130);  // the 140 flat fibres, less any at the boundary
    CHECK(with[k].rigid_motion_mm == Approx(0.254).margin(0.06));  // RMS of the flutter
    CHECK(without[k].rigid_motion_mm == 0.0);
    for (std::size_t j = 0; j < 200; ++j) {
      worst_with = std::max(worst_with, std::fabs(with[k].iunits[j] - truth[k].iunits[j]));
      worst_without = std::max(worst_without, std::fabs(without[k].iunits[j] - truth[k].iunits[j]));
    }
  }
  INFO("largest error, compensated " << worst_with << " I, uncompensated " << worst_without << " I");
  CHECK(worst_without > 0.5);
  // The flutter is removed to the rounding of the heights' sums: 1e-6 I-units.
  CHECK(worst_with < 1e-6);
}

TEST_CASE("a strip that waves everywhere alike is left as it is", "[flatness]") {
  // A herringbone: every fibre waves with the same amplitude and a phase that changes across the
  // strip; no fibre is flat, so no rigid motion can be told from the waves.
  Line line;
  line.params.fibre_count = 200;
  line.speed_mps = 2.0;
  line.fps = 40.0;
  line.length_m = 4.01;
  line.height = [&](int j, double s) {
    const double phase = 0.35 * std::fabs(j - 99.5) / 100.0;  // chevron, m
    return 5.0 + 4.0 * std::sin(2.0 * kPi * (s - phase) / 1.2) + flutter_mm(s / line.speed_mps);
  };
  const auto with = line.run();
  line.params.rigid_motion_compensation = false;
  const auto without = line.run();
  REQUIRE(with.size() == 2);
  for (std::size_t k = 0; k < with.size(); ++k) {
    CHECK(with[k].rigid_motion_mm == 0.0);
    CHECK(with[k].rigid_reference_fibres == 0);
    CHECK(with[k].iunits == without[k].iunits);
  }
}

TEST_CASE("invalid rigid-motion parameters are refused with the field named", "[flatness]") {
  IntegrationParams p;
  std::string error;
  p.rigid_min_fibres = 1;
  CHECK_FALSE(p.validate(&error));
  CHECK(error.find("rigid_min_fibres") != std::string::npos);
  p = IntegrationParams{};
  p.rigid_match_mm = 0.0;
  CHECK_FALSE(p.validate(&error));
  CHECK(error.find("rigid_match_mm") != std::string::npos);
  p = IntegrationParams{};
  p.rigid_gate = 1.5;
  CHECK_FALSE(p.validate(&error));
  CHECK(error.find("rigid_gate") != std::string::npos);
  p = IntegrationParams{};
  p.rigid_max_mm = std::nan("");
  CHECK_FALSE(p.validate(&error));
  CHECK(error.find("rigid_max_mm") != std::string::npos);
}

TEST_CASE("a false point in a fibre's trace is left out and bridged, and waves are not cut", "[flatness]") {
  // Fibres 50..56 get one sample 25 mm too high (a streak linked into the stripe) in one frame;
  // every fibre carries a 300 I-unit wave at 0.8 m, steep enough that a threshold on the second
  // difference alone would cut it (second difference at 2 cm spacing: 2.5 mm).
  Line line;
  line.params.fibre_count = 200;
  line.fps = 50.0;
  line.length_m = 2.01;
  const double pp = 2.0 * 0.8 / kPi * std::sqrt(300e-5) * 1e3;
  auto clean = [&](int j, double s) { return 10.0 + 0.5 * pp * std::sin(2.0 * kPi * (s + 0.002 * j) / 0.8); };
  line.height = clean;
  const auto truth = line.run();
  line.height = [&](int j, double s) {
    const bool spike = j >= 50 && j <= 56 && std::lround(s * 50.0) == 40;
    return clean(j, s) + (spike ? 25.0 : 0.0);
  };
  const auto with = line.run();
  line.params.trace_despike_mm = 0.0;
  const auto without = line.run();
  REQUIRE(truth.size() == 1);
  REQUIRE(with.size() == 1);
  REQUIRE(without.size() == 1);
  CHECK(truth[0].quality.points_despiked == 0);
  CHECK(with[0].quality.points_despiked == 7);
  for (std::size_t j = 50; j <= 56; ++j) {
    // Bridged over one 2 cm step of a 0.8 m wave: the chord misses a fraction (2 pi d / lambda)^2
    // / 12 of that stretch's excess; 0.5 I-units is ample.
    CHECK(with[0].iunits[j] == Approx(truth[0].iunits[j]).margin(0.5));
    CHECK(std::fabs(without[0].iunits[j] - truth[0].iunits[j]) > 100.0);
  }
}

TEST_CASE("at the strip's head every fibre is integrated over the material all of them were measured on",
          "[flatness]") {
  Line line = identical_waves();
  line.length_m = 2.05;
  // Fibre 1 is first seen in frame 4 (0.04 m), as a crest at the head is lit late under an
  // oblique laser.
  line.valid = [](int j, std::size_t i) { return !(j == 1 && i < 4); };
  const auto p = line.run();
  REQUIRE(p.size() >= 1);
  // The first profile starts at fibre 1's first sample ...
  CHECK(p[0].start_m == Approx(0.04).margin(1e-9));
  CHECK(p[0].quality.coverage == Approx(1.96 / 2.0).margin(1e-6));
  // ... so the four identical fibres measure the same: held flat over its first 4 cm, where the
  // slope is largest (0.025), fibre 1 would be about 0.6 I-units shorter than the others.
  for (int j = 0; j < 4; ++j) CHECK(p[0].iunits[static_cast<std::size_t>(j)] == Approx(0.0).margin(1e-6));
}

TEST_CASE("a false point next to a lost sample, or in the first frame, is left out too", "[flatness]") {
  // Fibre 3 of 8: 25 mm too high in frame 40 with frame 39 lost (a reflection cluster loses its
  // neighbours), and in frame 0 (the head, one neighbour in time only). 1 m, 20 I-unit waves.
  Line line;
  line.params.fibre_count = 8;
  line.params.reference = ReferenceFibre::kMean;
  line.fps = 50.0;
  line.length_m = 2.01;
  const double pp = 2.0 * 1.0 / kPi * std::sqrt(20e-5) * 1e3;
  auto clean = [&](int, double s) { return 10.0 + 0.5 * pp * std::sin(2.0 * kPi * s); };
  line.height = [&](int j, double s) {
    const long i = std::lround(s * 50.0);
    return clean(j, s) + (j == 3 && (i == 40 || i == 0) ? 25.0 : 0.0);
  };
  line.valid = [](int j, std::size_t i) { return !(j == 3 && i == 39); };
  const auto p = line.run();
  REQUIRE(p.size() == 1);
  CHECK(p[0].quality.points_despiked == 2);
  // Bridged, fibre 3 is within 0.2 I-units of its identical neighbours (one more 2 cm chord is
  // interpolated); with either false point kept it would be 100 I-units or more longer.
  CHECK(p[0].iunits[3] == Approx(p[0].iunits[4]).margin(0.2));
}

TEST_CASE("short steep waves at 20 frames per metre lose no sample to the false-point check", "[flatness]") {
  // The window's first and last frames are judged one-sided, against a line, where a wave is its
  // whole second difference off: the check must still cut none of these (each fibre at another
  // phase, so that crests fall on every frame position, interval ends included).
  for (const auto& [iu, lambda] : {std::pair{300.0, 0.5}, std::pair{500.0, 0.7}, std::pair{200.0, 0.4}}) {
    Line line;
    line.params.fibre_count = 16;
    line.params.reference = ReferenceFibre::kMean;
    line.fps = 20.0;
    line.length_m = 10.05;
    const double pp = 2.0 * lambda / kPi * std::sqrt(iu * 1e-5) * 1e3;
    line.height = [&](int j, double s) { return 10.0 + 0.5 * pp * std::sin(2.0 * kPi * s / lambda + 0.39 * j); };
    const auto with = line.run();
    line.params.trace_despike_mm = 0.0;
    const auto without = line.run();
    INFO(iu << " I-units at " << lambda << " m");
    REQUIRE(with.size() == without.size());
    REQUIRE(with.size() >= 4);
    for (std::size_t k = 0; k < with.size(); ++k) {
      CHECK(with[k].quality.points_despiked == 0);
      CHECK(with[k].iunits == without[k].iunits);
    }
  }
}

TEST_CASE("a false point beside a step of the stripe is left out", "[flatness]") {
  // As under a weak laser line in the live demo: fibres 2..5 of 8 are 6 mm too high in frame 40,
  // and the stripe is taken 2.5 mm too low from frame 41 to 47 (picked at a secondary peak). The
  // false point is 7.25 mm off its neighbours' mean, which differ by 2.5 mm: more than 1.5 times
  // that (left out), less than 3 times (the guard before, which kept it).
  Line line;
  line.params.fibre_count = 8;
  line.params.reference = ReferenceFibre::kMean;
  line.fps = 50.0;
  line.length_m = 2.01;
  auto stepped = [](int j, double s) {
    const long i = std::lround(s * 50.0);
    return 12.0 + (j >= 2 && j <= 5 && i >= 41 && i <= 47 ? -2.5 : 0.0);
  };
  line.height = stepped;
  const auto step_only = line.run();
  line.height = [&](int j, double s) {
    const long i = std::lround(s * 50.0);
    return stepped(j, s) + (j >= 2 && j <= 5 && i == 40 ? 6.0 : 0.0);
  };
  const auto p = line.run();
  REQUIRE(step_only.size() == 1);
  REQUIRE(p.size() == 1);
  CHECK(step_only[0].quality.points_despiked == 0);
  CHECK(p[0].quality.points_despiked == 4);
  // Left out, the spike adds nothing beyond the bridge over its frame (the step is there either
  // way: 2 x 2.5^2 / (2 x 20 mm) over 2 m, about 16 I-units); kept, its two chords would add
  // (6^2 + 8.5^2) / (2 x 20 mm) over 2 m, about 130 I-units more.
  for (std::size_t j = 2; j <= 5; ++j) CHECK(p[0].iunits[j] == Approx(step_only[0].iunits[j]).margin(5.0));
  CHECK(p[0].iunits[2] < 40.0);
}

TEST_CASE("a false point in the frames around an interval's start or end is left out of both intervals",
          "[flatness]") {
  // At 0.97 m/s and 50 frames/s the frames are 19.4 mm apart: frame 103 (1.998 m) is the last
  // before the 2 m boundary and frame 104 (2.018 m) the first after it. Each interval integrates
  // the stretch between those two frames up to its boundary, so each window holds both: frame 103
  // is the second interval's first row, frame 104 the first interval's last. Fibre 3 is 25 mm too
  // high in frame 103, fibre 5 in frame 104; all 8 fibres carry the same 20 I-unit wave.
  Line line;
  line.params.fibre_count = 8;
  line.params.reference = ReferenceFibre::kMean;
  line.speed_mps = 0.97;
  line.fps = 50.0;
  line.length_m = 4.1;
  const double pp = 2.0 * 1.0 / kPi * std::sqrt(20e-5) * 1e3;
  auto clean = [&](int, double s) { return 10.0 + 0.5 * pp * std::sin(2.0 * kPi * s); };
  line.height = [&](int j, double s) {
    const long i = std::lround(s / 0.0194);
    return clean(j, s) + ((j == 3 && i == 103) || (j == 5 && i == 104) ? 25.0 : 0.0);
  };
  const auto p = line.run();
  REQUIRE(p.size() == 2);
  for (const auto& prof : p) {
    // Each window leaves out both false points: one as an inner row, one as its first or last.
    CHECK(prof.quality.points_despiked == 2);
    // Kept, a 25 mm step over 19.4 mm of travel would add some 2000 I-units to the fibre. Left
    // out of the window whose end row it is, the fibre's height is held flat over the 18 mm from
    // its last sample to the boundary (the window has no sample beyond to bridge to), where this
    // wave is steepest (slope 0.028): 0.028^2 / 2 * 18 / 2000 = 0.35 I-units less.
    CHECK(prof.iunits[3] == Approx(prof.iunits[0]).margin(0.5));
    CHECK(prof.iunits[5] == Approx(prof.iunits[0]).margin(0.5));
  }
}

TEST_CASE("at the strip's tail the last interval ends where every fibre was last measured",
          "[flatness]") {
  Line line = identical_waves();
  line.length_m = 2.3;
  // The strip's data end at 1.95 m (the frames after it have no valid fibre, as when the tail has
  // passed), and fibre 1's last 4 samples are lost.
  line.valid = [](int j, std::size_t i) { return i <= 195 && !(j == 1 && i > 191); };
  const auto p = line.run();
  REQUIRE(p.size() == 1);
  // The profile ends at fibre 1's last sample (frame 191, 1.91 m) ...
  CHECK(p[0].end_m == Approx(1.91).margin(1e-9));
  CHECK(p[0].quality.coverage == Approx(1.91 / 2.0).margin(1e-6));
  // ... so the four identical fibres measure the same: held flat over its last 4 cm, fibre 1 would
  // be 0.4 I-units shorter than the others (slope 0.02 there).
  for (int j = 0; j < 4; ++j) CHECK(p[0].iunits[static_cast<std::size_t>(j)] == Approx(0.0).margin(1e-6));
}

TEST_CASE("a loss of every fibre across an interval's end and the next one's start inside the strip is bridged, not cut off",
          "[flatness]") {
  Line line = identical_waves();
  line.params.interval_m = 0.5;
  line.length_m = 2.05;
  // Frames 98..102 (0.98-1.02 m) without any valid fibre, across the end of interval 1 and the
  // start of interval 2 (1 m): inside the strip this is a short loss (bridged), not a tail or a head.
  line.valid = [](int, std::size_t i) { return !(i >= 98 && i <= 102); };
  const auto p = line.run();
  REQUIRE(p.size() >= 3);
  CHECK(p[1].end_m == 1.0);
  CHECK(p[1].quality.coverage == 1.0);
  CHECK(p[1].quality.usable);
  CHECK(p[2].start_m == 1.0);
  CHECK(p[2].quality.usable);
}

namespace {
// 10 m of a constant 1 m/s strip at 100 frames/s with frames 200..lost_to-1 (3 s by default)
// never taken; the frames after the loss numbered by `seq_after(i)`. Speed keeps coming throughout.
struct LossRun {
  std::vector<FlatnessProfile> profiles;
  std::uint64_t source_restarts = 0, holes = 0, frames_missing = 0;
  double hole_m = 0.0;
};
LossRun run_with_loss(const std::function<std::uint64_t(std::uint64_t)>& seq_after, std::uint64_t lost_to = 500,
                      bool realign = true) {
  IntegrationParams params;
  params.fibre_count = 3;
  params.interval_m = 1.0;
  params.realign_after_loss = realign;
  FlatnessIntegrator integ(params);
  integ.begin_strip("S");
  std::vector<double> h(3, 0.0);
  std::vector<std::uint8_t> ok(3, 1);
  LossRun r;
  FlatnessProfile p;
  for (std::uint64_t i = 0; i < 1000; ++i) {
    const std::int64_t t = 1'000'000'000 + static_cast<std::int64_t>(i) * 10'000'000;
    integ.add_speed(t, 1.0);
    if (i >= 200 && i < lost_to) continue;
    for (int j = 0; j < 3; ++j) h[static_cast<std::size_t>(j)] = 2.0 * std::sin(2.0 * kPi * (0.01 * i) + j);
    REQUIRE(integ.add_frame(i < 200 ? i : seq_after(i), t, h, ok) == FrameStatus::kAccepted);
    while (integ.pop_profile(p)) r.profiles.push_back(p);
  }
  integ.end_strip();
  while (integ.pop_profile(p)) r.profiles.push_back(p);
  r.source_restarts = integ.source_restarts();
  r.holes = integ.holes();
  r.hole_m = integ.hole_m();
  r.frames_missing = integ.frames_missing_total();
  return r;
}

// The loss is the stretch from the last frame before it (1.99 m) to the first after (5.00 m):
// every profile touching it is flagged (those inside it, [2, 5], are not usable; [1, 2] lost
// its last centimetre and is usable, flagged); the others are clean.
void check_loss_flagged(const LossRun& r) {
  REQUIRE(r.profiles.size() >= 9);
  for (const auto& p : r.profiles) {
    INFO("interval " << p.interval << " [" << p.start_m << ", " << p.end_m << "] flags " << p.quality.flags
                     << " coverage " << p.quality.coverage);
    if (p.quality.holes > 0) {
      CHECK((p.quality.flags & quality_flags::kFrameGap) != 0);
      CHECK(p.quality.holes == 1);
      CHECK(p.end_m > 1.99 - 1e-6);
      CHECK(p.start_m < 5.0 + 1e-6);
    } else {
      CHECK((p.quality.flags & quality_flags::kFrameGap) == 0);
      CHECK(p.quality.usable);
    }
    if (p.start_m > 2.0 - 1e-6 && p.end_m < 5.0 + 1e-6) {
      CHECK(p.quality.holes == 1);
      CHECK_FALSE(p.quality.usable);
    }
  }
  CHECK(r.holes == 1);
  CHECK(r.hole_m == Approx(3.0).margin(0.011));
}
}  // namespace

TEST_CASE("a frame source numbering from 0 again after a restart is a new session, its loss flagged",
          "[flatness]") {
  // The acquisition restarted: its frames carry seq 0, 1, ... again, with later stamps.
  const LossRun r = run_with_loss([](std::uint64_t i) { return i - 500; });
  check_loss_flagged(r);
  CHECK(r.source_restarts == 1);
  CHECK(r.frames_missing == 0);  // unknown from the numbering: the hole's length says it
}

TEST_CASE("frames lost without a jump in their numbering leave a hole flagged as a frame gap", "[flatness]") {
  // The camera was unplugged: the acquisition numbers the frames it got, without a jump.
  const LossRun r = run_with_loss([](std::uint64_t i) { return i - 300; });
  check_loss_flagged(r);
  CHECK(r.source_restarts == 0);
  CHECK(r.frames_missing == 0);
}

TEST_CASE("frames lost with a jump in their numbering are counted and their hole flagged", "[flatness]") {
  // A service between the camera and the integration was down: the numbering shows the loss.
  const LossRun r = run_with_loss([](std::uint64_t i) { return i; });
  check_loss_flagged(r);
  CHECK(r.source_restarts == 0);
  CHECK(r.frames_missing == 300);
}

TEST_CASE("after a loss of an interval or more the intervals start again where the measurement resumed",
          "[flatness]") {
  // Frames 200..529 lost: the hole runs from 1.99 m to 5.30 m, off the grid of 1 m intervals.
  const LossRun r = run_with_loss([](std::uint64_t i) { return i - 530; }, 530);
  REQUIRE(r.profiles.size() == 10);
  for (std::size_t k = 0; k < r.profiles.size(); ++k) {
    const auto& p = r.profiles[k];
    INFO("interval " << p.interval << " [" << p.start_m << ", " << p.end_m << "] flags " << p.quality.flags
                     << " coverage " << p.quality.coverage);
    CHECK(p.interval == k);  // numbered on without a gap
  }
  // The grid of k m up to the loss, [5, 5.30] wholly in it (shorter, not usable), then 1 m
  // intervals from 5.30 m: the first of them measured throughout, usable, unflagged.
  CHECK(r.profiles[4].start_m == Approx(4.0));
  CHECK(r.profiles[5].start_m == Approx(5.0));
  CHECK(r.profiles[5].end_m == Approx(5.30).margin(1e-9));
  CHECK(r.profiles[5].quality.coverage == Approx(0.0).margin(1e-9));
  CHECK_FALSE(r.profiles[5].quality.usable);
  CHECK((r.profiles[5].quality.flags & quality_flags::kFrameGap) != 0);
  for (std::size_t k = 6; k < r.profiles.size(); ++k) {
    const auto& p = r.profiles[k];
    INFO("interval " << p.interval << " [" << p.start_m << ", " << p.end_m << "]");
    CHECK(p.start_m == Approx(5.30 + static_cast<double>(k - 6)).margin(1e-9));
    CHECK(p.end_m - p.start_m == Approx(1.0).margin(1e-9));
    CHECK(p.quality.usable);
    CHECK(p.quality.flags == 0);
    CHECK(p.quality.coverage == Approx(1.0).margin(1e-9));
  }
  CHECK(r.holes == 1);
}

TEST_CASE("with realign_after_loss off the grid is kept and the interval a loss ended in is not usable",
          "[flatness]") {
  const LossRun r = run_with_loss([](std::uint64_t i) { return i - 530; }, 530, false);
  REQUIRE(r.profiles.size() == 9);
  CHECK(r.profiles[5].start_m == Approx(5.0));
  CHECK(r.profiles[5].end_m == Approx(6.0));
  CHECK_FALSE(r.profiles[5].quality.usable);  // 0.70 of it measured
  CHECK(r.profiles[5].quality.coverage == Approx(0.70).margin(0.011));
  CHECK(r.profiles[6].start_m == Approx(6.0));
  CHECK(r.profiles[6].quality.usable);
}

TEST_CASE("a loss shorter than an interval keeps the grid of intervals", "[flatness]") {
  // Frames 200..279 lost: a hole from 1.99 m to 2.80 m (0.81 m).
  const LossRun r = run_with_loss([](std::uint64_t i) { return i - 280; }, 280);
  REQUIRE(r.profiles.size() == 9);
  for (std::size_t k = 0; k < r.profiles.size(); ++k) {
    INFO("interval " << r.profiles[k].interval);
    CHECK(r.profiles[k].start_m == Approx(static_cast<double>(k)).margin(1e-9));
  }
  CHECK_FALSE(r.profiles[2].quality.usable);  // [2, 3]: 0.20 of it measured
  CHECK(r.profiles[3].quality.usable);
}
