#include "flatsight/geometry/calibration_file.hpp"

#include <cmath>
#include <ctime>
#include <filesystem>
#include <numeric>

#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

namespace flatsight::geometry {
namespace {

constexpr const char* kFormat = "flatsight-calibration";
constexpr int kFormatVersion = 1;

[[noreturn]] void fail(const std::string& path, const std::string& key, const std::string& what) {
  throw CalibrationFileError(path + ": key '" + key + "': " + what);
}

cv::FileNode need(const cv::FileNode& parent, const std::string& key, const std::string& path,
                  const std::string& full_key) {
  cv::FileNode n = parent[key];
  if (n.empty() || n.isNone()) fail(path, full_key, "missing");
  return n;
}

double read_real(const cv::FileNode& parent, const std::string& key, const std::string& path,
                 const std::string& prefix = "") {
  const std::string full = prefix + key;
  cv::FileNode n = need(parent, key, path, full);
  if (!n.isReal() && !n.isInt()) fail(path, full, "expected a number");
  const double v = static_cast<double>(n);
  if (!std::isfinite(v)) fail(path, full, "expected a finite number");
  return v;
}

int read_int(const cv::FileNode& parent, const std::string& key, const std::string& path,
             const std::string& prefix = "") {
  const std::string full = prefix + key;
  cv::FileNode n = need(parent, key, path, full);
  if (!n.isInt()) fail(path, full, "expected an integer");
  return static_cast<int>(n);
}

std::string read_string(const cv::FileNode& parent, const std::string& key, const std::string& path) {
  cv::FileNode n = need(parent, key, path, key);
  if (!n.isString()) fail(path, key, "expected a string");
  return static_cast<std::string>(n);
}

cv::Mat read_matrix(const cv::FileNode& parent, const std::string& key, int rows, int cols,
                    const std::string& path) {
  cv::FileNode n = need(parent, key, path, key);
  cv::Mat m;
  try {
    n >> m;
  } catch (const cv::Exception&) {
    fail(path, key, "expected an opencv-matrix");
  }
  if (m.empty()) fail(path, key, "expected an opencv-matrix");
  if (m.total() == static_cast<std::size_t>(rows * cols) && (m.rows == 1 || m.cols == 1) &&
      (rows == 1 || cols == 1))
    m = m.reshape(1, rows);
  if (m.rows != rows || m.cols != cols || m.channels() != 1)
    fail(path, key, "expected a " + std::to_string(rows) + "x" + std::to_string(cols) +
                        " matrix, got " + std::to_string(m.rows) + "x" + std::to_string(m.cols));
  m.convertTo(m, CV_64F);
  if (!cv::checkRange(m)) fail(path, key, "expected finite values");
  return m;
}

std::vector<std::string> read_string_list(const cv::FileNode& parent, const std::string& key,
                                          const std::string& path) {
  std::vector<std::string> out;
  cv::FileNode n = parent[key];
  if (n.empty() || n.isNone()) return out;  // optional
  if (!n.isSeq()) fail(path, key, "expected a list of strings");
  for (const cv::FileNode& item : n) {
    if (!item.isString()) fail(path, key, "expected a list of strings");
    out.push_back(static_cast<std::string>(item));
  }
  return out;
}

void write_stats(cv::FileStorage& fs, const std::string& suffix, const ResidualStats& s) {
  fs << "mean_" + suffix << s.mean << "std_" + suffix << s.std << "max_" + suffix << s.max;
}

ResidualStats read_stats(const cv::FileNode& node, const std::string& suffix, int count,
                         const std::string& path, const std::string& prefix) {
  ResidualStats s;
  s.count = count;
  s.mean = read_real(node, "mean_" + suffix, path, prefix);
  s.std = read_real(node, "std_" + suffix, path, prefix);
  s.max = read_real(node, "max_" + suffix, path, prefix);
  s.rms = std::sqrt(s.mean * s.mean + s.std * s.std);
  return s;
}

}  // namespace

ResidualStats residual_stats(const std::vector<double>& values) {
  ResidualStats s;
  s.count = static_cast<int>(values.size());
  if (values.empty()) return s;
  double sum = 0.0, sum2 = 0.0;
  for (double v : values) {
    sum += v;
    sum2 += v * v;
    s.max = std::max(s.max, v);
  }
  s.mean = sum / values.size();
  s.rms = std::sqrt(sum2 / values.size());
  s.std = std::sqrt(std::max(0.0, sum2 / values.size() - s.mean * s.mean));
  return s;
}

std::string utc_now_iso8601() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void write_calibration(const std::string& path, const CalibrationData& data) {
  std::string why;
  if (!data.model.validate(&why)) throw CalibrationFileError(path + ": invalid model: " + why);
  try {
    cv::FileStorage fs(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    if (!fs.isOpened()) throw CalibrationFileError(path + ": cannot open for writing");
    const CameraModel& m = data.model;
    fs << "format" << kFormat << "format_version" << kFormatVersion;
    fs << "date_utc" << (data.date_utc.empty() ? utc_now_iso8601() : data.date_utc);
    fs << "source" << data.source;
    fs << "image_width" << m.image_size().width << "image_height" << m.image_size().height;
    fs << "camera_matrix" << cv::Mat(m.camera_matrix());
    fs << "distortion_coefficients" << cv::Mat(m.dist_coeffs());
    fs << "has_laser_plane" << (data.has_laser_plane ? 1 : 0);
    cv::Mat R, t, H;
    cv::eigen2cv(m.world_to_camera().R, R);
    cv::eigen2cv(m.world_to_camera().t, t);
    Eigen::Matrix3d He = m.H_undistorted_to_laser();
    He /= He(2, 2);
    cv::eigen2cv(He, H);
    fs << "world_to_camera_R" << R << "world_to_camera_t_mm" << t;
    fs << "laser_plane" << "{" << "angle_deg" << m.laser_plane().angle_deg << "y0_mm"
       << m.laser_plane().y0_mm << "}";
    fs << "H_undistorted_to_laser" << H;
    fs << "intrinsic_residuals" << "{" << "rms_px" << data.intrinsic.rms_px << "views_used"
       << data.intrinsic.views_used << "views_rejected" << data.intrinsic.views_rejected
       << "per_view_rms_px" << "[:";
    for (double v : data.intrinsic.per_view_rms_px) fs << v;
    fs << "]" << "}";
    fs << "laser_plane_residuals" << "{" << "points" << data.laser.points;
    write_stats(fs, "px", data.laser.px);
    write_stats(fs, "mm", data.laser.mm);
    fs << "}";
    fs << "intrinsic_images" << "[";
    for (const auto& s : data.intrinsic_images) fs << s;
    fs << "]" << "laser_plane_images" << "[";
    for (const auto& s : data.laser_plane_images) fs << s;
    fs << "]" << "settings" << "{";
    for (const auto& [k, v] : data.settings) fs << k << v;
    fs << "}";
    fs.release();
  } catch (const cv::Exception& e) {
    throw CalibrationFileError(path + ": cannot write: " + e.what());
  }
}

CalibrationData read_calibration(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw CalibrationFileError(path + ": cannot open (missing or not a regular file)");
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ))
      throw CalibrationFileError(path + ": cannot open (missing or unreadable file)");
  } catch (const cv::Exception&) {
    throw CalibrationFileError(path + ": not a valid YAML/OpenCV FileStorage file");
  }
  const cv::FileNode root = fs.root();
  CalibrationData d;
  try {
    const std::string format = read_string(root, "format", path);
    if (format != kFormat) fail(path, "format", "expected \"" + std::string(kFormat) + "\"");
    const int version = read_int(root, "format_version", path);
    if (version != kFormatVersion)
      fail(path, "format_version", "expected 1, got " + std::to_string(version));
    d.date_utc = read_string(root, "date_utc", path);
    d.source = root["source"].isString() ? static_cast<std::string>(root["source"]) : "";
    const int w = read_int(root, "image_width", path);
    const int h = read_int(root, "image_height", path);
    if (w <= 0) fail(path, "image_width", "expected a positive integer");
    if (h <= 0) fail(path, "image_height", "expected a positive integer");
    const cv::Mat K = read_matrix(root, "camera_matrix", 3, 3, path);
    if (K.at<double>(0, 1) != 0.0 || K.at<double>(1, 0) != 0.0 || K.at<double>(2, 0) != 0.0 ||
        K.at<double>(2, 1) != 0.0 || K.at<double>(2, 2) != 1.0)
      fail(path, "camera_matrix", "expected [fx 0 cx; 0 fy cy; 0 0 1]");
    const cv::Mat D = read_matrix(root, "distortion_coefficients", 1, 5, path);
    d.has_laser_plane = read_int(root, "has_laser_plane", path) != 0;
    const cv::Mat R = read_matrix(root, "world_to_camera_R", 3, 3, path);
    const cv::Mat t = read_matrix(root, "world_to_camera_t_mm", 3, 1, path);
    const cv::FileNode lp = need(root, "laser_plane", path, "laser_plane");
    if (!lp.isMap()) fail(path, "laser_plane", "expected a map {angle_deg, y0_mm}");
    LaserPlane plane;
    plane.angle_deg = read_real(lp, "angle_deg", path, "laser_plane.");
    plane.y0_mm = read_real(lp, "y0_mm", path, "laser_plane.");
    Pose pose;
    cv::cv2eigen(R, pose.R);
    cv::cv2eigen(t, pose.t);
    d.model = CameraModel(cv::Size(w, h),
                          Intrinsics{K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2),
                                     K.at<double>(1, 2)},
                          Distortion{D.at<double>(0, 0), D.at<double>(0, 1), D.at<double>(0, 2),
                                     D.at<double>(0, 3), D.at<double>(0, 4)},
                          pose, plane);
    std::string why;
    if (!d.model.validate(&why)) {
      const auto colon = why.find(':');
      fail(path, why.substr(0, colon), colon == std::string::npos ? why : why.substr(colon + 2));
    }
    if (d.has_laser_plane) {
      // The stored homography must agree with the model it was derived from.
      const cv::Mat H = read_matrix(root, "H_undistorted_to_laser", 3, 3, path);
      Eigen::Matrix3d He;
      cv::cv2eigen(H, He);
      Eigen::Matrix3d Hm = d.model.H_undistorted_to_laser();
      Hm /= Hm(2, 2);
      if (std::abs(He(2, 2)) < 1e-300 || ((He / He(2, 2)) - Hm).norm() > 1e-6 * Hm.norm())
        fail(path, "H_undistorted_to_laser", "does not match camera_matrix, world_to_camera_R/t "
                                             "and laser_plane");
    }
    const cv::FileNode ir = root["intrinsic_residuals"];
    if (ir.isMap()) {
      d.intrinsic.rms_px = read_real(ir, "rms_px", path, "intrinsic_residuals.");
      d.intrinsic.views_used = read_int(ir, "views_used", path, "intrinsic_residuals.");
      d.intrinsic.views_rejected = read_int(ir, "views_rejected", path, "intrinsic_residuals.");
      for (const cv::FileNode& v : ir["per_view_rms_px"]) d.intrinsic.per_view_rms_px.push_back(v);
    }
    const cv::FileNode lr = root["laser_plane_residuals"];
    if (lr.isMap()) {
      d.laser.points = read_int(lr, "points", path, "laser_plane_residuals.");
      d.laser.px = read_stats(lr, "px", d.laser.points, path, "laser_plane_residuals.");
      d.laser.mm = read_stats(lr, "mm", d.laser.points, path, "laser_plane_residuals.");
    }
    d.intrinsic_images = read_string_list(root, "intrinsic_images", path);
    d.laser_plane_images = read_string_list(root, "laser_plane_images", path);
    const cv::FileNode st = root["settings"];
    if (st.isMap())
      for (const cv::FileNode& item : st)
        d.settings[item.name()] = item.isString() ? static_cast<std::string>(item)
                                                  : std::to_string(static_cast<double>(item));
  } catch (const cv::Exception& e) {
    throw CalibrationFileError(path + ": malformed: " + e.what());
  }
  return d;
}

}  // namespace flatsight::geometry
