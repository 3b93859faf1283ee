#include "flatsight/geometry/intrinsic_calibration.hpp"

#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flatsight/geometry/laser_plane_calibration.hpp"
#include "flatsight/sim/calibration_targets.hpp"

using namespace flatsight;
using geometry::ViewStatus;
namespace fs = std::filesystem;

namespace {

const geometry::CameraModel& true_camera() {
  static const geometry::CameraModel cam = [] {
    geometry::InstallationParams p;
    // A camera that is not ideal: off-centre principal point, slight tilt, k3.
    p.principal_offset_col_px = 6.3;
    p.principal_offset_row_px = -4.1;
    p.tilt_about_x_deg = 1.0;
    p.distortion = {-0.11, 0.05, 0.0, 0.0, -0.01};
    return geometry::make_installation(p);
  }();
  return cam;
}

const sim::TargetRenderer& renderer() {
  static const sim::TargetRenderer r(true_camera());
  return r;
}

geometry::ChessboardSpec board_of(const sim::CheckerboardSpec& s) {
  return {s.squares_x - 1, s.squares_y - 1, s.square_mm};
}

struct EmulatorViews {
  std::vector<geometry::ViewDetection> views;
};

const EmulatorViews& emulator_views() {
  static const EmulatorViews ev = [] {
    EmulatorViews out;
    const sim::CheckerboardSpec spec;
    const auto poses = sim::checkerboard_poses(true_camera(), spec, 10, 2026);
    sim::TargetImageOptions opt;  // default noise 0.4 % of full scale, 0.6 px optical blur
    for (std::size_t i = 0; i < poses.size(); ++i) {
      opt.seed = i + 1;
      const auto t = renderer().render_checkerboard(spec, poses[i], opt);
      out.views.push_back(geometry::detect_chessboard(t.image, board_of(spec), {},
                                                      "emulator_" + std::to_string(i)));
    }
    return out;
  }();
  return ev;
}

}  // namespace

TEST_CASE("intrinsic calibration on emulator views recovers the true camera", "[geometry]") {
  const auto& views = emulator_views().views;
  for (const auto& v : views) {
    INFO(v.name << ": " << v.reason);
    CHECK(v.status == ViewStatus::used);
  }
  const geometry::IntrinsicResult r = geometry::calibrate_intrinsics(views, {});
  REQUIRE(r.ok);
  const geometry::Intrinsics& t = true_camera().intrinsics();
  WARN("emulator intrinsics: rms " << r.rms_px << " px; fx " << r.intrinsics.fx << " (true " << t.fx
                                   << "), fy " << r.intrinsics.fy << " (" << t.fy << "), cx "
                                   << r.intrinsics.cx << " (" << t.cx << "), cy " << r.intrinsics.cy
                                   << " (" << t.cy << "), k1 " << r.distortion.k1 << " k2 "
                                   << r.distortion.k2 << " k3 " << r.distortion.k3);
  // The intrinsic calibration goals: focal length within 0.2 %, principal point within 1 px.
  CHECK(std::abs(r.intrinsics.fx / t.fx - 1.0) < 0.002);
  CHECK(std::abs(r.intrinsics.fy / t.fy - 1.0) < 0.002);
  CHECK(std::abs(r.intrinsics.cx - t.cx) < 1.0);
  CHECK(std::abs(r.intrinsics.cy - t.cy) < 1.0);
  // Noise of 0.4 % full scale on anti-aliased edges: sub-pixel corners good to a few hundredths.
  CHECK(r.rms_px < 0.08);
  // The distortion as a whole: the recovered model maps the image corner like the true one.
  const geometry::CameraModel rec(true_camera().image_size(), r.intrinsics, r.distortion, {}, {});
  const auto n_true = true_camera().undistort({0.0, 0.0});
  const auto n_rec = rec.undistort({0.0, 0.0});
  REQUIRE((n_true && n_rec));
  CHECK((*n_true - *n_rec).norm() * t.fx < 1.0);
}

TEST_CASE("intrinsics and laser plane calibrated from emulator images meet the goals end to end",
          "[geometry]") {
  const geometry::IntrinsicResult in = geometry::calibrate_intrinsics(emulator_views().views, {});
  REQUIRE(in.ok);
  const geometry::CameraModel estimated(true_camera().image_size(), in.intrinsics, in.distortion,
                                        true_camera().world_to_camera(), true_camera().laser_plane());
  const sim::RhombusPatternSpec sheet;
  const auto xs = sim::rhombus_sheet_positions(sheet, 1000.0, 5);
  std::vector<geometry::PlaneView> views;
  sim::TargetImageOptions opt;
  for (std::size_t k = 0; k < xs.size(); ++k) {
    opt.seed = 300 + k;
    const auto t = renderer().render_rhombus_in_laser_plane(sheet, xs[k], 30.0, opt);
    views.push_back(geometry::detect_plane_pattern(t.image, {}, "sheet_" + std::to_string(k)));
  }
  geometry::LaserPlaneOptions lo;
  lo.x_mm = xs;
  lo.z_mm = 30.0;
  const auto r = geometry::calibrate_laser_plane(estimated, views, {}, lo);
  INFO(r.error);
  REQUIRE(r.ok);
  // The fitted mapping against the true one over the roll path and working heights.
  double worst = 0.0;
  for (double x = -990.0; x <= 990.0; x += 30.0)
    for (double z = 30.0; z <= 130.0; z += 10.0) {
      const auto px = true_camera().laser_plane_to_image(x, z);
      const auto back = r.model.image_to_laser_plane(px->col, px->row);
      worst = std::max(worst, std::hypot(back->x_mm - x, back->z_mm - z));
    }
  const auto& q = r.residuals;
  WARN("end to end (estimated intrinsics): px mean " << q.px.mean << " std " << q.px.std << " max "
                                                     << q.px.max << "; mm mean " << q.mm.mean
                                                     << " std " << q.mm.std << " max " << q.mm.max
                                                     << "; mapping vs truth " << worst << " mm");
  // The intrinsic calibration goals.
  CHECK(q.px.mean <= 0.08);
  CHECK(q.px.max <= 0.2);
  CHECK(q.mm.mean <= 0.12);
  CHECK(q.mm.max <= 0.25);
  CHECK(worst < 0.25);
}

TEST_CASE("a blurred view is rejected as blurred", "[geometry]") {
  const sim::CheckerboardSpec spec;
  const auto pose = sim::checkerboard_poses(true_camera(), spec, 1, 9).front();
  sim::TargetImageOptions opt;
  opt.blur_sigma_px = 3.0;
  const auto t = renderer().render_checkerboard(spec, pose, opt);
  const auto v = geometry::detect_chessboard(t.image, board_of(spec), {}, "blurred.png");
  INFO(v.reason);
  CHECK((v.status == ViewStatus::blurred || v.status == ViewStatus::not_found));
  if (v.status == ViewStatus::blurred) CHECK(v.reason.find("blurred") != std::string::npos);
  // A milder blur (edge width 5.5 px on 37 px squares, ratio 0.15) is used but flagged as soft.
  opt.blur_sigma_px = 1.8;
  const auto t2 = renderer().render_checkerboard(spec, pose, opt);
  const auto v2 = geometry::detect_chessboard(t2.image, board_of(spec), {}, "blurred2.png");
  INFO(v2.reason << " edge width " << v2.edge_width_px << " ratio " << v2.edge_width_ratio);
  CHECK(v2.status == ViewStatus::used);
  CHECK(v2.warning.find("soft") != std::string::npos);
  // The sharp view (0.6 px optics) carries no warning.
  const auto t3 = renderer().render_checkerboard(spec, pose, {});
  const auto v3 = geometry::detect_chessboard(t3.image, board_of(spec), {}, "sharp.png");
  CHECK(v3.status == ViewStatus::used);
  CHECK(v3.warning.empty());
}

TEST_CASE("the blur check is relative to the squares' size in the image", "[geometry]") {
  const sim::CheckerboardSpec spec;
  const auto pose = sim::checkerboard_poses(true_camera(), spec, 1, 9).front();
  sim::TargetImageOptions opt;
  opt.blur_sigma_px = 1.2;
  const auto t = renderer().render_checkerboard(spec, pose, opt);
  const auto v = geometry::detect_chessboard(t.image, board_of(spec), {}, "soft.png");
  REQUIRE(v.status == ViewStatus::used);
  // The square side is the median distance of neighbouring corners.
  CHECK(v.square_px > 30.0);
  CHECK(v.square_px < 45.0);
  CHECK(v.edge_width_ratio == Approx(v.edge_width_px / v.square_px));
  // The same view, shrunk to half its size: the same blur in pixels is twice as wide relative to
  // the squares, and the view is rejected.
  cv::Mat half;
  cv::resize(t.image, half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  cv::GaussianBlur(half, half, cv::Size(0, 0), 1.2);
  const auto h = geometry::detect_chessboard(half, board_of(spec), {}, "half.png");
  INFO(h.reason << " edge width " << h.edge_width_px << " ratio " << h.edge_width_ratio);
  CHECK(h.status == ViewStatus::blurred);
  CHECK(h.reason.find("of the") != std::string::npos);
  // An absolute limit in pixels, when asked for, rejects too.
  geometry::DetectionOptions strict;
  strict.max_edge_width_px = 0.9 * v.edge_width_px;
  const auto s = geometry::detect_chessboard(t.image, board_of(spec), strict, "strict.png");
  CHECK(s.status == ViewStatus::blurred);
  // A rejection limit below the warning limit is a configuration error naming both.
  geometry::DetectionOptions bad;
  bad.max_edge_width_ratio = 0.1;
  std::string why;
  CHECK_FALSE(bad.validate(&why));
  CHECK(why.find("max_edge_width_ratio 0.1") != std::string::npos);
  CHECK(why.find("warn_edge_width_ratio (0.14") != std::string::npos);
}

TEST_CASE("an image without a board is rejected as not found", "[geometry]") {
  const cv::Mat blank(1024, 1280, CV_8UC1, cv::Scalar(90));
  const auto v = geometry::detect_chessboard(blank, {16, 11, 60.0}, {}, "blank.png");
  CHECK(v.status == ViewStatus::not_found);
  const auto e = geometry::detect_chessboard(cv::Mat(), {16, 11, 60.0}, {}, "missing.png");
  CHECK(e.status == ViewStatus::unreadable);
}

TEST_CASE("a board whose corners lie near the image border is rejected for too few corners",
          "[geometry]") {
  const sim::CheckerboardSpec spec;
  const auto pose = sim::checkerboard_poses(true_camera(), spec, 1, 9).front();
  const auto t = renderer().render_checkerboard(spec, pose, {});
  geometry::DetectionOptions opt;
  opt.border_px = 420.0;  // most of this board is within 420 px of the border
  const auto v = geometry::detect_chessboard(t.image, board_of(spec), opt, "edge.png");
  INFO(v.reason);
  CHECK(v.status == ViewStatus::too_few_corners);
  CHECK(v.reason.find("too few corners") != std::string::npos);
  // Asked for a larger board than printed, the detector never finds it (in bounded time).
  const auto v2 = geometry::detect_chessboard(t.image, {18, 11, 60.0}, {}, "edge.png");
  CHECK(v2.status == ViewStatus::not_found);
}

TEST_CASE("too few usable views is an error", "[geometry]") {
  auto views = emulator_views().views;
  views.resize(2);
  const auto r = geometry::calibrate_intrinsics(views, {});
  CHECK_FALSE(r.ok);
  CHECK(r.error.find("too few usable views") != std::string::npos);
}

TEST_CASE("views of different sizes are an error naming the views", "[geometry]") {
  auto views = emulator_views().views;
  views[3].image_size = {640, 512};
  const auto r = geometry::calibrate_intrinsics(views, {});
  CHECK_FALSE(r.ok);
  CHECK(r.error.find("different sizes") != std::string::npos);
  CHECK(r.error.find(views[3].name) != std::string::npos);
}

TEST_CASE("a degenerate set of parallel views is an error", "[geometry]") {
  const sim::CheckerboardSpec spec;
  std::vector<geometry::ViewDetection> views;
  for (int i = 0; i < 3; ++i) {
    sim::TargetPose pose;  // fronto-parallel, only translated
    pose.t = {-450.0 + 20.0 * i, -300.0 + 15.0 * i, 1500.0 + 40.0 * i};
    const auto t = renderer().render_checkerboard(spec, pose, {});
    views.push_back(geometry::detect_chessboard(t.image, board_of(spec), {}, "parallel"));
    REQUIRE(views.back().status == ViewStatus::used);
  }
  const auto r = geometry::calibrate_intrinsics(views, {});
  INFO(r.error);
  CHECK_FALSE(r.ok);
  CHECK(r.error.find("degenerate") != std::string::npos);
}

TEST_CASE("real checkerboard views calibrate no worse than plain OpenCV", "[geometry][realdata]") {
  const char* root = std::getenv("FLATSIGHT_REALDATA_DIR");
  const fs::path dir = fs::path(root ? root : "") / "ros2_surface_scanner" / "calibration";
  if (root == nullptr || !fs::is_directory(dir)) {
    WARN("real data not available (" << dir << "); test skipped");
    return;
  }
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".png") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  REQUIRE(files.size() >= 10);
  const cv::Size pattern(8, 6);
  const double square = 25.0;  // unknown print size; it scales t only, not the RMS

  // Plain OpenCV, as its tutorial does it: default detector flags, 11x11 cornerSubPix, default
  // calibrateCamera flags (k1, k2, p1, p2, k3).
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  std::vector<cv::Point3f> board;
  for (int r = 0; r < pattern.height; ++r)
    for (int c = 0; c < pattern.width; ++c) board.emplace_back(c * square, r * square, 0.0f);
  cv::Size size;
  for (const auto& f : files) {
    const cv::Mat colour = cv::imread(f.string());
    cv::Mat grey;
    cv::cvtColor(colour, grey, cv::COLOR_BGR2GRAY);
    size = grey.size();
    std::vector<cv::Point2f> corners;
    if (!cv::findChessboardCorners(grey, pattern, corners)) continue;
    cv::cornerSubPix(grey, corners, cv::Size(11, 11), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.001));
    obj.push_back(board);
    img.push_back(corners);
  }
  cv::Mat K, D;
  std::vector<cv::Mat> rv, tv;
  const double plain_rms = cv::calibrateCamera(obj, img, size, K, D, rv, tv);

  std::vector<geometry::ViewDetection> views;
  for (const auto& f : files)
    views.push_back(geometry::detect_chessboard(cv::imread(f.string()), {8, 6, square}, {},
                                                f.filename().string()));
  for (const auto& v : views)
    if (v.status != ViewStatus::used) WARN(v.name << ": " << v.reason);
  geometry::IntrinsicOptions same_model;
  same_model.tangential = true;
  const auto ours = geometry::calibrate_intrinsics(views, same_model);
  const auto radial = geometry::calibrate_intrinsics(views, {});
  REQUIRE(ours.ok);
  REQUIRE(radial.ok);
  WARN("real data: plain OpenCV rms " << plain_rms << " px on " << obj.size() << " views; ours "
                                      << ours.rms_px << " px (same model) / " << radial.rms_px
                                      << " px (radial only) on " << ours.used.size()
                                      << " views; fx " << ours.intrinsics.fx << " vs "
                                      << K.at<double>(0, 0));
  CHECK(ours.used.size() == obj.size());
  CHECK(ours.rms_px <= plain_rms);
}
