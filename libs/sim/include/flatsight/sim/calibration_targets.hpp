#pragma once
/// Images of calibration targets rendered through the camera model (the calibration tests' targets and
/// their ground truth):
/// - a printed checkerboard (the paper's 12x17 squares) held in many poses, for the intrinsics;
/// - a sheet of black rhombuses (the paper's 13x4) lying in the laser plane, moved across the
///   field of view, for the laser-plane mapping; and a checkerboard lying in the laser plane.
///
/// Rendering: every pixel's footprint is mapped exactly onto the target plane (undistortion of the
/// pixel centre, the local Jacobian for sub-pixel offsets, then the plane homography); pixels near
/// an edge are supersampled (N x N), the others take one sample. Deterministic: the same camera,
/// target, pose and options give bit-identical images (noise from cv::RNG seeded by the options).
/// Intensities: fractions of full scale (255 for 8 bit, 65535 for 16 bit).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "flatsight/geometry/camera_model.hpp"

namespace flatsight::sim {

/// A printed checkerboard. squares_x x squares_y squares (inner corners (squares_x - 1) x
/// (squares_y - 1)), square side square_mm, a white border margin_mm wide around the squares.
/// The corner square at the board origin is black.
struct CheckerboardSpec {
  int squares_x = 17;        ///< squares along the board's u axis (the paper's 12x17 board)
  int squares_y = 12;        ///< squares along the board's v axis
  double square_mm = 60.0;   ///< side of one square, mm
  double margin_mm = 60.0;   ///< white border around the squares, mm
  /// Inner corners, in OpenCV's pattern-size order (columns, rows).
  cv::Size inner_corners() const { return {squares_x - 1, squares_y - 1}; }
  bool validate(std::string* error) const;
};

/// A sheet of black rhombuses: cols x rows rhombuses on a regular grid; centre spacing pitch_mm
/// in both directions of the sheet; diagonals diag_u_mm (along the rows, world x when lying in
/// the laser plane) and diag_v_mm (up the sheet); white margin around the outermost rhombuses.
struct RhombusPatternSpec {
  int cols = 13;
  int rows = 4;
  double pitch_mm = 50.0;
  double diag_u_mm = 30.0;
  double diag_v_mm = 30.0;
  double margin_mm = 30.0;  ///< white border beyond the outermost rhombus centres + half diagonal
  bool validate(std::string* error) const;
};

/// Pose of a target's plane: p_camera = R * (u, v, 0) + t (mm). The target frame: origin at the
/// first reference point (first inner corner / first rhombus centre), u along the rows, v up.
struct TargetPose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

/// Image formation options.
struct TargetImageOptions {
  int bit_depth = 8;           ///< 8 -> CV_8UC1, 12 or 16 -> CV_16UC1 (12 bit: values <= 4095)
  double white = 0.85;         ///< paper white, fraction of full scale
  double black = 0.10;         ///< printed black
  double background = 0.30;    ///< what lies around the target sheet
  double noise_std = 0.004;    ///< additive Gaussian noise, fraction of full scale (0 = none)
  double blur_sigma_px = 0.6;  ///< Gaussian blur of the optics, pixels (0 = none)
  int supersampling = 16;      ///< N: N x N samples per edge pixel
  std::uint64_t seed = 1;      ///< noise seed
  bool validate(std::string* error) const;
};

/// One rendered target image with its ground truth.
struct RenderedTarget {
  cv::Mat image;                                ///< CV_8UC1 or CV_16UC1, the model's image size
  std::vector<Eigen::Vector3d> reference_target_mm;  ///< reference points (u, v, 0), target frame
  std::vector<cv::Point2d> reference_px;        ///< their exact projections (distorted pixels)
  /// For targets lying in the laser plane: the reference points' laser-plane (x_mm, z_mm).
  std::vector<geometry::LaserPoint> reference_laser;
  TargetPose pose;                              ///< target -> camera
};

/// Renders calibration targets for one camera model. Construction undistorts every pixel centre
/// once (about one second for 1280x1024); rendering then costs tens of milliseconds per image.
class TargetRenderer {
 public:
  /// Requires model.validate().
  explicit TargetRenderer(const geometry::CameraModel& model);

  const geometry::CameraModel& model() const { return model_; }

  /// A checkerboard at `pose`. Reference points: inner corners, u fastest (OpenCV's order for
  /// pattern size spec.inner_corners()), at (i * square_mm, j * square_mm, 0).
  RenderedTarget render_checkerboard(const CheckerboardSpec& spec, const TargetPose& pose,
                                     const TargetImageOptions& options) const;

  /// A rhombus sheet lying in the laser plane, its first (lower-left) rhombus centre at laser-plane
  /// point (x0_mm, z0_mm); u along world x, v up the plane's slope (in-plane distance; height
  /// z = v * cos(angle)). Reference points: rhombus centres, u fastest, bottom row first.
  RenderedTarget render_rhombus_in_laser_plane(const RhombusPatternSpec& spec, double x0_mm,
                                               double z0_mm,
                                               const TargetImageOptions& options) const;

  /// A checkerboard lying in the laser plane, its first inner corner at (x0_mm, z0_mm), u along
  /// world x, v up the slope. Reference points: inner corners as render_checkerboard.
  RenderedTarget render_checkerboard_in_laser_plane(const CheckerboardSpec& spec, double x0_mm,
                                                    double z0_mm,
                                                    const TargetImageOptions& options) const;

  /// The target -> camera pose of a sheet lying in the laser plane with its origin at laser-plane
  /// point (x0_mm, z0_mm), u along world x, v up the slope.
  TargetPose laser_plane_pose(double x0_mm, double z0_mm) const;

 private:
  geometry::CameraModel model_;
  std::vector<cv::Vec2d> normalized_;  ///< undistorted normalized coords of each pixel centre
};

/// `count` deterministic checkerboard poses for intrinsic calibration: the board wholly inside
/// the image, at 0.7-1.0 of the camera's distance to the roll path, tilted up to 35 degrees about
/// varied axes, spread over the image. Throws std::invalid_argument if the board cannot be fitted.
std::vector<TargetPose> checkerboard_poses(const geometry::CameraModel& model,
                                           const CheckerboardSpec& spec, int count,
                                           std::uint64_t seed);

/// Positions x0_mm of the first rhombus column such that `count` placements of the sheet, moved
/// across the field of view, together cover x in [-half_width_mm, half_width_mm].
std::vector<double> rhombus_sheet_positions(const RhombusPatternSpec& spec, double half_width_mm,
                                            int count);

}  // namespace flatsight::sim
