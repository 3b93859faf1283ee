#pragma once
/// Laser-plane calibration (the paper's extrinsic step, §4.3): a flat pattern lying in the laser
/// plane is imaged at several positions across the field of view; its reference points, whose
/// laser-plane coordinates are known, give the pose of the laser plane relative to the (already
/// intrinsically calibrated) camera, and from it the image -> laser-plane mapping.
///
/// Patterns:
/// - rhombus: cols x rows black rhombuses (the paper's 13x4); reference points = centroids. The
///   image centroid of a tilted, distorted rhombus is not the image of its centre; the offset is
///   computed from the current estimate of the pose and removed (iterated), so the reference
///   points are unbiased.
/// - chessboard: cols x rows inner corners; reference points = corners.
///
/// Placement convention: the sheet lies in the laser plane with its rows along the laser line
/// (world x, image columns). Its first reference point (lowest row of the pattern, leftmost =
/// smallest x) of view k sits at laser-plane point (x_mm[k], z_mm); reference point (i, j)
/// (i along the row, j up the sheet) is at x = x_mm[k] + i * pitch_mm and at the in-plane distance
/// j * pitch_mm further up the slope, i.e. height z = z_mm + j * pitch_mm * cos(angle).

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/geometry/camera_model.hpp"

namespace flatsight::geometry {

/// Kind of pattern lying in the laser plane.
enum class PlanePatternKind { rhombus, chessboard };

/// The pattern lying in the laser plane.
struct PlanePatternSpec {
  PlanePatternKind kind = PlanePatternKind::rhombus;
  int cols = 13;             ///< reference points along the laser line (rhombuses / inner corners)
  int rows = 4;              ///< reference points up the sheet
  double pitch_mm = 50.0;    ///< spacing of reference points (rhombus centres / square side), mm
  /// Rhombus diagonals along the row and up the sheet, mm (for the centroid-offset correction).
  double diag_u_mm = 30.0;
  double diag_v_mm = 30.0;
  /// True if the counts and sizes are usable; else writes the reason naming the field.
  bool validate(std::string* error) const;
};

/// One image of the pattern after detection: reference points in canonical order (along the row
/// fastest, bottom row first; i.e. pattern index j * cols + i).
struct PlaneView {
  std::string name;
  bool found = false;
  std::string reason;                     ///< why not found
  cv::Size image_size{0, 0};
  std::vector<cv::Point2d> image_points;  ///< measured (centroids / corners), distorted pixels
  std::vector<int> indices;               ///< pattern index j * cols + i of each image point
};

/// Finds the pattern in one image (8/16-bit, grey or colour). Never throws for image content.
PlaneView detect_plane_pattern(const cv::Mat& image, const PlanePatternSpec& pattern,
                               const std::string& name);

/// Placement of the views and iteration settings.
struct LaserPlaneOptions {
  double angle_deg = 45.0;        ///< laser plane tilt from the vertical (triangulation angle)
  std::vector<double> x_mm;       ///< x of the first reference point, one per view (same order)
  double z_mm = 0.0;              ///< height of the first (lowest) row of reference points, mm
  int centroid_iterations = 3;    ///< rhombus centroid-offset correction passes (0 = none)
  bool validate(std::string* error) const;
};

/// Per-reference-point residual.
struct PlanePointResidual {
  int view = 0;       ///< index into the views
  int index = 0;      ///< pattern index j * cols + i
  double px = 0.0;    ///< |measured - projected reference|, pixels
  double mm = 0.0;    ///< |back-projected measurement - reference| in the laser plane (3-D), mm
};

/// Result of calibrate_laser_plane.
struct LaserPlaneResult {
  bool ok = false;
  std::string error;                 ///< when !ok: one line naming the view concerned
  CameraModel model;                 ///< intrinsics as given, fitted pose, laser plane
  LaserPlaneResiduals residuals;     ///< the paper's Table 1: px and mm, mean/std/max
  std::vector<PlanePointResidual> points;
  std::vector<int> used;             ///< views used (found)
};

/// Estimates the camera pose relative to the laser plane from the views (OpenCV solvePnP on all
/// reference points of all found views together, Levenberg-Marquardt refined), with `camera`'s
/// intrinsics and distortion fixed. The world frame follows from the placement convention: x
/// along the laser line, z up, the plane through y = 0 at z = 0 tilted by options.angle_deg.
/// Errors (returned): no found view, fewer than 2 found views of a pattern that spans one row,
/// options.x_mm not one per view, views whose size differs from the camera's, a failed fit.
LaserPlaneResult calibrate_laser_plane(const CameraModel& camera,
                                       const std::vector<PlaneView>& views,
                                       const PlanePatternSpec& pattern,
                                       const LaserPlaneOptions& options);

}  // namespace flatsight::geometry
