#pragma once
/// Run-time image -> laser-plane mapping through a look-up table (the paper's §4.3 "lookup table
/// computed during camera calibration").
///
/// The table holds, for every image column and every integer row from -1 to height (pixel centres
/// at integers), the exact (x_mm, z_mm) of CameraModel::image_to_laser_plane. A stripe point
/// (column, sub-pixel row) is mapped by linear interpolation between the two table rows around it.
/// Layout is row-major (one table row holds all columns), so a near-horizontal stripe walks memory
/// almost sequentially. Against the full model the interpolation error is below 0.005 mm for the
/// default installation (the mapping is smooth at the 1-pixel scale); see the unit test.

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "flatsight/geometry/camera_model.hpp"

namespace flatsight::geometry {

/// One stripe point: integer image column, sub-pixel row (pixels, centres at integers).
struct StripePoint {
  int col = 0;
  float row = 0.0f;
};

/// A laser-plane point in single precision (mm); NaN marks "no mapping".
struct LaserPointF {
  float x_mm = 0.0f;
  float z_mm = 0.0f;
};

/// Look-up table of the image -> laser-plane mapping of one camera model.
class LaserPlaneLut {
 public:
  LaserPlaneLut() = default;

  /// Builds the table from the exact model (about 1.3 million ray/plane intersections for
  /// 1280x1024: ~0.45 s on one core of the 2-core test machine), its rows shared among OpenCV's
  /// threads (the same table whatever their number). Entries where the model has no mapping (the
  /// ray misses the plane, or undistortion fails) hold NaN. Requires model.validate().
  static LaserPlaneLut build(const CameraModel& model);

  /// Image width and height the table covers, pixels.
  int width() const { return width_; }
  int height() const { return height_; }
  bool empty() const { return table_.empty(); }

  /// Maps (col, row): col in [0, width), row in [-0.5, height - 0.5] (the image including the
  /// outer half pixel). Nullopt outside that range or where the table holds NaN.
  std::optional<LaserPointF> lookup(int col, double row) const;

  /// Maps a batch of stripe points; out.size() must equal in.size(). Points out of range get NaN.
  /// Returns the number of points mapped (non-NaN). No allocation; this is the run-time path.
  std::size_t map(std::span<const StripePoint> in, std::span<LaserPointF> out) const;

  /// Maps a stripe profile given as one sub-pixel row per column (rows[c] for column c; NaN for
  /// "no stripe in this column"); rows.size() must be <= width() and out.size() == rows.size().
  /// Returns the number of columns mapped.
  std::size_t map_profile(std::span<const float> rows, std::span<LaserPointF> out) const;

 private:
  int width_ = 0;
  int height_ = 0;
  /// (height + 2) table rows (image rows -1 .. height) of width entries, row-major.
  std::vector<LaserPointF> table_;

  LaserPointF interpolate(int col, float row) const;
};

}  // namespace flatsight::geometry
