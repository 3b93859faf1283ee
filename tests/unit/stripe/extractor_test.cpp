#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "flatsight/stripe/extractor.hpp"
#include "synthetic_stripe.hpp"

using namespace flatsight::stripe;
using namespace flatsight::stripe::testing;

namespace {

constexpr int kW = 1280;
constexpr int kH = 1024;

RollPath test_roll_path() { return RollPath{2.0e-5, -0.0256, 812.0}; }  // 812 at 0, ~803.8 at 640

// A scene with a strip between columns [first, last]: roll-path stripe outside, a wavy surface
// `height` px above the roll path inside, a shadow of 4 columns on each side.
struct Scene {
  std::vector<double> truth;
  StripeSpec spec;
  cv::Mat f;
};

Scene strip_scene(int first, int last, double height, double amplitude = 180.0, unsigned seed = 1) {
  const RollPath rp = test_roll_path();
  Scene s;
  s.truth.assign(kW, kNoStripe);
  for (int c = 0; c < kW; ++c) {
    if (c < first - 4 || c > last + 4) s.truth[c] = rp.row_at(c);
    else if (c >= first && c <= last) s.truth[c] = rp.row_at(c) - height - 8.0 * std::sin(c / 60.0);
  }
  s.spec = make_stripe(kW, [&](int c) { return s.truth[c]; }, amplitude);
  s.f = blank(kW, kH, 12.0);
  add_stripe(s.f, s.spec);
  add_noise(s.f, 2.0, seed);
  return s;
}

ExtractionParams method_params() {
  ExtractionParams p;
  p.roll_path = test_roll_path();
  return p;
}

}  // namespace

TEST_CASE("a clean stripe is measured to a few hundredths of a pixel without a roll path", "[stripe][extractor]") {
  std::vector<double> truth(kW);
  for (int c = 0; c < kW; ++c) truth[c] = 500.0 + 30.0 * std::sin(c / 90.0) + 0.37 * std::cos(c / 7.0);
  cv::Mat f = blank(kW, kH, 10.0);
  add_stripe(f, make_stripe(kW, [&](int c) { return truth[c]; }, 200.0));
  const ExtractionResult r = extract_stripe(to_image(f));
  REQUIRE(r.status == ExtractionStatus::kOk);
  const Errors e = compare(r, truth);
  // 8-bit rounding of a 200-level stripe limits the centre of mass to about 0.01 px.
  CHECK(e.rms < 0.03);
  CHECK(e.max_abs < 0.1);
  CHECK(e.missing == 0);
  CHECK(r.diagnostics.columns_measured == kW);
}

TEST_CASE("16-bit frames give the same rows as 8-bit frames", "[stripe][extractor]") {
  std::vector<double> truth(kW);
  for (int c = 0; c < kW; ++c) truth[c] = 300.25 + 0.01 * c;
  cv::Mat f = blank(kW, kH, 10.0);
  add_stripe(f, make_stripe(kW, [&](int c) { return truth[c]; }, 200.0));
  add_noise(f, 1.0, 7);
  ExtractionParams p;
  p.white_level = 4095;  // 12-bit camera in a 16-bit container: levels x16
  const ExtractionResult r16 = extract_stripe(to_image(f, CV_16UC1, 16.0), p);
  REQUIRE(r16.status == ExtractionStatus::kOk);
  const Errors e = compare(r16, truth);
  CHECK(e.rms < 0.05);  // noise of 1 level on a 200-level stripe: about 0.02 px expected
  CHECK(e.missing == 0);
}

TEST_CASE("noise alone gives no stripe", "[stripe][extractor]") {
  cv::Mat f = blank(kW, kH, 40.0);
  add_noise(f, 6.0, 3);
  // Specks: single bright pixels everywhere.
  for (int i = 0; i < 400; ++i) f.at<float>((i * 7919) % kH, (i * 104729) % kW) = 250.0F;
  const ExtractionResult r = extract_stripe(to_image(f));
  CHECK(r.columns_reported() <= kW / 100);
  CHECK(r.status != ExtractionStatus::kBadImage);
}

TEST_CASE("a gap left by laser degradation is filled", "[stripe][extractor]") {
  std::vector<double> truth(kW);
  for (int c = 0; c < kW; ++c) truth[c] = 600.0 + 15.0 * std::sin(c / 120.0);
  StripeSpec s = make_stripe(kW, [&](int c) { return truth[c]; }, 160.0);
  for (int c = 500; c < 560; ++c) s.amplitude[c] = 3.0;  // laser almost gone
  for (int c = 800; c < 900; ++c) s.amplitude[c] = (c % 9 < 4) ? 0.0 : 160.0;  // flickering
  cv::Mat f = blank(kW, kH, 15.0);
  add_stripe(f, s);
  add_noise(f, 2.0, 11);
  const ExtractionResult r = extract_stripe(to_image(f));
  REQUIRE(r.status == ExtractionStatus::kOk);
  for (int c = 500; c < 560; ++c) {
    INFO("column " << c);
    CHECK(r.points[c].state == PointState::kFilled);
  }
  const Errors e = compare(r, truth);
  CHECK(e.missing == 0);
  // Interpolation over 60 columns of a gentle curve: well under 1 px.
  CHECK(e.max_abs < 0.5);
  CHECK(r.diagnostics.gaps_filled >= 2);
}

TEST_CASE("smoothing along the stripe reduces the noise of a weak stripe without moving a curved one", "[stripe][extractor]") {
  std::vector<double> truth(kW);
  for (int c = 0; c < kW; ++c) truth[c] = 500.0 + 30.0 * std::sin(c / 90.0);
  cv::Mat f = blank(kW, kH, 20.0);
  add_stripe(f, make_stripe(kW, [&](int c) { return truth[c]; }, 45.0, 1.2));
  add_noise(f, 5.0, 21);
  const cv::Mat img = to_image(f);
  ExtractionParams raw;
  raw.smooth_half_columns = 0;
  const Errors e_raw = compare(extract_stripe(img, raw), truth);
  const Errors e = compare(extract_stripe(img, ExtractionParams{}), truth);
  INFO("rms raw " << e_raw.rms << " px, smoothed " << e.rms << " px");
  REQUIRE(e_raw.compared > kW * 9 / 10);
  REQUIRE(e.compared >= e_raw.compared);
  // Independent noise over the 13 columns of a quadratic Savitzky-Golay window: the RMS falls to
  // about 0.42 of the raw one; 0.6 leaves room for the window ends and for the curvature.
  CHECK(e.rms < 0.6 * e_raw.rms);
  // The curvature (0.004 px/column^2) is followed: a quadratic window has no second-order bias.
  CHECK(e.rms < 0.1);
}

TEST_CASE("a step of a few pixels across a short gap is left as a break, not bridged", "[stripe][extractor]") {
  std::vector<double> truth(kW);
  for (int c = 0; c < kW; ++c) truth[c] = c < 640 ? 505.0 : 511.0;  // a strip edge onto the rolls
  StripeSpec s = make_stripe(kW, [&](int c) { return truth[c]; }, 150.0, 1.2);
  s.amplitude[638] = s.amplitude[639] = 0.0;  // the edge itself is not seen
  cv::Mat f = blank(kW, kH, 12.0);
  add_stripe(f, s);
  add_noise(f, 2.0, 5);
  const ExtractionResult r = extract_stripe(to_image(f));
  REQUIRE(r.status == ExtractionStatus::kOk);
  CHECK(r.points[638].state == PointState::kNone);
  CHECK(r.points[639].state == PointState::kNone);
  const Errors e = compare(r, truth);
  // Smoothing stops at the break: the rows next to the step stay on their own side.
  CHECK(e.over_1px == 0);
  CHECK(e.max_abs < 0.2);
}

TEST_CASE("a spurious bright streak above the stripe is rejected", "[stripe][extractor]") {
  std::vector<double> truth(kW);
  for (int c = 0; c < kW; ++c) truth[c] = 700.0 - 0.02 * c;
  cv::Mat f = blank(kW, kH, 10.0);
  add_stripe(f, make_stripe(kW, [&](int c) { return truth[c]; }, 120.0));
  // A streak (spark) brighter than the laser, slanted, 90 columns long, 60-90 px above it.
  StripeSpec streak = make_stripe(kW, [&](int c) { return truth[c] - 60.0 - 0.3 * (c - 400); }, 0.0, 1.2);
  for (int c = 400; c < 490; ++c) streak.amplitude[c] = 240.0;
  add_stripe(f, streak);
  add_noise(f, 2.0, 5);
  const ExtractionResult r = extract_stripe(to_image(f));
  REQUIRE(r.status == ExtractionStatus::kOk);
  const Errors e = compare(r, truth);
  CHECK(e.max_abs < 0.3);  // every reported column is on the laser, none on the streak
  CHECK(e.missing == 0);
  CHECK(r.diagnostics.splines_removed >= 1);
}

TEST_CASE("a specular second stripe is not followed", "[stripe][extractor]") {
  std::vector<double> truth(kW);
  for (int c = 0; c < kW; ++c) truth[c] = 520.0 + 10.0 * std::sin(c / 200.0);
  cv::Mat f = blank(kW, kH, 10.0);
  StripeSpec laser = make_stripe(kW, [&](int c) { return truth[c]; }, 150.0);
  // The reflection: a copy 35 px lower, weaker overall but brighter over a stretch of 120 columns
  // where the laser itself is dimmed.
  StripeSpec mirror = make_stripe(kW, [&](int c) { return truth[c] + 35.0; }, 60.0, 2.0);
  for (int c = 600; c < 720; ++c) {
    mirror.amplitude[c] = 200.0;
    laser.amplitude[c] = 90.0;
  }
  add_stripe(f, laser);
  add_stripe(f, mirror);
  add_noise(f, 2.0, 9);
  const ExtractionResult r = extract_stripe(to_image(f));
  REQUIRE(r.status == ExtractionStatus::kOk);
  const Errors e = compare(r, truth);
  CHECK(e.max_abs < 0.3);
  CHECK(e.missing == 0);
  for (int c = 600; c < 720; ++c) CHECK(r.points[c].state == PointState::kMeasured);
}

TEST_CASE("the strip limits are found by the local search along the roll path", "[stripe][extractor]") {
  const Scene s = strip_scene(330, 1010, 70.0);
  const ExtractionResult r = extract_stripe(to_image(s.f), method_params());
  REQUIRE(r.status == ExtractionStatus::kOk);
  // The roll-path stripe ends 4 columns before the strip (the shadow).
  CHECK(r.roll_left_end == 325);
  CHECK(r.roll_right_begin == 1015);
  CHECK(r.surface_first_column == 330);
  CHECK(r.surface_last_column == 1010);
  for (int c = 0; c <= 325; ++c) CHECK(r.points[c].region == PointRegion::kRollPath);
  for (int c = 330; c <= 1010; ++c) CHECK(r.points[c].region == PointRegion::kSurface);
  const Errors e = compare(r, s.truth);
  CHECK(e.false_points == 0);
  CHECK(e.missing == 0);
  CHECK(e.rms < 0.05);  // noise 2 levels on a 180-level stripe
  // Only the search areas were read: much less than the frame.
  CHECK(r.diagnostics.pixels_read < static_cast<long long>(kW) * kH / 2);
}

TEST_CASE("with no strip only the roll-path stripe is reported", "[stripe][extractor]") {
  const RollPath rp = test_roll_path();
  cv::Mat f = blank(kW, kH, 12.0);
  add_stripe(f, make_stripe(kW, [&](int c) { return rp.row_at(c); }, 150.0));
  for (int c = 700; c < 706; ++c) f.col(c) = cv::Scalar(12.0);  // a short roll-path gap
  add_noise(f, 2.0, 4);
  const ExtractionResult r = extract_stripe(to_image(f), method_params());
  CHECK(r.status == ExtractionStatus::kNoStrip);
  CHECK(r.roll_left_end == kW - 1);
  for (int c = 700; c < 706; ++c) CHECK(r.points[c].state == PointState::kFilled);
  CHECK(r.columns_reported() == kW);
}

TEST_CASE("the laser focus narrows the global search area", "[stripe][extractor]") {
  const Scene s = strip_scene(330, 1010, 70.0);
  ExtractionParams p = method_params();
  p.strip_max_height_px = 320;
  const ExtractionResult wide = extract_stripe(to_image(s.f), p);
  p.laser_focus_px = ImagePoint{670.0, -5000.0};
  const ExtractionResult narrow = extract_stripe(to_image(s.f), p);
  REQUIRE(narrow.status == ExtractionStatus::kOk);
  // Near the limits the fan allows only rows close to the roll path; in the middle it is as tall.
  CHECK(narrow.global_top[335] > wide.global_top[335] + 100);
  CHECK(narrow.global_top[670] == wide.global_top[670]);
  CHECK(narrow.diagnostics.pixels_read < wide.diagnostics.pixels_read);
  const Errors e = compare(narrow, s.truth);
  CHECK(e.missing == 0);
  CHECK(e.false_points == 0);
}

TEST_CASE("bad frames and bad parameters are reported, not thrown", "[stripe][extractor]") {
  StripeExtractor ex;
  CHECK(ex.extract(cv::Mat()).status == ExtractionStatus::kBadImage);
  CHECK(ex.extract(cv::Mat(10, 10, CV_32F, cv::Scalar(0))).status == ExtractionStatus::kBadImage);
  CHECK(ex.extract(cv::Mat(10, 10, CV_8UC3, cv::Scalar(0))).status == ExtractionStatus::kBadImage);
  CHECK(ex.extract(cv::Mat(1, 1, CV_8UC1, cv::Scalar(255))).status == ExtractionStatus::kNoStripe);
  ExtractionParams bad;
  bad.background_outer_px = bad.peak_half_window_px;
  StripeExtractor ex2(bad);
  const ExtractionResult r = ex2.extract(cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)));
  CHECK(r.status == ExtractionStatus::kBadParams);
  CHECK(r.message.find("background_outer_px") != std::string::npos);
  std::string why;
  CHECK_FALSE(ex.set_params(bad, &why));
  CHECK(why.find("background_outer_px") != std::string::npos);
  // A roll path far outside the image: nothing found, no crash.
  ExtractionParams off;
  off.roll_path = RollPath{0, 0, -5000};
  CHECK(extract_stripe(cv::Mat(64, 64, CV_8UC1, cv::Scalar(0)), off).status == ExtractionStatus::kNoStripe);
}
