#include "flatsight/sim/emulator.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include <opencv2/core.hpp>

using namespace flatsight;
using namespace flatsight::sim;

namespace {

// A flat, still strip at a known height: no motion other than the line speed, no roughness.
Scenario flat_strip(double thickness_mm) {
  Scenario s;
  s.strip.thickness_mm = thickness_mm;
  s.strip.flutter_mm = 0.0;
  s.strip.lateral_drift_mm = 0.0;
  s.strip.roughness_mm = 0.0;
  s.strip.head_gap_m = -10.0;
  s.laser.reflectance_variation = 0.0;
  return s;
}

Scenario wavy_strip() {
  Scenario s = flat_strip(2.0);
  s.strip.flutter_mm = 1.0;
  s.strip.lateral_drift_mm = 10.0;
  DefectSpec d;
  d.type = DefectType::kWavyEdge;
  d.side = Side::kBoth;
  d.iunits = 60.0;
  d.wavelength_mm = 700.0;
  s.defects.push_back(d);
  d.type = DefectType::kCentreBuckle;
  d.iunits = 30.0;
  d.wavelength_mm = 1100.0;
  s.defects.push_back(d);
  return s;
}

// Column -> x on the laser plane at height z by bisection on the camera model, independently of
// the emulator's Newton iterations.
double x_of_column(const geometry::CameraModel& cam, double col, double z) {
  double lo = -3000.0, hi = 3000.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (cam.laser_plane_to_image(mid, z)->col < col) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

// Per-column centre of mass of the stripe above the black level, within +-6 px of `row`.
double centre_of_mass(const cv::Mat& img, int c, double row, double black) {
  double s = 0.0, sr = 0.0;
  for (int r = static_cast<int>(row) - 6; r <= static_cast<int>(row) + 6; ++r) {
    if (r < 0 || r >= img.rows) continue;
    const double v = (img.type() == CV_8UC1 ? img.at<std::uint8_t>(r, c) : img.at<std::uint16_t>(r, c)) - black;
    if (v <= 0) continue;
    s += v;
    sr += v * r;
  }
  return s > 0 ? sr / s : std::nan("");
}

// Mean intensity of the image rows further than `gap` rows from the stripe in every column.
double mean_away_from_stripe(const cv::Mat& img, const FrameTruth& t, int gap) {
  double s = 0.0;
  long n = 0;
  for (int c = 0; c < img.cols; ++c) {
    if (!std::isfinite(t.row[c])) continue;
    for (int r = 0; r < img.rows; ++r) {
      if (std::abs(r - t.row[c]) < gap) continue;
      s += img.at<std::uint8_t>(r, c);
      ++n;
    }
  }
  return s / n;
}

}  // namespace

TEST_CASE("a flat strip at a known height gives the analytic stripe row in every column",
          "[sim][emulator]") {
  const double z0 = 50.0;
  const StripEmulator emu(flat_strip(z0), 1);
  const FrameTruth t = emu.truth_at(1.0);
  REQUIRE(t.strip_present);
  int on = 0, off = 0;
  double worst = 0.0;
  for (int c = 0; c < static_cast<int>(t.row.size()); ++c) {
    REQUIRE(std::isfinite(t.row[c]));
    const double z = t.on_strip[c] ? z0 : 0.0;
    (t.on_strip[c] ? on : off)++;
    const double x = x_of_column(emu.camera(), c, z);
    const auto p = emu.camera().laser_plane_to_image(x, z);
    worst = std::max(worst, std::abs(p->row - t.row[c]));
    CHECK(t.z_mm[c] == Approx(z).margin(1e-9));
  }
  // The figure: 0.01 px; the solver converges to 1e-7 px in the column.
  CHECK(worst < 0.01);
  CHECK(on > 800);   // 1500 mm of a 2200 mm field of view, somewhat more at 50 mm height
  CHECK(off > 100);  // roll path on both sides
  // Every fibre is at the strip's height.
  for (double fz : t.fibre_z_mm) CHECK(fz == Approx(z0).margin(1e-9));
}

TEST_CASE("heights recovered through the true calibration match the truth to 0.01 mm",
          "[sim][emulator]") {
  for (const Scenario& s : {flat_strip(50.0), wavy_strip()}) {
    const StripEmulator emu(s, 2);
    const FrameTruth t = emu.truth_at(3.21);
    double worst = 0.0;
    int n = 0;
    for (int c = 0; c < static_cast<int>(t.row.size()); c += 3) {
      if (!std::isfinite(t.row[c])) continue;
      const auto lp = emu.camera().image_to_laser_plane(c, t.row[c]);
      REQUIRE(lp.has_value());
      worst = std::max(worst, std::abs(lp->z_mm - t.z_mm[c]));
      CHECK(lp->x_mm == Approx(t.x_mm[c]).margin(0.01));
      ++n;
    }
    CHECK(n > 400);
    CHECK(worst < 0.01);
  }
}

TEST_CASE("the rendered stripe's centre of mass sits on the true row", "[sim][emulator]") {
  const StripEmulator emu(wavy_strip(), 3);
  const EmulatedFrame f = emu.render_at(2.0);
  const double black = std::lround(emu.scenario().camera.black_level * 255);
  double worst = 0.0;
  for (int c = 0; c < f.image.cols; ++c) {
    if (!f.truth.visible(c)) continue;
    const double com = centre_of_mass(f.image, c, f.truth.row[c], black);
    worst = std::max(worst, std::abs(com - f.truth.row[c]));
  }
  // Clean 8-bit image: quantisation of a 1.2 px Gaussian moves the centre of mass by < 0.05 px.
  CHECK(worst < 0.05);
}

TEST_CASE("the same scenario and seed give bit-identical frames at any time and in any order",
          "[sim][emulator]") {
  Scenario s = wavy_strip();
  auto& a = s.adverse;
  a.ambient.enabled = a.noise.enabled = a.specular.enabled = a.spots.enabled = a.haze.enabled =
      a.laser_degradation.enabled = a.motion_blur.enabled = a.saturation.enabled = true;
  const StripEmulator e1(s, 42), e2(s, 42), e3(s, 43);
  const cv::Mat a1 = e1.render_at(1.5).image;
  const cv::Mat b1 = e1.render_at(0.7).image;
  const cv::Mat b2 = e2.render_at(0.7).image;  // another object, other order
  const cv::Mat a2 = e2.render_at(1.5).image;
  CHECK(cv::norm(a1, a2, cv::NORM_INF) == 0.0);
  CHECK(cv::norm(b1, b2, cv::NORM_INF) == 0.0);
  CHECK(cv::norm(a1, b1, cv::NORM_INF) > 0.0);
  CHECK(cv::norm(a1, e3.render_at(1.5).image, cv::NORM_INF) > 0.0);
  CHECK(e1.velocimeter_at(1.5).speed_mps == e2.velocimeter_at(1.5).speed_mps);
}

TEST_CASE("each adverse condition is measurably present", "[sim][emulator]") {
  const Scenario base = wavy_strip();
  const double t = 2.0;
  const StripEmulator clean_emu(base, 5);
  const EmulatedFrame clean = clean_emu.render_at(t);
  const double black = std::lround(base.camera.black_level * 255);
  auto with = [&](auto&& enable) {
    Scenario s = base;
    enable(s.adverse);
    return StripEmulator(s, 5).render_at(t);
  };
  const cv::Rect far_patch(40, 40, 200, 200);  // far above the stripe (rows ~510)

  SECTION("ambient light: brighter at the centre than at the corners") {
    const EmulatedFrame f = with([](AdverseSettings& a) { a.ambient.enabled = true; });
    const double centre = cv::mean(f.image(cv::Rect(540, 300, 200, 100)))[0];
    const double corner = cv::mean(f.image(far_patch))[0];
    CHECK(cv::mean(clean.image(far_patch))[0] == Approx(black));
    CHECK(centre - black > 0.5 * 0.18 * 255 * 0.7);  // level 0.18, gain >= 0.7 at any time
    CHECK(centre > corner + 10.0);
  }
  SECTION("noise: the background's standard deviation rises from zero") {
    const EmulatedFrame f = with([](AdverseSettings& a) { a.noise.enabled = true; a.noise.read = 0.01; });
    cv::Scalar mean, sd0, sd1;
    cv::meanStdDev(clean.image(far_patch), mean, sd0);
    cv::meanStdDev(f.image(far_patch), mean, sd1);
    CHECK(sd0[0] == 0.0);
    // read 0.01 of 255 = 2.55 DN, plus shot noise on the black level; clipping at 0 lowers it.
    CHECK(sd1[0] > 2.0);
  }
  SECTION("saturation: the stripe is clipped at full scale") {
    const EmulatedFrame f = with([](AdverseSettings& a) { a.saturation.enabled = true; });
    double cmax = 0.0;
    cv::minMaxLoc(clean.image, nullptr, &cmax);
    CHECK(cmax < 255.0);
    CHECK(cv::countNonZero(f.image == 255) > 1000);
  }
  SECTION("specular reflections: secondary stripes away from the real one") {
    const EmulatedFrame f = with([](AdverseSettings& a) { a.specular.enabled = true; });
    CHECK(mean_away_from_stripe(clean.image, clean.truth, 10) == Approx(black));
    CHECK(mean_away_from_stripe(f.image, f.truth, 10) > black + 0.02);
    int bright = 0;
    for (int c = 0; c < f.image.cols; ++c) {
      for (int r = 0; r < f.image.rows; ++r) {
        if (std::abs(r - f.truth.row[c]) > 15 && f.image.at<std::uint8_t>(r, c) > black + 20) ++bright;
      }
    }
    CHECK(bright > 300);
  }
  SECTION("bright spots and streaks appear far from the stripe") {
    const EmulatedFrame f = with([](AdverseSettings& a) { a.spots.enabled = true; a.spots.spots_per_frame = 60; });
    cv::Mat top = f.image(cv::Rect(0, 0, 1280, 400));
    CHECK(cv::countNonZero(top > black + 40) > 20);
    CHECK(cv::countNonZero(clean.image(cv::Rect(0, 0, 1280, 400)) > black) == 0);
  }
  SECTION("haze attenuates the stripe in clouds and makes it glow") {
    const EmulatedFrame f = with([](AdverseSettings& a) { a.haze.enabled = true; });
    int attenuated = 0, glowing = 0;
    for (int c = 0; c < f.image.cols; ++c) {
      if (f.truth.laser_factor[c] < 0.7) ++attenuated;
      const int r = static_cast<int>(std::lround(f.truth.row[c])) - 12;
      if (f.image.at<std::uint8_t>(r, c) > clean.image.at<std::uint8_t>(r, c) + 3) ++glowing;
    }
    CHECK(attenuated > 50);
    CHECK(glowing > 50);
  }
  SECTION("laser degradation leaves gaps with no stripe") {
    const EmulatedFrame f = with([](AdverseSettings& a) { a.laser_degradation.enabled = true; });
    int gap = 0;
    for (int c = 0; c < f.image.cols; ++c) {
      if (f.truth.laser_factor[c] > 0.01) continue;
      ++gap;
      const int r = static_cast<int>(std::lround(f.truth.row[c]));
      CHECK(f.image.at<std::uint8_t>(r, c) <= black + 2);
      CHECK_FALSE(f.truth.visible(c));
    }
    CHECK(gap > 10);
  }
  SECTION("motion blur spreads the stripe where the surface moves during the exposure") {
    Scenario s = base;
    s.speed.initial_mps = s.speed.max_mps = 3.3;
    s.speed.hold_s = 1000.0;
    s.defects.resize(1);
    s.defects[0].iunits = 500.0;
    s.defects[0].wavelength_mm = 300.0;
    s.defects[0].extent = 0.5;
    const EmulatedFrame sharp = StripEmulator(s, 5).render_at(t);
    s.adverse.motion_blur.enabled = true;
    s.adverse.motion_blur.exposure_us = 20000.0;  // 66 mm of travel: a fifth of a wave length
    const EmulatedFrame blurred = StripEmulator(s, 5).render_at(t);
    // Over the wavy left quarter: the peak drops while the light of each column is conserved.
    double peak_sharp = 0, peak_blur = 0, sum_sharp = 0, sum_blur = 0;
    const int c0 = static_cast<int>(sharp.truth.edge_left_col) + 2;
    for (int c = c0; c < c0 + 150; ++c) {
      const int r0 = static_cast<int>(sharp.truth.row[c]);
      for (int r = r0 - 25; r <= r0 + 25; ++r) {
        const double vs = sharp.image.at<std::uint8_t>(r, c) - black;
        const double vb = blurred.image.at<std::uint8_t>(r, c) - black;
        sum_sharp += vs;
        sum_blur += vb;
      }
      double ms = 0, mb = 0;
      cv::minMaxLoc(sharp.image(cv::Rect(c, r0 - 25, 1, 51)), nullptr, &ms);
      cv::minMaxLoc(blurred.image(cv::Rect(c, r0 - 25, 1, 51)), nullptr, &mb);
      peak_sharp += ms;
      peak_blur += mb;
    }
    // Here the stripe moves 1-3 px during the exposure: its peak drops by 10-15 %.
    CHECK(peak_blur < 0.93 * peak_sharp);
    // Rounding to 8 bit of spread light loses a little more: 5 %.
    CHECK(sum_blur == Approx(sum_sharp).epsilon(0.05));
  }
}

TEST_CASE("12 and 16 bit frames use CV_16UC1 within their range", "[sim][emulator]") {
  Scenario s = wavy_strip();
  s.adverse.saturation.enabled = true;
  s.camera.bit_depth = 12;
  const EmulatedFrame f = StripEmulator(s, 1).render_at(1.0);
  CHECK(f.image.type() == CV_16UC1);
  double mx = 0.0;
  cv::minMaxLoc(f.image, nullptr, &mx);
  CHECK(mx == 4095.0);
  s.camera.bit_depth = 16;
  const EmulatedFrame g = StripEmulator(s, 1).render_at(1.0);
  cv::minMaxLoc(g.image, nullptr, &mx);
  CHECK(mx == 65535.0);
}

TEST_CASE("head and tail: frames before the head and after the tail show only the roll path",
          "[sim][emulator]") {
  Scenario s = flat_strip(5.0);
  s.strip.head_gap_m = 1.0;
  s.strip.length_m = 3.0;
  s.speed.initial_mps = s.speed.max_mps = 2.0;
  s.speed.ripple = 0.0;
  const StripEmulator emu(s, 1);
  auto on_count = [](const FrameTruth& t) {
    int n = 0;
    for (auto v : t.on_strip) n += v;
    return n;
  };
  CHECK(emu.s_m(0.0) == Approx(-1.0));
  CHECK_FALSE(emu.strip_present_at(0.25));
  CHECK(on_count(emu.truth_at(0.25)) == 0);
  CHECK(on_count(emu.truth_at(1.0)) > 800);   // s = 1 m
  CHECK(on_count(emu.truth_at(2.5)) == 0);    // s = 4 m, past the tail
  CHECK(std::isnan(emu.truth_at(2.5).fibre_z_mm[0]));
}

TEST_CASE("interval truth: fibres of a wavy strip against the target I-units", "[sim][emulator]") {
  Scenario s = wavy_strip();
  s.defects.resize(1);  // wavy edges alone, 700 mm waves
  s.integration.length_m = 2.1;  // three wave lengths
  s.integration.step_m = 2.1;
  const StripEmulator emu(s, 1);
  REQUIRE(emu.interval_count() == static_cast<int>((s.strip.length_m - 2.1) / 2.1) + 1);
  const IntervalTruth it = emu.interval_truth(3);
  CHECK(it.s0_m == Approx(6.3));
  REQUIRE(it.iunits.size() == 200);
  for (std::size_t j = 0; j < it.iunits.size(); ++j) {
    // Whole wave lengths and a single wave per fibre: numerical = closed form within 0.5 %.
    CHECK(it.iunits[j] == Approx(it.target_iunits[j]).epsilon(0.005).margin(1e-6));
  }
  CHECK(it.iunits.front() > 50.0);
  CHECK(it.iunits[100] < 1e-6);
  CHECK(it.fibre_x_mm.front() == Approx(-s.strip.width_mm / 2 + s.strip.width_mm / 400));
  // The head passed the line 10 m before t = 0: intervals ending at 2.1 .. 8.4 m are complete.
  CHECK(emu.intervals_completed_by(0.0) == 4);
}
