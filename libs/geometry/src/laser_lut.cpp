#include "flatsight/geometry/laser_lut.hpp"

#include <cmath>
#include <limits>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

namespace flatsight::geometry {
namespace {
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
}  // namespace

LaserPlaneLut LaserPlaneLut::build(const CameraModel& model) {
  LaserPlaneLut lut;
  lut.width_ = model.image_size().width;
  lut.height_ = model.image_size().height;
  lut.table_.assign(static_cast<std::size_t>(lut.width_) * (lut.height_ + 2), {kNaN, kNaN});

  const Eigen::Matrix3d Rt = model.world_to_camera().R.transpose();
  const Eigen::Vector3d centre = model.camera_centre_world();
  const Eigen::Vector3d n = model.laser_plane().normal();
  const double d = model.laser_plane().offset_mm();
  const double n_dot_c = n.dot(centre);
  const cv::Matx33d K = model.camera_matrix();
  const cv::Matx<double, 1, 5> D = model.dist_coeffs();
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-10);

  // One OpenCV call per table row: the same iteration as CameraModel::undistort, batched. Rows
  // are independent, so they are shared among OpenCV's threads (each row computed exactly as one
  // thread would: the table is the same bits): a restarted extraction is ready sooner.
  cv::parallel_for_(cv::Range(0, lut.height_ + 2), [&](const cv::Range& rows) {
    cv::Mat src(1, lut.width_, CV_64FC2);
    cv::Mat dst;
    for (int i = rows.start; i < rows.end; ++i) {
      const double row = i - 1.0;
      for (int c = 0; c < lut.width_; ++c) src.at<cv::Vec2d>(0, c) = {double(c), row};
      cv::undistortPoints(src, dst, K, D, cv::noArray(), cv::noArray(), crit);
      LaserPointF* out = &lut.table_[static_cast<std::size_t>(i) * lut.width_];
      for (int c = 0; c < lut.width_; ++c) {
        const cv::Vec2d q = dst.at<cv::Vec2d>(0, c);
        const Pixel back = model.distort({q[0], q[1]});
        if (!std::isfinite(q[0]) || std::hypot(back.col - c, back.row - row) > 1e-6) continue;
        const Eigen::Vector3d dir = Rt * Eigen::Vector3d(q[0], q[1], 1.0);
        const double denom = n.dot(dir);
        if (std::abs(denom) < 1e-12) continue;
        const double s = (d - n_dot_c) / denom;
        if (!(s > 0.0)) continue;
        const Eigen::Vector3d p = centre + s * dir;
        out[c] = {static_cast<float>(p.x()), static_cast<float>(p.z())};
      }
    }
  });
  return lut;
}

LaserPointF LaserPlaneLut::interpolate(int col, float row) const {
  // Valid rows [-0.5, height - 0.5] map to table coordinates [0.5, height + 0.5].
  const float t = row + 1.0f;
  if (col < 0 || col >= width_ || !(t >= 0.5f) || !(t <= height_ + 0.5f)) return {kNaN, kNaN};
  int i0 = static_cast<int>(t);
  if (i0 > height_) i0 = height_;
  const float f = t - static_cast<float>(i0);
  const LaserPointF a = table_[static_cast<std::size_t>(i0) * width_ + col];
  const LaserPointF b = table_[static_cast<std::size_t>(i0 + 1) * width_ + col];
  return {a.x_mm + f * (b.x_mm - a.x_mm), a.z_mm + f * (b.z_mm - a.z_mm)};
}

std::optional<LaserPointF> LaserPlaneLut::lookup(int col, double row) const {
  const LaserPointF p = interpolate(col, static_cast<float>(row));
  if (std::isnan(p.x_mm) || std::isnan(p.z_mm)) return std::nullopt;
  return p;
}

std::size_t LaserPlaneLut::map(std::span<const StripePoint> in, std::span<LaserPointF> out) const {
  const std::size_t n = std::min(in.size(), out.size());
  std::size_t mapped = 0;
  for (std::size_t i = 0; i < n; ++i) {
    out[i] = interpolate(in[i].col, in[i].row);
    mapped += std::isnan(out[i].x_mm) ? 0 : 1;
  }
  return mapped;
}

std::size_t LaserPlaneLut::map_profile(std::span<const float> rows, std::span<LaserPointF> out) const {
  const std::size_t n = std::min({rows.size(), out.size(), static_cast<std::size_t>(width_)});
  std::size_t mapped = 0;
  for (std::size_t c = 0; c < n; ++c) {
    out[c] = interpolate(static_cast<int>(c), rows[c]);
    mapped += std::isnan(out[c].x_mm) ? 0 : 1;
  }
  return mapped;
}

}  // namespace flatsight::geometry
