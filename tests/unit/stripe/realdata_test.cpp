#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "flatsight/stripe/extractor.hpp"

using namespace flatsight::stripe;

namespace {

// The real photos (see ../shared/realdata/README.md); empty path if the directory is absent.
std::string realdata(const char* name) {
  const char* dir = std::getenv("FLATSIGHT_REALDATA_DIR");
  if (!dir) return {};
  const std::filesystem::path p = std::filesystem::path(dir) / "ros2_surface_scanner" / name;
  return std::filesystem::exists(p) ? p.string() : std::string{};
}

// Least-squares line row = a + b*col through the reported points of columns [c0, c1].
struct Line {
  double a = 0, b = 0;
  int n = 0;
  double at(double c) const { return a + b * c; }
};

Line fit_line(const ExtractionResult& r, int c0, int c1) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  Line l;
  for (int c = c0; c <= c1; ++c) {
    if (r.points[c].state != PointState::kMeasured) continue;
    sx += c;
    sy += r.points[c].row;
    sxx += double(c) * c;
    sxy += double(c) * r.points[c].row;
    ++l.n;
  }
  const double den = l.n * sxx - sx * sx;
  l.b = (l.n * sxy - sx * sy) / den;
  l.a = (sy - l.b * sx) / l.n;
  return l;
}

}  // namespace

TEST_CASE("on the real photo the V-shaped stripe is followed, bridged, broken at the crease, without stray points", "[stripe][realdata]") {
  const std::string path = realdata("filtered_charuco_board_laser.png");
  if (path.empty()) {
    WARN("FLATSIGHT_REALDATA_DIR/ros2_surface_scanner absent: real-image test skipped");
    return;
  }
  const cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  REQUIRE(img.cols == 1200);
  // This camera's stripe is about 6 px wide (the defaults suit the emulator's 1.2 px sigma): a
  // centre-of-mass window of 2*4+1 rows, as a site configuration would set it.
  ExtractionParams params;
  params.peak_half_window_px = 4;
  const ExtractionResult r = extract_stripe(img, params);
  REQUIRE(r.status == ExtractionStatus::kOk);
  // The two arms of the V: the board's two planes are flat, so each arm is a straight line in the
  // image up to lens distortion (a few tenths of a pixel over the arm).
  const Line left = fit_line(r, 100, 500), right = fit_line(r, 700, 1100);
  REQUIRE(left.n > 200);
  REQUIRE(right.n > 200);
  CHECK(left.b > 0.2);    // going down towards the crease ...
  CHECK(right.b < -0.2);  // ... and up again
  const double crease = (right.a - left.a) / (left.b - right.b);
  CHECK(crease > 560);
  CHECK(crease < 660);
  int reported = 0, stray = 0, in_break = 0, pieces = 0;
  for (int c = 0; c < r.width; ++c) {
    if (r.points[c].state == PointState::kNone) continue;
    ++reported;
    if (c == 0 || r.points[c - 1].state == PointState::kNone) ++pieces;
    const double d = std::min(std::abs(r.points[c].row - left.at(c)), std::abs(r.points[c].row - right.at(c)));
    // 4 px: the stripe is ~6 px wide and splits in two thin lines over the black squares.
    if (d > 4.0) ++stray;
    if (std::abs(c - crease) < 25) ++in_break;
  }
  CHECK(stray == 0);
  // The faint stripe at the crease is not bridged with a made-up curve.
  CHECK(in_break < 25);
  // Followed across black and white squares: the V spans columns ~15..1199; all but the crease.
  CHECK(reported > 1000);
  // Every gap over the black squares bridged: one piece per arm, the only break at the crease.
  CHECK(pieces == 2);
}

TEST_CASE("on the real photo without laser at most 1 % of the columns are reported", "[stripe][realdata]") {
  const std::string path = realdata("filtered_charuco_board.png");
  if (path.empty()) {
    WARN("FLATSIGHT_REALDATA_DIR/ros2_surface_scanner absent: real-image test skipped");
    return;
  }
  const cv::Mat img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  REQUIRE_FALSE(img.empty());
  const ExtractionResult r = extract_stripe(img);
  CHECK(r.columns_reported() <= img.cols / 100);
}
