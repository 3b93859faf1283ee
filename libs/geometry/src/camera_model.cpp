#include "flatsight/geometry/camera_model.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace flatsight::geometry {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

bool fail(std::string* error, const std::string& why) {
  if (error != nullptr) *error = why;
  return false;
}

bool finite(double v) { return std::isfinite(v); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// LaserPlane

bool LaserPlane::validate(std::string* error) const {
  if (!finite(angle_deg) || angle_deg < 1.0 || angle_deg > 80.0)
    return fail(error, "laser_plane.angle_deg: expected a value in [1, 80] degrees, got " +
                           std::to_string(angle_deg));
  if (!finite(y0_mm)) return fail(error, "laser_plane.y0_mm: expected a finite value");
  return true;
}

Eigen::Vector3d LaserPlane::to_world(LaserPoint p) const {
  return {p.x_mm, y0_mm + p.z_mm * tan_angle(), p.z_mm};
}

Eigen::Vector3d LaserPlane::normal() const {
  const double a = angle_deg * kDegToRad;
  return {0.0, std::cos(a), -std::sin(a)};
}

double LaserPlane::tan_angle() const { return std::tan(angle_deg * kDegToRad); }

double LaserPlane::offset_mm() const { return y0_mm * std::cos(angle_deg * kDegToRad); }

// ---------------------------------------------------------------------------------------------
// CameraModel

CameraModel::CameraModel(cv::Size image_size, Intrinsics intrinsics, Distortion distortion,
                         Pose world_to_camera, LaserPlane laser_plane)
    : image_size_(image_size),
      intrinsics_(intrinsics),
      distortion_(distortion),
      pose_(std::move(world_to_camera)),
      laser_plane_(laser_plane) {}

bool CameraModel::validate(std::string* error) const {
  if (image_size_.width <= 0 || image_size_.height <= 0)
    return fail(error, "image_size: expected positive width and height, got " +
                           std::to_string(image_size_.width) + "x" +
                           std::to_string(image_size_.height));
  const Intrinsics& k = intrinsics_;
  if (!finite(k.fx) || !finite(k.fy) || k.fx <= 0.0 || k.fy <= 0.0)
    return fail(error, "camera_matrix: expected positive finite fx and fy");
  if (!finite(k.cx) || !finite(k.cy)) return fail(error, "camera_matrix: cx, cy not finite");
  const Distortion& d = distortion_;
  for (double v : {d.k1, d.k2, d.p1, d.p2, d.k3})
    if (!finite(v)) return fail(error, "distortion: coefficients must be finite");
  if (!pose_.R.allFinite() || !pose_.t.allFinite())
    return fail(error, "extrinsics: R and t must be finite");
  const double ortho = (pose_.R * pose_.R.transpose() - Eigen::Matrix3d::Identity()).norm();
  if (ortho > 1e-6 || pose_.R.determinant() < 0.0)
    return fail(error, "extrinsics.R: expected a rotation matrix (orthonormal, det +1)");
  if (!laser_plane_.validate(error)) return false;
  const double dist = laser_plane_.normal().dot(camera_centre_world()) - laser_plane_.offset_mm();
  if (std::abs(dist) < 1.0)
    return fail(error, "laser_plane: the camera centre lies in the laser plane (degenerate view)");
  return true;
}

cv::Matx33d CameraModel::camera_matrix() const {
  return {intrinsics_.fx, 0.0, intrinsics_.cx, 0.0, intrinsics_.fy, intrinsics_.cy, 0.0, 0.0, 1.0};
}

cv::Matx<double, 1, 5> CameraModel::dist_coeffs() const {
  return {distortion_.k1, distortion_.k2, distortion_.p1, distortion_.p2, distortion_.k3};
}

Eigen::Vector3d CameraModel::camera_centre_world() const {
  return -pose_.R.transpose() * pose_.t;
}

Pixel CameraModel::distort(const Eigen::Vector2d& normalized) const {
  const double x = normalized.x();
  const double y = normalized.y();
  const Distortion& d = distortion_;
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
  const double xd = x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x);
  const double yd = y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y;
  return {intrinsics_.fx * xd + intrinsics_.cx, intrinsics_.fy * yd + intrinsics_.cy};
}

std::optional<Pixel> CameraModel::project_camera(const Eigen::Vector3d& p_camera_mm) const {
  if (!(p_camera_mm.z() > 0.0)) return std::nullopt;
  return distort({p_camera_mm.x() / p_camera_mm.z(), p_camera_mm.y() / p_camera_mm.z()});
}

std::optional<Pixel> CameraModel::project(const Eigen::Vector3d& p_world_mm) const {
  return project_camera(pose_.R * p_world_mm + pose_.t);
}

std::optional<Eigen::Vector2d> CameraModel::undistort(Pixel distorted) const {
  // OpenCV's fixed-point iteration, run to a residual far below what calibration can resolve so
  // that the look-up table and the exact model agree to rounding.
  const cv::Matx33d K = camera_matrix();
  const cv::Matx<double, 1, 5> D = dist_coeffs();
  cv::Mat src(1, 1, CV_64FC2);
  src.at<cv::Vec2d>(0, 0) = {distorted.col, distorted.row};
  cv::Mat dst;
  cv::undistortPoints(src, dst, K, D, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-10));
  const cv::Vec2d n = dst.at<cv::Vec2d>(0, 0);
  const Eigen::Vector2d result(n[0], n[1]);
  if (!result.allFinite()) return std::nullopt;
  const Pixel back = distort(result);
  if (std::hypot(back.col - distorted.col, back.row - distorted.row) > 1e-6) return std::nullopt;
  return result;
}

std::optional<Pixel> CameraModel::undistort_pixel(Pixel distorted) const {
  const auto n = undistort(distorted);
  if (!n) return std::nullopt;
  return Pixel{intrinsics_.fx * n->x() + intrinsics_.cx, intrinsics_.fy * n->y() + intrinsics_.cy};
}

std::optional<std::pair<Eigen::Vector3d, Eigen::Vector3d>> CameraModel::pixel_ray_world(
    Pixel distorted) const {
  const auto n = undistort(distorted);
  if (!n) return std::nullopt;
  const Eigen::Vector3d dir = (pose_.R.transpose() * Eigen::Vector3d(n->x(), n->y(), 1.0)).normalized();
  return std::make_pair(camera_centre_world(), dir);
}

std::optional<LaserPoint> CameraModel::image_to_laser_plane(double col, double row) const {
  const auto ray = pixel_ray_world({col, row});
  if (!ray) return std::nullopt;
  const auto& [origin, dir] = *ray;
  const Eigen::Vector3d n = laser_plane_.normal();
  const double denom = n.dot(dir);
  if (std::abs(denom) < 1e-12) return std::nullopt;
  const double s = (laser_plane_.offset_mm() - n.dot(origin)) / denom;
  if (!(s > 0.0)) return std::nullopt;
  const Eigen::Vector3d p = origin + s * dir;
  return LaserPoint{p.x(), p.z()};
}

std::optional<Pixel> CameraModel::laser_plane_to_image(double x_mm, double z_mm) const {
  return project(laser_plane_.to_world({x_mm, z_mm}));
}

Eigen::Matrix3d CameraModel::H_laser_to_undistorted() const {
  Eigen::Matrix3d K;
  K << intrinsics_.fx, 0.0, intrinsics_.cx, 0.0, intrinsics_.fy, intrinsics_.cy, 0.0, 0.0, 1.0;
  const Eigen::Vector3d ex(1.0, 0.0, 0.0);
  const Eigen::Vector3d ez(0.0, std::tan(laser_plane_.angle_deg * kDegToRad), 1.0);
  const Eigen::Vector3d origin(0.0, laser_plane_.y0_mm, 0.0);
  Eigen::Matrix3d M;
  M.col(0) = pose_.R * ex;
  M.col(1) = pose_.R * ez;
  M.col(2) = pose_.R * origin + pose_.t;
  return K * M;
}

Eigen::Matrix3d CameraModel::H_undistorted_to_laser() const { return H_laser_to_undistorted().inverse(); }

// ---------------------------------------------------------------------------------------------
// Default installation

bool InstallationParams::validate(std::string* error) const {
  if (image_width_px < 16 || image_height_px < 16)
    return fail(error, "image_width_px/image_height_px: expected at least 16 pixels");
  if (!finite(camera_height_mm) || camera_height_mm <= 100.0)
    return fail(error, "camera_height_mm: expected a value above 100 mm");
  if (!finite(roll_path_width_mm) || roll_path_width_mm <= 0.0)
    return fail(error, "roll_path_width_mm: expected a positive value");
  if (!finite(margin_mm) || margin_mm < 0.0)
    return fail(error, "margin_mm: expected a value >= 0");
  if (!finite(pixel_aspect) || pixel_aspect < 0.5 || pixel_aspect > 2.0)
    return fail(error, "pixel_aspect: expected a value in [0.5, 2]");
  if (!finite(principal_offset_col_px) || std::abs(principal_offset_col_px) > image_width_px / 4.0)
    return fail(error, "principal_offset_col_px: expected |offset| <= width / 4");
  if (!finite(principal_offset_row_px) || std::abs(principal_offset_row_px) > image_height_px / 4.0)
    return fail(error, "principal_offset_row_px: expected |offset| <= height / 4");
  for (double a : {tilt_about_x_deg, tilt_about_y_deg})
    if (!finite(a) || std::abs(a) > 20.0)
      return fail(error, "tilt_about_x_deg/tilt_about_y_deg: expected |tilt| <= 20 degrees");
  if (!finite(rotation_about_z_deg) || std::abs(rotation_about_z_deg) > 20.0)
    return fail(error, "rotation_about_z_deg: expected |rotation| <= 20 degrees");
  if (!finite(camera_x_mm) || !finite(camera_y_mm))
    return fail(error, "camera_x_mm/camera_y_mm: expected finite values");
  if (!laser_plane.validate(error)) return false;
  // The distortion must be monotonic (r_d increasing with r) out to beyond the image corner, or
  // undistortion is ambiguous there.
  const double half_w = roll_path_width_mm / 2.0 + margin_mm;
  const double r_edge = half_w / camera_height_mm;
  const double r_max = 1.6 * r_edge * std::hypot(1.0, double(image_height_px) / image_width_px);
  const Distortion& d = distortion;
  for (int i = 1; i <= 200; ++i) {
    const double r = r_max * i / 200.0;
    const double r2 = r * r;
    const double deriv = 1.0 + 3.0 * d.k1 * r2 + 5.0 * d.k2 * r2 * r2 + 7.0 * d.k3 * r2 * r2 * r2;
    if (!(deriv > 0.05))
      return fail(error, "distortion: radial distortion not monotonic over the field of view");
  }
  return true;
}

CameraModel make_installation(const InstallationParams& p) {
  std::string why;
  if (!p.validate(&why)) throw std::invalid_argument("installation: " + why);
  const int w = p.image_width_px;
  const int h = p.image_height_px;
  const double cx = (w - 1) / 2.0 + p.principal_offset_col_px;
  const double cy = (h - 1) / 2.0 + p.principal_offset_row_px;
  // Focal length such that the world x span [-half_w, half_w] at z = 0, seen from straight
  // above, reaches the outer edges of the edge pixels (distortion included).
  const double half_w = p.roll_path_width_mm / 2.0 + p.margin_mm;
  const double xn = half_w / p.camera_height_mm;
  const double r2 = xn * xn;
  const Distortion& d = p.distortion;
  const double xd = xn * (1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3))) + d.p2 * 3.0 * r2;
  const double fx = (w - 0.5 - cx) / xd;
  const double fy = fx * p.pixel_aspect;

  // Looking straight down: camera x = world x, camera y = -world y (rows increase against the
  // direction of travel, so a higher point on the tilted laser plane appears at a smaller row),
  // camera z = -world z.
  Eigen::Matrix3d R0;
  R0 << 1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0;
  const Eigen::Matrix3d tilt =
      (Eigen::AngleAxisd(p.rotation_about_z_deg * kDegToRad, Eigen::Vector3d::UnitZ()) *
       Eigen::AngleAxisd(p.tilt_about_y_deg * kDegToRad, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(p.tilt_about_x_deg * kDegToRad, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  // The camera's axes in the world are the rows of R; tilting the camera body by `tilt` in the
  // world gives R = R0 * tilt^T.
  Pose pose;
  pose.R = R0 * tilt.transpose();
  const Eigen::Vector3d centre(p.camera_x_mm, p.camera_y_mm, p.camera_height_mm);
  pose.t = -pose.R * centre;
  CameraModel model(cv::Size(w, h), Intrinsics{fx, fy, cx, cy}, d, pose, p.laser_plane);
  if (!model.validate(&why)) throw std::invalid_argument("installation: " + why);
  return model;
}

}  // namespace flatsight::geometry
