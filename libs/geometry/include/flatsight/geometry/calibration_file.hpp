#pragma once
/// The calibration file, `calibration.yaml`: written and read with OpenCV FileStorage (YAML).
///
/// Keys (see docs/calibration.md for an example):
///   format: "flatsight-calibration", format_version: 1, date_utc, source
///   image_width, image_height                          pixels
///   camera_matrix                                      3x3 opencv-matrix, pixels
///   distortion_coefficients                            1x5 opencv-matrix (k1 k2 p1 p2 k3)
///   has_laser_plane                                    0 = intrinsics only
///   world_to_camera_R, world_to_camera_t_mm            3x3 and 3x1 (p_cam = R p_world + t)
///   laser_plane: { angle_deg, y0_mm }
///   H_undistorted_to_laser                             3x3: ideal pixel -> (x_mm, z_mm, 1)
///   intrinsic_residuals: { rms_px, views_used, views_rejected, per_view_rms_px }
///   laser_plane_residuals: { points, mean_px, std_px, max_px, mean_mm, std_mm, max_mm }
///   intrinsic_images: [...], laser_plane_images: [...], settings: { key: "value", ... }

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "flatsight/geometry/camera_model.hpp"

namespace flatsight::geometry {

/// Error reading or writing a calibration file; what() names the file and the key.
class CalibrationFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Mean, standard deviation and maximum of a set of non-negative residuals.
struct ResidualStats {
  int count = 0;
  double mean = 0.0;
  double std = 0.0;
  double max = 0.0;
  double rms = 0.0;
};

/// Computes ResidualStats of the values (population standard deviation).
ResidualStats residual_stats(const std::vector<double>& values);

/// Intrinsic calibration diagnostics.
struct IntrinsicResiduals {
  double rms_px = 0.0;                  ///< OpenCV calibrateCamera RMS re-projection error
  int views_used = 0;
  int views_rejected = 0;
  std::vector<double> per_view_rms_px;  ///< one per used view, in intrinsic_images order
};

/// Laser-plane calibration diagnostics (the paper's Table 1): back-projection error of the
/// reference points, in the image (px) and in the laser plane (mm).
struct LaserPlaneResiduals {
  int points = 0;
  ResidualStats px;
  ResidualStats mm;
};

/// Everything a calibration file holds.
struct CalibrationData {
  /// The camera; when has_laser_plane is false (an intrinsic-only file), its pose and laser plane
  /// are a nominal camera 1 m above the plane looking down, not measured: do not map with them.
  CameraModel model;
  bool has_laser_plane = false;
  IntrinsicResiduals intrinsic;
  LaserPlaneResiduals laser;
  std::vector<std::string> intrinsic_images;    ///< files the intrinsics came from (used views)
  std::vector<std::string> laser_plane_images;  ///< files the laser-plane mapping came from
  std::map<std::string, std::string> settings;  ///< command-line settings that made the file
  std::string date_utc;                         ///< ISO 8601, e.g. 2026-12-14T23:30:00Z
  std::string source;                           ///< what wrote it ("flatsight calibrate ...")
};

/// Current UTC time as ISO 8601 ("YYYY-MM-DDTHH:MM:SSZ").
std::string utc_now_iso8601();

/// Writes the file (overwrites). H_undistorted_to_laser is derived from the model. Throws
/// CalibrationFileError naming the file if it cannot be written or the model is invalid.
void write_calibration(const std::string& path, const CalibrationData& data);

/// Reads and validates a file. Throws CalibrationFileError "<path>: key '<key>': <problem>" for a
/// missing or unreadable file, a missing key, a value of the wrong type or shape, or a model that
/// fails CameraModel::validate().
CalibrationData read_calibration(const std::string& path);

}  // namespace flatsight::geometry
