#include "flatsight/geometry/laser_plane_calibration.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>

#include <opencv2/imgcodecs.hpp>

#include "flatsight/sim/calibration_targets.hpp"

using namespace flatsight;

namespace {

const geometry::CameraModel& true_camera() {
  static const geometry::CameraModel cam = [] {
    geometry::InstallationParams p;
    p.principal_offset_col_px = 6.3;
    p.principal_offset_row_px = -4.1;
    p.tilt_about_x_deg = 1.5;
    p.tilt_about_y_deg = -0.8;
    p.rotation_about_z_deg = 0.7;
    p.distortion = {-0.11, 0.05, 0.0, 0.0, -0.01};
    return geometry::make_installation(p);
  }();
  return cam;
}

const sim::TargetRenderer& renderer() {
  static const sim::TargetRenderer r(true_camera());
  return r;
}

geometry::PlanePatternSpec rhombus_pattern() {
  geometry::PlanePatternSpec p;  // 13 x 4, pitch 50, diagonals 30 (the renderer's defaults)
  return p;
}

struct RhombusSet {
  std::vector<geometry::PlaneView> views;
  std::vector<double> x_mm;
  std::vector<sim::RenderedTarget> truth;
};

/// Five placements of the sheet across the 2000 mm roll path, first row 15 mm above it.
const RhombusSet& rhombus_set() {
  static const RhombusSet set = [] {
    RhombusSet s;
    const sim::RhombusPatternSpec spec;
    s.x_mm = sim::rhombus_sheet_positions(spec, 1000.0, 5);
    sim::TargetImageOptions opt;  // 0.4 % noise, 0.6 px blur
    for (std::size_t k = 0; k < s.x_mm.size(); ++k) {
      opt.seed = 100 + k;
      s.truth.push_back(renderer().render_rhombus_in_laser_plane(spec, s.x_mm[k], 15.0, opt));
      if (const char* dir = std::getenv("FLATSIGHT_DUMP_DIR"))
        cv::imwrite(std::string(dir) + "/rhombus_" + std::to_string(k) + ".png", s.truth.back().image);
      s.views.push_back(geometry::detect_plane_pattern(s.truth.back().image, rhombus_pattern(),
                                                       "rhombus_" + std::to_string(k)));
    }
    return s;
  }();
  return set;
}

/// Largest distance (mm, in x and z) between the calibrated and the true image -> laser-plane
/// mapping over the region the pattern covered.
double mapping_error_mm(const geometry::CameraModel& fitted) {
  double worst = 0.0;
  for (double x = -990.0; x <= 990.0; x += 30.0)
    for (double z = 15.0; z <= 120.0; z += 15.0) {
      const auto px = true_camera().laser_plane_to_image(x, z);
      const auto back = fitted.image_to_laser_plane(px->col, px->row);
      worst = std::max(worst, std::hypot(back->x_mm - x, back->z_mm - z));
    }
  return worst;
}

}  // namespace

TEST_CASE("rhombus centroids are found in pattern order", "[geometry]") {
  const RhombusSet& s = rhombus_set();
  for (std::size_t k = 0; k < s.views.size(); ++k) {
    const auto& v = s.views[k];
    INFO(v.name << ": " << v.reason);
    REQUIRE(v.found);
    REQUIRE(v.image_points.size() == 52);
    double worst = 0.0;
    for (std::size_t m = 0; m < 52; ++m)
      worst = std::max(worst, cv::norm(v.image_points[m] - s.truth[k].reference_px[v.indices[m]]));
    // Raw centroids, before the perspective correction: within a quarter pixel of the true
    // centre images (so the ordering is right); the correction removes the rest.
    CHECK(worst < 0.25);
  }
}

TEST_CASE("laser-plane calibration from rhombus images meets the back-projection goals",
          "[geometry]") {
  const RhombusSet& s = rhombus_set();
  geometry::LaserPlaneOptions opt;
  opt.x_mm = s.x_mm;
  opt.z_mm = 15.0;
  // The intrinsics are the true ones here, to measure this step alone.
  const auto r = geometry::calibrate_laser_plane(true_camera(), s.views, rhombus_pattern(), opt);
  INFO(r.error);
  REQUIRE(r.ok);
  const auto& q = r.residuals;
  WARN("rhombus laser-plane calibration, " << q.points << " points: px mean " << q.px.mean
                                           << " std " << q.px.std << " max " << q.px.max
                                           << "; mm mean " << q.mm.mean << " std " << q.mm.std
                                           << " max " << q.mm.max << "; mapping error vs truth "
                                           << mapping_error_mm(r.model) << " mm");
  CHECK(q.points == 5 * 52);
  // The laser-plane calibration goals: mean <= 0.08 px and 0.12 mm, max <= 0.2 px and 0.25 mm.
  CHECK(q.px.mean <= 0.08);
  CHECK(q.px.max <= 0.2);
  CHECK(q.mm.mean <= 0.12);
  CHECK(q.mm.max <= 0.25);
  // And the fitted mapping itself agrees with the true one over the covered region.
  CHECK(mapping_error_mm(r.model) < 0.25);
}

TEST_CASE("without the centroid correction the rhombus fit is measurably worse", "[geometry]") {
  const RhombusSet& s = rhombus_set();
  geometry::LaserPlaneOptions opt;
  opt.x_mm = s.x_mm;
  opt.z_mm = 15.0;
  const auto with = geometry::calibrate_laser_plane(true_camera(), s.views, rhombus_pattern(), opt);
  opt.centroid_iterations = 0;
  const auto without = geometry::calibrate_laser_plane(true_camera(), s.views, rhombus_pattern(), opt);
  REQUIRE((with.ok && without.ok));
  WARN("mapping error vs truth: corrected " << mapping_error_mm(with.model) << " mm, uncorrected "
                                            << mapping_error_mm(without.model) << " mm");
  CHECK(mapping_error_mm(with.model) < mapping_error_mm(without.model));
}

TEST_CASE("laser-plane calibration from a chessboard in the laser plane", "[geometry]") {
  sim::CheckerboardSpec spec;
  spec.squares_x = 14;
  spec.squares_y = 5;
  spec.square_mm = 40.0;
  spec.margin_mm = 40.0;
  const std::vector<double> xs{-950.0, -450.0, 50.0, 430.0};
  std::vector<geometry::PlaneView> views;
  geometry::PlanePatternSpec pattern;
  pattern.kind = geometry::PlanePatternKind::chessboard;
  pattern.cols = 13;
  pattern.rows = 4;
  pattern.pitch_mm = 40.0;
  for (std::size_t k = 0; k < xs.size(); ++k) {
    const auto t = renderer().render_checkerboard_in_laser_plane(spec, xs[k], 20.0, {});
    views.push_back(geometry::detect_plane_pattern(t.image, pattern, "board_" + std::to_string(k)));
    INFO(views.back().reason);
    REQUIRE(views.back().found);
    // Canonical order: index 0 is the lower-left corner.
    for (std::size_t m = 0; m < views.back().indices.size(); ++m)
      CHECK(cv::norm(views.back().image_points[m] - t.reference_px[views.back().indices[m]]) < 0.2);
  }
  geometry::LaserPlaneOptions opt;
  opt.x_mm = xs;
  opt.z_mm = 20.0;
  const auto r = geometry::calibrate_laser_plane(true_camera(), views, pattern, opt);
  INFO(r.error);
  REQUIRE(r.ok);
  WARN("chessboard laser-plane calibration: px mean " << r.residuals.px.mean << " max "
                                                      << r.residuals.px.max << "; mm mean "
                                                      << r.residuals.mm.mean << " max "
                                                      << r.residuals.mm.max);
  CHECK(r.residuals.px.mean <= 0.08);
  CHECK(r.residuals.mm.mean <= 0.12);
  CHECK(mapping_error_mm(r.model) < 0.3);
}

TEST_CASE("rhombus calibration holds under uneven light, 12-bit noise and stronger blur",
          "[geometry]") {
  const sim::RhombusPatternSpec spec;
  const auto xs = sim::rhombus_sheet_positions(spec, 1000.0, 5);
  sim::TargetImageOptions opt;
  opt.bit_depth = 12;
  opt.noise_std = 0.015;  // 1.5 % of full scale
  opt.blur_sigma_px = 1.0;
  std::vector<geometry::PlaneView> views;
  for (std::size_t k = 0; k < xs.size(); ++k) {
    opt.seed = 700 + k;
    cv::Mat img = renderer().render_rhombus_in_laser_plane(spec, xs[k], 15.0, opt).image;
    // Light falling off from the image centre to 55 % at the sides (lens vignetting, lamp).
    cv::Mat f;
    img.convertTo(f, CV_32F);
    for (int c = 0; c < f.cols; ++c) {
      const float g = 1.0f - 0.45f * std::pow(std::abs(c - f.cols / 2.0f) / (f.cols / 2.0f), 2.0f);
      f.col(c) *= g;
    }
    f.convertTo(img, CV_16U);
    views.push_back(geometry::detect_plane_pattern(img, rhombus_pattern(), "adverse_" + std::to_string(k)));
    INFO(views.back().reason);
    CHECK(views.back().found);
  }
  geometry::LaserPlaneOptions lo;
  lo.x_mm = xs;
  lo.z_mm = 15.0;
  const auto r = geometry::calibrate_laser_plane(true_camera(), views, rhombus_pattern(), lo);
  REQUIRE(r.ok);
  WARN("adverse rhombus images: px mean " << r.residuals.px.mean << " max " << r.residuals.px.max
                                          << "; mm mean " << r.residuals.mm.mean << " max "
                                          << r.residuals.mm.max << "; mapping vs truth "
                                          << mapping_error_mm(r.model) << " mm");
  CHECK(r.residuals.px.mean <= 0.08);
  CHECK(r.residuals.px.max <= 0.2);
  CHECK(r.residuals.mm.mean <= 0.12);
  CHECK(r.residuals.mm.max <= 0.25);
  // Residuals cannot show a bias shared by all points; the true mapping does (a centroid taken
  // against a constant white level was 0.56 mm off here).
  CHECK(mapping_error_mm(r.model) < 0.1);
}

TEST_CASE("laser-plane calibration reports bad input", "[geometry]") {
  const RhombusSet& s = rhombus_set();
  geometry::LaserPlaneOptions opt;
  opt.z_mm = 15.0;
  opt.x_mm = {0.0};  // not one per view
  auto r = geometry::calibrate_laser_plane(true_camera(), s.views, rhombus_pattern(), opt);
  CHECK_FALSE(r.ok);
  CHECK(r.error.find("x-mm") != std::string::npos);

  opt.x_mm = s.x_mm;
  std::vector<geometry::PlaneView> none = s.views;
  for (auto& v : none) v.found = false;
  r = geometry::calibrate_laser_plane(true_camera(), none, rhombus_pattern(), opt);
  CHECK_FALSE(r.ok);
  CHECK(r.error.find("none") != std::string::npos);

  std::vector<geometry::PlaneView> resized = s.views;
  resized[2].image_size = {640, 480};
  r = geometry::calibrate_laser_plane(true_camera(), resized, rhombus_pattern(), opt);
  CHECK_FALSE(r.ok);
  CHECK(r.error.find(resized[2].name) != std::string::npos);

  // A blank image: no pattern, with the count in the reason.
  const auto blank = geometry::detect_plane_pattern(cv::Mat(1024, 1280, CV_8UC1, cv::Scalar(200)),
                                                    rhombus_pattern(), "blank");
  CHECK_FALSE(blank.found);
  CHECK(blank.reason.find("expected 52") != std::string::npos);
  // The wrong pattern size.
  geometry::PlanePatternSpec wrong = rhombus_pattern();
  wrong.cols = 12;
  const auto w = geometry::detect_plane_pattern(s.truth[0].image, wrong, "wrong");
  CHECK_FALSE(w.found);
}
