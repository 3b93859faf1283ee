#include "flatsight/sim/calibration_targets.hpp"

#include <catch2/catch.hpp>
#include <cstdlib>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

using namespace flatsight;

namespace {

const sim::TargetRenderer& renderer() {
  static const sim::TargetRenderer r(geometry::make_installation());
  return r;
}

}  // namespace

TEST_CASE("rendered checkerboards are found by OpenCV at their true corners", "[geometry][sim]") {
  const sim::CheckerboardSpec spec;
  const auto poses = sim::checkerboard_poses(renderer().model(), spec, 3, 42);
  REQUIRE(poses.size() == 3);
  sim::TargetImageOptions opt;
  opt.noise_std = 0.0;
  for (const auto& pose : poses) {
    const sim::RenderedTarget t = renderer().render_checkerboard(spec, pose, opt);
    if (const char* dir = std::getenv("FLATSIGHT_DUMP_DIR"))
      cv::imwrite(std::string(dir) + "/board_" + std::to_string(&pose - poses.data()) + ".png", t.image);
    std::vector<cv::Point2f> corners;
    REQUIRE(cv::findChessboardCorners(t.image, spec.inner_corners(), corners));
    cv::cornerSubPix(t.image, corners, cv::Size(5, 5), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-4));
    // OpenCV may start from either end of the board; compare with the nearer ordering.
    double fwd = 0.0, rev = 0.0;
    const std::size_t n = corners.size();
    for (std::size_t i = 0; i < n; ++i) {
      fwd = std::max(fwd, cv::norm(cv::Point2d(corners[i]) - t.reference_px[i]));
      rev = std::max(rev, cv::norm(cv::Point2d(corners[i]) - t.reference_px[n - 1 - i]));
    }
    // Sub-pixel corners on an anti-aliased, noise-free board: well below 0.1 px.
    CHECK(std::min(fwd, rev) < 0.1);
  }
}

TEST_CASE("rendering is deterministic for the same seed and differs for another", "[geometry][sim]") {
  const sim::CheckerboardSpec spec;
  const auto pose = sim::checkerboard_poses(renderer().model(), spec, 1, 5).front();
  sim::TargetImageOptions opt;
  const cv::Mat a = renderer().render_checkerboard(spec, pose, opt).image;
  const cv::Mat b = renderer().render_checkerboard(spec, pose, opt).image;
  opt.seed = 2;
  const cv::Mat c = renderer().render_checkerboard(spec, pose, opt).image;
  CHECK(cv::norm(a, b, cv::NORM_INF) == 0.0);
  CHECK(cv::norm(a, c, cv::NORM_INF) > 0.0);
}

TEST_CASE("a rhombus sheet in the laser plane shows dark blobs at its reference points",
          "[geometry][sim]") {
  const sim::RhombusPatternSpec spec;
  sim::TargetImageOptions opt;
  opt.bit_depth = 16;
  const sim::RenderedTarget t = renderer().render_rhombus_in_laser_plane(spec, -300.0, 10.0, opt);
  if (const char* dir = std::getenv("FLATSIGHT_DUMP_DIR"))
    cv::imwrite(std::string(dir) + "/rhombus.png", t.image);
  REQUIRE(t.image.type() == CV_16UC1);
  REQUIRE(t.reference_px.size() == 52);
  REQUIRE(t.reference_laser.size() == 52);
  CHECK(t.reference_laser[13].z_mm == Approx(10.0 + 50.0 * std::cos(M_PI / 4)));
  for (const cv::Point2d& p : t.reference_px) {
    const int v = t.image.at<std::uint16_t>(cvRound(p.y), cvRound(p.x));
    CHECK(v < 0.2 * 65535);  // black print (0.10) plus noise and blur
  }
  // The reference points' laser-plane coordinates map to their pixels through the model.
  const auto px = renderer().model().laser_plane_to_image(t.reference_laser[20].x_mm,
                                                          t.reference_laser[20].z_mm);
  CHECK(px->col == Approx(t.reference_px[20].x).margin(1e-6));
  CHECK(px->row == Approx(t.reference_px[20].y).margin(1e-6));
}
