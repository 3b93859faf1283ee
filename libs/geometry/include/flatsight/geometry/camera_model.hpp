#pragma once
/// The camera model of a Flatsight installation: a pinhole camera with OpenCV's (Heikkilä-Silvén)
/// lens distortion, its pose in the world, and the laser plane.
///
/// Frames and units (see the team's world conventions):
/// - World frame, millimetres: origin on the roll-path plane (z = 0) at the centre of the roll
///   path, on the laser line; x across the roll path, y along the line in the direction of strip
///   travel, z up.
/// - Camera frame, millimetres: OpenCV's (x to the right of the image = increasing columns, y down
///   the image = increasing rows, z along the optical axis, forward).
/// - Pixels: (col, row), pixel centres at integer coordinates, rows increase downward; the same
///   convention as OpenCV's camera matrix (cx = (width - 1) / 2 for a centred principal point).
/// - Normalized image coordinates: (X_c / Z_c, Y_c / Z_c) of a camera-frame point, undistorted.
/// - Laser-plane coordinates: (x_mm, z_mm), the world x and z of a point of the laser plane.

#include <Eigen/Core>
#include <optional>
#include <string>
#include <utility>

#include <opencv2/core/types.hpp>

namespace flatsight::geometry {

/// A pixel position (col, row), in pixels, pixel centres at integer coordinates.
struct Pixel {
  double col = 0.0;
  double row = 0.0;
};

/// A point of the laser plane: world x (across the roll path) and world z (height above the roll
/// path), both in millimetres.
struct LaserPoint {
  double x_mm = 0.0;
  double z_mm = 0.0;
};

/// Pinhole intrinsics in pixels: focal lengths fx, fy and principal point (cx, cy).
struct Intrinsics {
  double fx = 0.0;  ///< focal length along columns, pixels
  double fy = 0.0;  ///< focal length along rows, pixels
  double cx = 0.0;  ///< principal point column, pixels (pixel centres at integers)
  double cy = 0.0;  ///< principal point row, pixels
};

/// Lens distortion, OpenCV's 5-coefficient model (Heikkilä-Silvén): with r^2 = x^2 + y^2 of the
/// undistorted normalized point (x, y),
///   x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
///   y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y.
/// Dimensionless. Tangential terms p1, p2 are optional (zero by default, as in the paper).
struct Distortion {
  double k1 = 0.0;
  double k2 = 0.0;
  double p1 = 0.0;
  double p2 = 0.0;
  double k3 = 0.0;
};

/// The laser plane in the world frame. It contains the world x direction and is tilted by
/// `angle_deg` from the vertical about the x axis; it meets the roll-path plane z = 0 on the line
/// y = y0_mm. Its points satisfy y = y0_mm + z * tan(angle_deg). Default: the paper's 45 degree
/// triangulation angle through the world origin.
struct LaserPlane {
  double angle_deg = 45.0;  ///< tilt from the vertical, degrees; valid range [1, 80]
  double y0_mm = 0.0;       ///< y of the plane's line on the roll path (z = 0), mm

  /// True if the plane is usable (finite values, angle within [1, 80] degrees). On failure writes
  /// the reason (naming the field) to *error when error is not null.
  bool validate(std::string* error) const;
  /// tan(angle_deg): how far (mm) along y the plane lies per mm of height.
  double tan_angle() const;
  /// The world point of laser-plane coordinates (x_mm, z_mm), millimetres.
  Eigen::Vector3d to_world(LaserPoint p) const;
  /// Unit normal (0, cos a, -sin a); points p of the plane satisfy normal() . p = offset_mm().
  Eigen::Vector3d normal() const;
  /// The plane's offset d (mm) in normal() . p = d.
  double offset_mm() const;
};

/// Rigid transform from the world frame to the camera frame: p_camera = R * p_world + t (mm).
struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< rotation world -> camera, orthonormal
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      ///< translation, mm
};

/// The complete model: image size, intrinsics, distortion, world -> camera pose and laser plane.
/// Immutable after construction; all methods are const and thread-safe.
class CameraModel {
 public:
  /// A model from its parts. Call validate() before use on parameters from outside.
  CameraModel(cv::Size image_size, Intrinsics intrinsics, Distortion distortion, Pose world_to_camera,
              LaserPlane laser_plane);
  /// An empty model (zero image size); validate() fails on it.
  CameraModel() = default;

  /// True if the model is usable: positive image size and focal lengths, finite values,
  /// orthonormal R with det +1, valid laser plane, the camera centre not in the laser plane.
  /// On failure writes the reason (naming the parameter) to *error when error is not null.
  bool validate(std::string* error) const;

  /// Image size in pixels (width = columns, height = rows).
  cv::Size image_size() const { return image_size_; }
  /// Pinhole intrinsics, pixels.
  const Intrinsics& intrinsics() const { return intrinsics_; }
  /// Lens distortion coefficients (dimensionless).
  const Distortion& distortion() const { return distortion_; }
  /// World -> camera pose.
  const Pose& world_to_camera() const { return pose_; }
  /// The laser plane in the world frame.
  const LaserPlane& laser_plane() const { return laser_plane_; }
  /// OpenCV camera matrix [fx 0 cx; 0 fy cy; 0 0 1] (pixels).
  cv::Matx33d camera_matrix() const;
  /// OpenCV distortion vector (k1, k2, p1, p2, k3).
  cv::Matx<double, 1, 5> dist_coeffs() const;
  /// Camera centre in the world frame, mm.
  Eigen::Vector3d camera_centre_world() const;

  /// Projects a world point (mm) to the distorted image (pixels). Returns nullopt if the point is
  /// not in front of the camera (Z_c <= 0). The result may lie outside the image.
  std::optional<Pixel> project(const Eigen::Vector3d& p_world_mm) const;
  /// Projects a camera-frame point (mm) to the distorted image; nullopt if Z_c <= 0.
  std::optional<Pixel> project_camera(const Eigen::Vector3d& p_camera_mm) const;
  /// Applies the distortion model to a normalized point and the camera matrix: normalized -> pixel.
  Pixel distort(const Eigen::Vector2d& normalized) const;

  /// Removes the lens distortion: distorted pixel -> undistorted normalized coordinates
  /// (X_c / Z_c, Y_c / Z_c). Iterative (OpenCV undistortPoints) to a re-projection residual below
  /// 1e-9 px. Returns nullopt if the iteration does not reach 1e-6 px (far outside the image
  /// with strong distortion).
  std::optional<Eigen::Vector2d> undistort(Pixel distorted) const;
  /// Distorted pixel -> ideal (pinhole, undistorted) pixel K * (x_n, y_n, 1). Nullopt as undistort.
  std::optional<Pixel> undistort_pixel(Pixel distorted) const;
  /// The world ray of a distorted pixel: origin = camera centre (mm), direction = unit vector in
  /// the world frame. Nullopt as undistort.
  std::optional<std::pair<Eigen::Vector3d, Eigen::Vector3d>> pixel_ray_world(Pixel distorted) const;

  /// Exact image -> laser-plane mapping by intersecting the pixel's ray with the laser plane.
  /// (col, row) in pixels -> (x_mm, z_mm). Nullopt if undistortion fails, the ray is parallel to
  /// the plane, or the intersection lies behind the camera.
  std::optional<LaserPoint> image_to_laser_plane(double col, double row) const;
  /// Laser plane -> image: projects the plane point (x_mm, z_mm) to the distorted image (pixels).
  /// Nullopt if the point is behind the camera. Used by the emulator to render the stripe.
  std::optional<Pixel> laser_plane_to_image(double x_mm, double z_mm) const;

  /// Homography from laser-plane coordinates (x_mm, z_mm, 1) to homogeneous ideal (undistorted)
  /// pixels: H = K [R e_x | R e_z' | R o + t] with e_z' = (0, tan a, 1) and o = (0, y0, 0).
  Eigen::Matrix3d H_laser_to_undistorted() const;
  /// The inverse: homogeneous ideal (undistorted) pixel -> (x_mm, z_mm, 1) up to scale. Apply to
  /// undistort_pixel() output; equals image_to_laser_plane() up to rounding.
  Eigen::Matrix3d H_undistorted_to_laser() const;

 private:
  cv::Size image_size_{0, 0};
  Intrinsics intrinsics_{};
  Distortion distortion_{};
  Pose pose_{};
  LaserPlane laser_plane_{};
};

/// Parameters of the default installation (the paper's layout): camera centred above the roll
/// path, optical axis straight down (optionally tilted by small angles), laser plane at the
/// triangulation angle through the roll-path line y = 0. Lengths mm, angles degrees.
struct InstallationParams {
  int image_width_px = 1280;        ///< sensor columns
  int image_height_px = 1024;       ///< sensor rows
  double camera_height_mm = 2000.0;  ///< height of the camera centre above the roll path
  double camera_x_mm = 0.0;          ///< camera centre x (0 = centred on the roll path)
  double camera_y_mm = 0.0;          ///< camera centre y (0 = above the roll-path stripe)
  /// Roll-path width to be seen in full, mm; with 2 * margin_mm it spans the image width exactly
  /// at z = 0 (the focal length is derived from it, distortion included).
  double roll_path_width_mm = 2000.0;
  double margin_mm = 100.0;          ///< seen beyond each side of the roll path, mm
  double pixel_aspect = 1.0;         ///< fy / fx
  double principal_offset_col_px = 0.0;  ///< cx - (width - 1) / 2
  double principal_offset_row_px = 0.0;  ///< cy - (height - 1) / 2
  /// Lens distortion (a ~8 mm lens on a 2/3" sensor: moderate barrel distortion).
  Distortion distortion{-0.10, 0.04, 0.0, 0.0, 0.0};
  double tilt_about_x_deg = 0.0;     ///< camera tilt about the world x axis (small), degrees
  double tilt_about_y_deg = 0.0;     ///< camera tilt about the world y axis (small), degrees
  double rotation_about_z_deg = 0.0;  ///< camera rotation about the optical axis, degrees
  LaserPlane laser_plane{};          ///< 45 degrees through y = 0 by default

  /// True if the parameters make a usable installation (positive sizes, height, width; tilts
  /// within +-20 degrees; distortion monotonic over the image). On failure writes the reason,
  /// naming the field, to *error when error is not null.
  bool validate(std::string* error) const;
};

/// Builds the model of an installation. Throws std::invalid_argument with the validate() reason if
/// the parameters are invalid.
CameraModel make_installation(const InstallationParams& params = {});

}  // namespace flatsight::geometry
