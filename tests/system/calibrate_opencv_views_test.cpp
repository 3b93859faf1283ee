// `flatsight calibrate intrinsic` on checkerboard views that neither the project nor its emulator
// made: OpenCV's own sample views (Debian package opencv-doc, left01..left14, 9x6 inner corners,
// 640x480, read from the package at test time) and the real views in shared/realdata. Each is
// compared with plain OpenCV on the same views, as its tutorial does it: findChessboardCorners with
// its default flags, cornerSubPix 11x11, calibrateCamera with its default model (k1, k2, p1, p2,
// k3).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "flatsight/geometry/intrinsic_calibration.hpp"
#include "process.hpp"

namespace fsys = std::filesystem;
using flatsight::testing::Process;
using nlohmann::json;

namespace {

const fsys::path kSampleDir = "/usr/share/doc/opencv-doc/examples/data";

/// left01.jpg .. left14.jpg (left10 does not exist: 13 views).
std::vector<std::string> sample_views() {
  std::vector<std::string> files;
  for (int i = 1; i <= 14; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "left%02d.jpg", i);
    if (fsys::exists(kSampleDir / name)) files.push_back((kSampleDir / name).string());
  }
  return files;
}

struct PlainOpenCv {
  std::size_t found = 0;
  double rms_px = 0.0;
  cv::Mat K, D;
  std::vector<std::vector<cv::Point2f>> corners;  ///< per file; empty where not found
};

std::vector<cv::Point3f> board_points(cv::Size pattern, float square) {
  std::vector<cv::Point3f> board;
  for (int r = 0; r < pattern.height; ++r)
    for (int c = 0; c < pattern.width; ++c) board.emplace_back(c * square, r * square, 0.0f);
  return board;
}

PlainOpenCv plain_opencv(const std::vector<std::string>& files, cv::Size pattern) {
  PlainOpenCv out;
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  cv::Size size;
  for (const auto& f : files) {
    const cv::Mat grey = cv::imread(f, cv::IMREAD_GRAYSCALE);
    size = grey.size();
    std::vector<cv::Point2f> corners;
    if (cv::findChessboardCorners(grey, pattern, corners)) {
      cv::cornerSubPix(grey, corners, cv::Size(11, 11), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.001));
      obj.push_back(board_points(pattern, 25.0f));
      img.push_back(corners);
    } else {
      corners.clear();
    }
    out.corners.push_back(corners);
  }
  out.found = img.size();
  std::vector<cv::Mat> rv, tv;
  if (out.found >= 3) out.rms_px = cv::calibrateCamera(obj, img, size, out.K, out.D, rv, tv);
  return out;
}

struct Run {
  int exit_code = -1;
  std::string err;
  json result;
};

/// flatsight calibrate intrinsic --json on the files.
Run calibrate(const std::vector<std::string>& files, cv::Size pattern, const std::string& out,
              const std::vector<std::string>& extra = {}) {
  std::vector<std::string> argv{flatsight::testing::bin("flatsight"), "calibrate", "intrinsic",
                                "--cols", std::to_string(pattern.width), "--rows",
                                std::to_string(pattern.height), "--square-mm", "25", "--json",
                                "--out", out};
  argv.insert(argv.end(), extra.begin(), extra.end());
  argv.insert(argv.end(), files.begin(), files.end());
  Process p(argv);
  Run r;
  r.exit_code = p.wait(120.0);
  r.err = p.err();
  if (r.exit_code == 0) r.result = json::parse(p.out());
  return r;
}

std::size_t count_of(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto pos = text.find(what); pos != std::string::npos; pos = text.find(what, pos + 1)) ++n;
  return n;
}

/// RMS distance between the image points and the board projected with the pose that fits them
/// best under the camera (K, D): how well a set of corners fits a flat board seen by that camera.
double pose_rms(const std::vector<cv::Point2f>& image, const std::vector<cv::Point3f>& board,
                const cv::Mat& K, const cv::Mat& D) {
  cv::Mat rvec, tvec;
  cv::solvePnP(board, image, K, D, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE);
  std::vector<cv::Point2f> proj;
  cv::projectPoints(board, rvec, tvec, K, D, proj);
  double s = 0.0;
  for (std::size_t i = 0; i < proj.size(); ++i) s += std::pow(cv::norm(proj[i] - image[i]), 2);
  return std::sqrt(s / static_cast<double>(proj.size()));
}

}  // namespace

TEST_CASE("calibrate intrinsic uses at least 12 of OpenCV's 13 sample views with an RMS no worse "
          "than OpenCV's",
          "[system][calibration]") {
  const auto files = sample_views();
  INFO("OpenCV's sample views are read from " << kSampleDir
                                               << " (Debian package opencv-doc: apt-get install "
                                                  "opencv-doc)");
  REQUIRE(files.size() == 13);
  const cv::Size pattern(9, 6);
  const PlainOpenCv cv_ref = plain_opencv(files, pattern);
  const std::string dir = flatsight::testing::temp_dir("flatsight-calib-samples");
  const Run same_model = calibrate(files, pattern, dir + "/tangential.yaml", {"--tangential"});
  const Run radial = calibrate(files, pattern, dir + "/radial.yaml");
  INFO(same_model.err << radial.err);
  REQUIRE(same_model.exit_code == 0);
  REQUIRE(radial.exit_code == 0);
  const auto& s = same_model.result;
  const auto& r = radial.result;
  WARN("OpenCV's sample views: plain OpenCV " << cv_ref.found << " views, rms " << cv_ref.rms_px
                                              << " px; ours " << s["views_used"] << " views ("
                                              << s["views_soft"] << " soft), rms "
                                              << s["rms_px"].get<double>()
                                              << " px (same model), " << r["rms_px"].get<double>()
                                              << " px (radial only); fx " << s["fx"] << " vs "
                                              << cv_ref.K.at<double>(0, 0));
  CHECK(cv_ref.found == 13);
  CHECK(s["views_used"].get<int>() >= 12);
  CHECK(s["rms_px"].get<double>() <= cv_ref.rms_px);
  CHECK(r["views_used"].get<int>() >= 12);
  CHECK(r["rms_px"].get<double>() <= cv_ref.rms_px);
  // Wherever OpenCV finds the board, ours does.
  for (std::size_t i = 0; i < files.size(); ++i) {
    INFO(files[i] << ": " << s["views"][i].dump());
    if (!cv_ref.corners[i].empty()) CHECK(s["views"][i]["status"] == "used");
  }
  // The same camera: focal lengths within 1 %, principal points within 5 px.
  CHECK(std::abs(s["fx"].get<double>() / cv_ref.K.at<double>(0, 0) - 1.0) < 0.01);
  CHECK(std::abs(s["fy"].get<double>() / cv_ref.K.at<double>(1, 1) - 1.0) < 0.01);
  CHECK(std::abs(s["cx"].get<double>() - cv_ref.K.at<double>(0, 2)) < 5.0);
  CHECK(std::abs(s["cy"].get<double>() - cv_ref.K.at<double>(1, 2)) < 5.0);
  fsys::remove_all(dir);
}

TEST_CASE("corners found on OpenCV's sample views match OpenCV's, or fit the board better where "
          "they differ",
          "[system][calibration]") {
  const auto files = sample_views();
  REQUIRE(files.size() == 13);
  const cv::Size pattern(9, 6);
  const PlainOpenCv cv_ref = plain_opencv(files, pattern);
  REQUIRE(cv_ref.found == 13);
  const auto board = board_points(pattern, 25.0f);
  std::vector<double> diffs;
  std::size_t apart = 0, views_apart = 0;
  double ours_sum = 0.0, theirs_sum = 0.0;
  for (std::size_t i = 0; i < files.size(); ++i) {
    const auto v = flatsight::geometry::detect_chessboard(cv::imread(files[i]), {9, 6, 25.0}, {},
                                                          files[i]);
    INFO(files[i] << ": " << v.reason);
    REQUIRE(v.status == flatsight::geometry::ViewStatus::used);
    REQUIRE(v.image_points.size() == board.size());
    std::size_t apart_here = 0;
    for (const cv::Point2f& p : v.image_points) {
      double d = 1e9;
      for (const cv::Point2f& q : cv_ref.corners[i]) d = std::min<double>(d, cv::norm(p - q));
      diffs.push_back(d);
      if (d > 0.5) ++apart_here;
    }
    apart += apart_here;
    if (apart_here > 0) ++views_apart;
    // Both sets judged by the same yardstick, OpenCV's own calibration: the RMS distance to the
    // flat board seen through that camera in its best-fitting pose.
    const double ours = pose_rms(v.image_points, board, cv_ref.K, cv_ref.D);
    const double theirs = pose_rms(cv_ref.corners[i], board, cv_ref.K, cv_ref.D);
    WARN(fsys::path(files[i]).filename().string()
         << ": found by " << v.detector << ", edge width " << v.edge_width_px << " px on "
         << v.square_px << " px squares (" << v.edge_width_ratio << "); corners > 0.5 px from "
         << "OpenCV's: " << apart_here << "; fit to the board: ours " << ours << " px, OpenCV's "
         << theirs << " px");
    ours_sum += ours;
    theirs_sum += theirs;
    // Never a worse fit than OpenCV's corners by more than their noise.
    CHECK(ours <= theirs + 0.05);
  }
  std::sort(diffs.begin(), diffs.end());
  const double median = diffs[diffs.size() / 2];
  WARN("corners vs OpenCV's: median " << median << " px, 90 % " << diffs[diffs.size() * 9 / 10]
                                      << " px, max " << diffs.back() << " px; " << apart
                                      << " corners in " << views_apart
                                      << " views > 0.5 px apart; mean fit ours "
                                      << ours_sum / files.size() << " px, OpenCV's "
                                      << theirs_sum / files.size() << " px");
  CHECK(median < 0.1);
  CHECK(ours_sum < theirs_sum);
}

TEST_CASE("a board that only OpenCV's quad detector finds is found", "[system][calibration]") {
  // left03 shrunk to 0.23 of its size (squares of about 10 px): the sector detector misses the
  // board in every variant, findChessboardCorners finds it. Whatever happens to the view next
  // (squares that small are blurred relative to their size), the board is found.
  const fsys::path file = kSampleDir / "left03.jpg";
  REQUIRE(fsys::exists(file));
  cv::Mat small;
  cv::resize(cv::imread(file.string(), cv::IMREAD_GRAYSCALE), small, cv::Size(), 0.23, 0.23,
             cv::INTER_AREA);
  std::vector<cv::Point2f> corners;
  REQUIRE_FALSE(cv::findChessboardCornersSB(small, cv::Size(9, 6), corners, 0));
  REQUIRE(cv::findChessboardCorners(small, cv::Size(9, 6), corners));
  const auto v = flatsight::geometry::detect_chessboard(small, {9, 6, 25.0}, {}, "left03_small");
  INFO(v.reason);
  CHECK(v.status != flatsight::geometry::ViewStatus::not_found);
  CHECK(v.detector == "quad");
}

TEST_CASE("OpenCV's sample views blurred with a Gaussian of sigma 3 or 4 px are refused or flagged",
          "[system][calibration]") {
  const auto files = sample_views();
  REQUIRE(files.size() == 13);
  const std::string dir = flatsight::testing::temp_dir("flatsight-calib-blurred");
  std::vector<std::string> sigma3, sigma4;
  for (const auto& f : files) {
    const cv::Mat grey = cv::imread(f, cv::IMREAD_GRAYSCALE);
    const std::string stem = fsys::path(f).stem().string();
    for (double sigma : {3.0, 4.0}) {
      cv::Mat blurred;
      cv::GaussianBlur(grey, blurred, cv::Size(0, 0), sigma);
      const std::string out =
          dir + "/" + stem + (sigma == 3.0 ? "_sigma3.png" : "_sigma4.png");
      REQUIRE(cv::imwrite(out, blurred));
      (sigma == 3.0 ? sigma3 : sigma4).push_back(out);
    }
  }
  const cv::Size pattern(9, 6);

  SECTION("sigma 4 px: every view is refused as blurred") {
    const Run r = calibrate(sigma4, pattern, dir + "/s4.yaml");
    INFO(r.err);
    CHECK(r.exit_code == 1);
    CHECK(count_of(r.err, ": blurred (edge width") == 13);
    CHECK(r.err.find("too few usable views: 0 of 13") != std::string::npos);
  }
  SECTION("sigma 3 px mixed with the sharp views: the sharp ones are used, the blurred ones "
          "refused or flagged as soft") {
    std::vector<std::string> mixed = files;
    mixed.insert(mixed.end(), sigma3.begin(), sigma3.end());
    const Run r = calibrate(mixed, pattern, dir + "/s3.yaml", {"--tangential"});
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const auto& views = r.result["views"];
    REQUIRE(views.size() == 26);
    std::size_t sharp_used = 0, refused = 0, soft = 0;
    for (std::size_t i = 0; i < views.size(); ++i) {
      INFO(views[i].dump());
      const bool used = views[i]["status"] == "used";
      if (i < 13) {
        if (used) ++sharp_used;
        CHECK_FALSE(views[i].contains("warning"));
      } else if (!used) {
        ++refused;
        CHECK(views[i]["status"] == "blurred");
      } else {
        ++soft;
        CHECK(views[i]["warning"].get<std::string>().find("soft") == 0);
      }
    }
    WARN("sharp views and the same blurred (sigma 3 px): " << sharp_used << " sharp used; of the "
                                                           << "blurred " << refused
                                                           << " refused, " << soft
                                                           << " used as soft; rms "
                                                           << r.result["rms_px"] << " px");
    CHECK(sharp_used >= 12);
    CHECK(refused + soft == 13);
    CHECK(refused >= soft);
    CHECK(r.result["views_soft"].get<std::size_t>() == soft);
  }
  fsys::remove_all(dir);
}

TEST_CASE("calibrate intrinsic on the real chessboard views is no worse than plain OpenCV",
          "[system][calibration][realdata]") {
  const char* root = std::getenv("FLATSIGHT_REALDATA_DIR");
  const fsys::path dir = fsys::path(root ? root : "") / "ros2_surface_scanner" / "calibration";
  if (root == nullptr || !fsys::is_directory(dir)) {
    WARN("real chessboard views not available (" << dir << ", FLATSIGHT_REALDATA_DIR): skipped");
    return;
  }
  std::vector<std::string> files;
  for (const auto& e : fsys::directory_iterator(dir))
    if (e.path().extension() == ".png") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  REQUIRE(files.size() >= 10);
  const cv::Size pattern(8, 6);
  const PlainOpenCv cv_ref = plain_opencv(files, pattern);
  const std::string work = flatsight::testing::temp_dir("flatsight-calib-real");
  const Run r = calibrate(files, pattern, work + "/real.yaml", {"--tangential"});
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  WARN("real views: plain OpenCV " << cv_ref.found << " of " << files.size() << " views, rms "
                                   << cv_ref.rms_px << " px; ours " << r.result["views_used"]
                                   << " views (" << r.result["views_soft"] << " soft), rms "
                                   << r.result["rms_px"].get<double>() << " px");
  CHECK(r.result["views_used"].get<std::size_t>() >= cv_ref.found);
  CHECK(r.result["rms_px"].get<double>() <= cv_ref.rms_px);
  fsys::remove_all(work);
}
