#include "flatsight/sim/calibration_targets.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace flatsight::sim {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

bool fail(std::string* error, const std::string& why) {
  if (error != nullptr) *error = why;
  return false;
}

/// What a target plane shows at (u, v): a level in [0, 1] and a lower bound of the distance (mm)
/// to the nearest change of level.
struct Sample {
  double level;
  double edge_distance_mm;
};

/// Distance from (u, v) to the outside of the axis-aligned box [u0, u1] x [v0, v1] (>= 0 inside,
/// also a lower bound of the distance to its boundary from outside).
double box_edge_distance(double u, double v, double u0, double u1, double v0, double v1) {
  const double du = std::min(std::abs(u - u0), std::abs(u - u1));
  const double dv = std::min(std::abs(v - v0), std::abs(v - v1));
  const bool inside = u >= u0 && u <= u1 && v >= v0 && v <= v1;
  if (inside) return std::min(du, dv);
  // Outside: distance to the box is at least the larger of the axis gaps.
  const double gu = u < u0 ? u0 - u : (u > u1 ? u - u1 : 0.0);
  const double gv = v < v0 ? v0 - v : (v > v1 ? v - v1 : 0.0);
  return std::max(gu, gv);
}

struct CheckerEval {
  CheckerboardSpec spec;
  TargetImageOptions opt;
  Sample operator()(double u, double v) const {
    const double sq = spec.square_mm;
    const double u0 = -sq, u1 = (spec.squares_x - 1) * sq;
    const double v0 = -sq, v1 = (spec.squares_y - 1) * sq;
    const double m = spec.margin_mm;
    const double sheet_d = box_edge_distance(u, v, u0 - m, u1 + m, v0 - m, v1 + m);
    if (u < u0 - m || u > u1 + m || v < v0 - m || v > v1 + m) return {opt.background, sheet_d};
    const double squares_d = box_edge_distance(u, v, u0, u1, v0, v1);
    if (u < u0 || u > u1 || v < v0 || v > v1) return {opt.white, std::min(sheet_d, squares_d)};
    const double gu = std::abs(u - std::round(u / sq) * sq);
    const double gv = std::abs(v - std::round(v / sq) * sq);
    const long i = static_cast<long>(std::floor(u / sq)) + 1;
    const long j = static_cast<long>(std::floor(v / sq)) + 1;
    const double level = ((i + j) % 2 == 0) ? opt.black : opt.white;
    return {level, std::min({gu, gv, squares_d})};
  }
};

struct RhombusEval {
  RhombusPatternSpec spec;
  TargetImageOptions opt;
  Sample operator()(double u, double v) const {
    const double p = spec.pitch_mm;
    const double a = spec.diag_u_mm / 2.0, b = spec.diag_v_mm / 2.0;
    const double m = spec.margin_mm;
    const double u0 = -a - m, u1 = (spec.cols - 1) * p + a + m;
    const double v0 = -b - m, v1 = (spec.rows - 1) * p + b + m;
    const double sheet_d = box_edge_distance(u, v, u0, u1, v0, v1);
    if (u < u0 || u > u1 || v < v0 || v > v1) return {opt.background, sheet_d};
    const long i = std::clamp(std::lround(u / p), 0L, static_cast<long>(spec.cols - 1));
    const long j = std::clamp(std::lround(v / p), 0L, static_cast<long>(spec.rows - 1));
    const double du = u - i * p, dv = v - j * p;
    const double f = std::abs(du) / a + std::abs(dv) / b - 1.0;
    // Distance to the edge line of this quadrant; a lower bound of the distance to the rhombus.
    double d = std::abs(f) * a * b / std::hypot(a, b);
    // Neighbouring rhombuses are beyond the cell boundary on the sides that have one.
    if ((du > 0 && i < spec.cols - 1) || (du < 0 && i > 0)) d = std::min(d, p / 2.0 - std::abs(du));
    if ((dv > 0 && j < spec.rows - 1) || (dv < 0 && j > 0)) d = std::min(d, p / 2.0 - std::abs(dv));
    d = std::min(d, sheet_d);
    return {f <= 0.0 ? opt.black : opt.white, d};
  }
};

}  // namespace

bool CheckerboardSpec::validate(std::string* error) const {
  if (squares_x < 3 || squares_y < 3) return fail(error, "checkerboard: expected at least 3x3 squares");
  if (!(square_mm > 0.0)) return fail(error, "checkerboard.square_mm: expected > 0");
  if (!(margin_mm >= 0.0)) return fail(error, "checkerboard.margin_mm: expected >= 0");
  return true;
}

bool RhombusPatternSpec::validate(std::string* error) const {
  if (cols < 2 || rows < 2) return fail(error, "rhombus pattern: expected at least 2x2 rhombuses");
  if (!(pitch_mm > 0.0)) return fail(error, "rhombus pattern.pitch_mm: expected > 0");
  if (!(diag_u_mm > 0.0 && diag_u_mm < pitch_mm) || !(diag_v_mm > 0.0 && diag_v_mm < pitch_mm))
    return fail(error, "rhombus pattern: diagonals must be positive and smaller than the pitch");
  if (!(margin_mm >= 0.0)) return fail(error, "rhombus pattern.margin_mm: expected >= 0");
  return true;
}

bool TargetImageOptions::validate(std::string* error) const {
  if (bit_depth != 8 && bit_depth != 12 && bit_depth != 16)
    return fail(error, "bit_depth: expected 8, 12 or 16");
  for (double l : {white, black, background})
    if (!(l >= 0.0 && l <= 1.0)) return fail(error, "levels: expected fractions in [0, 1]");
  if (!(noise_std >= 0.0)) return fail(error, "noise_std: expected >= 0");
  if (!(blur_sigma_px >= 0.0)) return fail(error, "blur_sigma_px: expected >= 0");
  if (supersampling < 1 || supersampling > 64) return fail(error, "supersampling: expected 1..64");
  return true;
}

TargetRenderer::TargetRenderer(const geometry::CameraModel& model) : model_(model) {
  std::string why;
  if (!model_.validate(&why)) throw std::invalid_argument("TargetRenderer: " + why);
  const cv::Size size = model_.image_size();
  cv::Mat src(1, size.width * size.height, CV_64FC2);
  for (int r = 0; r < size.height; ++r)
    for (int c = 0; c < size.width; ++c) src.at<cv::Vec2d>(0, r * size.width + c) = {double(c), double(r)};
  cv::Mat dst;
  cv::undistortPoints(src, dst, model_.camera_matrix(), model_.dist_coeffs(), cv::noArray(),
                      cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-10));
  normalized_.assign(dst.begin<cv::Vec2d>(), dst.end<cv::Vec2d>());
}

namespace {

template <typename Eval>
cv::Mat render_plane(const std::vector<cv::Vec2d>& normalized, cv::Size size, const TargetPose& pose,
                     const Eval& eval, const TargetImageOptions& opt) {
  std::string why;
  if (!opt.validate(&why)) throw std::invalid_argument("TargetImageOptions: " + why);
  Eigen::Matrix3d G;
  G.col(0) = pose.R.col(0);
  G.col(1) = pose.R.col(1);
  G.col(2) = pose.t;
  const Eigen::Matrix3d Ginv = G.inverse();
  const int w = size.width, h = size.height;
  const int N = opt.supersampling;

  auto to_target = [&](double xn, double yn, double& u, double& v) {
    const Eigen::Vector3d q = Ginv * Eigen::Vector3d(xn, yn, 1.0);
    if (!(q.z() > 0.0)) return false;  // the ray meets the plane behind the camera
    u = q.x() / q.z();
    v = q.y() / q.z();
    return true;
  };

  cv::Mat img(h, w, CV_64FC1);
  for (int r = 0; r < h; ++r) {
    double* out = img.ptr<double>(r);
    for (int c = 0; c < w; ++c) {
      const cv::Vec2d n = normalized[static_cast<std::size_t>(r) * w + c];
      // Local Jacobian of the normalized coordinates per pixel (central differences).
      const int cl = std::max(c - 1, 0), cr = std::min(c + 1, w - 1);
      const int ru = std::max(r - 1, 0), rd = std::min(r + 1, h - 1);
      const cv::Vec2d dc = (normalized[static_cast<std::size_t>(r) * w + cr] -
                            normalized[static_cast<std::size_t>(r) * w + cl]) /
                           double(cr - cl);
      const cv::Vec2d dr = (normalized[static_cast<std::size_t>(rd) * w + c] -
                            normalized[static_cast<std::size_t>(ru) * w + c]) /
                           double(rd - ru);
      double u = 0, v = 0, uc = 0, vc = 0, ur = 0, vr = 0;
      if (!to_target(n[0], n[1], u, v) || !to_target(n[0] + dc[0], n[1] + dc[1], uc, vc) ||
          !to_target(n[0] + dr[0], n[1] + dr[1], ur, vr)) {
        out[c] = opt.background;
        continue;
      }
      const double footprint = 0.75 * (std::hypot(uc - u, vc - v) + std::hypot(ur - u, vr - v));
      const Sample centre = eval(u, v);
      if (centre.edge_distance_mm > footprint) {
        out[c] = centre.level;
        continue;
      }
      double sum = 0.0;
      for (int i = 0; i < N; ++i) {
        const double oy = (i + 0.5) / N - 0.5;
        for (int j = 0; j < N; ++j) {
          const double ox = (j + 0.5) / N - 0.5;
          double us = 0, vs = 0;
          if (to_target(n[0] + ox * dc[0] + oy * dr[0], n[1] + ox * dc[1] + oy * dr[1], us, vs))
            sum += eval(us, vs).level;
          else
            sum += opt.background;
        }
      }
      out[c] = sum / (N * N);
    }
  }
  if (opt.blur_sigma_px > 0.0) cv::GaussianBlur(img, img, cv::Size(0, 0), opt.blur_sigma_px);
  if (opt.noise_std > 0.0) {
    cv::Mat noise(h, w, CV_64FC1);
    cv::RNG rng(opt.seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, opt.noise_std);
    img += noise;
  }
  const double full = opt.bit_depth == 8 ? 255.0 : (opt.bit_depth == 12 ? 4095.0 : 65535.0);
  cv::Mat result;
  img.convertTo(result, opt.bit_depth == 8 ? CV_8UC1 : CV_16UC1, full);  // rounds and saturates
  return result;
}

void project_references(const geometry::CameraModel& model, RenderedTarget& t) {
  for (const Eigen::Vector3d& p : t.reference_target_mm) {
    const auto px = model.project_camera(t.pose.R * p + t.pose.t);
    t.reference_px.emplace_back(px ? px->col : std::nan(""), px ? px->row : std::nan(""));
  }
}

}  // namespace

RenderedTarget TargetRenderer::render_checkerboard(const CheckerboardSpec& spec,
                                                   const TargetPose& pose,
                                                   const TargetImageOptions& options) const {
  std::string why;
  if (!spec.validate(&why)) throw std::invalid_argument(why);
  RenderedTarget t;
  t.pose = pose;
  t.image = render_plane(normalized_, model_.image_size(), pose, CheckerEval{spec, options}, options);
  const cv::Size inner = spec.inner_corners();
  for (int j = 0; j < inner.height; ++j)
    for (int i = 0; i < inner.width; ++i)
      t.reference_target_mm.emplace_back(i * spec.square_mm, j * spec.square_mm, 0.0);
  project_references(model_, t);
  return t;
}

TargetPose TargetRenderer::laser_plane_pose(double x0_mm, double z0_mm) const {
  const geometry::LaserPlane& lp = model_.laser_plane();
  const double a = lp.angle_deg * kDegToRad;
  const Eigen::Vector3d eu(1.0, 0.0, 0.0);
  const Eigen::Vector3d ev(0.0, std::sin(a), std::cos(a));
  const Eigen::Vector3d origin = lp.to_world({x0_mm, z0_mm});
  Eigen::Matrix3d M;
  M.col(0) = eu;
  M.col(1) = ev;
  M.col(2) = eu.cross(ev);
  TargetPose pose;
  pose.R = model_.world_to_camera().R * M;
  pose.t = model_.world_to_camera().R * origin + model_.world_to_camera().t;
  return pose;
}

RenderedTarget TargetRenderer::render_rhombus_in_laser_plane(const RhombusPatternSpec& spec,
                                                             double x0_mm, double z0_mm,
                                                             const TargetImageOptions& options) const {
  std::string why;
  if (!spec.validate(&why)) throw std::invalid_argument(why);
  RenderedTarget t;
  t.pose = laser_plane_pose(x0_mm, z0_mm);
  t.image = render_plane(normalized_, model_.image_size(), t.pose, RhombusEval{spec, options}, options);
  const double cos_a = std::cos(model_.laser_plane().angle_deg * kDegToRad);
  for (int j = 0; j < spec.rows; ++j)
    for (int i = 0; i < spec.cols; ++i) {
      t.reference_target_mm.emplace_back(i * spec.pitch_mm, j * spec.pitch_mm, 0.0);
      t.reference_laser.push_back({x0_mm + i * spec.pitch_mm, z0_mm + j * spec.pitch_mm * cos_a});
    }
  project_references(model_, t);
  return t;
}

RenderedTarget TargetRenderer::render_checkerboard_in_laser_plane(
    const CheckerboardSpec& spec, double x0_mm, double z0_mm, const TargetImageOptions& options) const {
  RenderedTarget t = render_checkerboard(spec, laser_plane_pose(x0_mm, z0_mm), options);
  const double cos_a = std::cos(model_.laser_plane().angle_deg * kDegToRad);
  for (const Eigen::Vector3d& p : t.reference_target_mm)
    t.reference_laser.push_back({x0_mm + p.x(), z0_mm + p.y() * cos_a});
  return t;
}

std::vector<TargetPose> checkerboard_poses(const geometry::CameraModel& model,
                                           const CheckerboardSpec& spec, int count,
                                           std::uint64_t seed) {
  std::string why;
  if (!spec.validate(&why)) throw std::invalid_argument(why);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const cv::Size size = model.image_size();
  const double distance = std::abs(model.camera_centre_world().z());
  const double sq = spec.square_mm;
  const Eigen::Vector3d centre_uv((spec.squares_x - 2) * sq / 2.0, (spec.squares_y - 2) * sq / 2.0, 0.0);
  // The outer corners of the squares must stay in the image with a border for detection.
  const std::vector<Eigen::Vector3d> outline{{-sq, -sq, 0.0},
                                             {(spec.squares_x - 1) * sq, -sq, 0.0},
                                             {-sq, (spec.squares_y - 1) * sq, 0.0},
                                             {(spec.squares_x - 1) * sq, (spec.squares_y - 1) * sq, 0.0}};
  const double border = 8.0;
  std::vector<TargetPose> poses;
  for (int attempt = 0; attempt < 20000 && static_cast<int>(poses.size()) < count; ++attempt) {
    const double z = distance * (0.7 + 0.3 * unit(rng));
    const double tilt = 35.0 * kDegToRad * std::sqrt(unit(rng));
    const double axis_angle = 2.0 * std::numbers::pi * unit(rng);
    const double spin = (unit(rng) - 0.5) * 30.0 * kDegToRad;
    const Eigen::Matrix3d R =
        (Eigen::AngleAxisd(tilt, Eigen::Vector3d(std::cos(axis_angle), std::sin(axis_angle), 0.0)) *
         Eigen::AngleAxisd(spin, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
    const auto centre_n =
        model.undistort({size.width * (0.3 + 0.4 * unit(rng)), size.height * (0.3 + 0.4 * unit(rng))});
    if (!centre_n) continue;
    TargetPose pose;
    pose.R = R;
    pose.t = z * Eigen::Vector3d(centre_n->x(), centre_n->y(), 1.0) - R * centre_uv;
    bool inside = true;
    for (const Eigen::Vector3d& p : outline) {
      const auto px = model.project_camera(pose.R * p + pose.t);
      if (!px || px->col < border || px->row < border || px->col > size.width - 1 - border ||
          px->row > size.height - 1 - border)
        inside = false;
    }
    if (inside) poses.push_back(pose);
  }
  if (static_cast<int>(poses.size()) < count)
    throw std::invalid_argument("checkerboard_poses: the board does not fit in the image");
  return poses;
}

std::vector<double> rhombus_sheet_positions(const RhombusPatternSpec& spec, double half_width_mm,
                                            int count) {
  std::vector<double> xs;
  const double span = (spec.cols - 1) * spec.pitch_mm;
  const double first = -half_width_mm;
  const double last = std::max(first, half_width_mm - span);
  for (int k = 0; k < count; ++k)
    xs.push_back(count == 1 ? (first + last) / 2.0 : first + (last - first) * k / (count - 1));
  return xs;
}

}  // namespace flatsight::sim
