#pragma once
/// The strip emulator: camera images of a laser stripe on a moving strip with known flatness
/// defects, the velocimeter, and the ground truth of both.
///
/// Everything is a pure function of (scenario, seed, time): `render_at(t)` gives bit-identical
/// images for the same scenario, seed and t whatever was rendered before, so frames can be
/// rendered at any times (the acquisition service changes the frame rate with the speed) and in
/// any order or thread.
///
/// Frames and units: world frame as in `flatsight/geometry/camera_model.hpp` (mm; x across the
/// roll path, y along the line in the direction of travel, z up, laser line at y = 0); strip
/// coordinates: s in metres from the strip head, u in mm from the strip's left edge. A frame's time
/// is the middle of its exposure; stamps are integer nanoseconds, stamp_ns = round(t * 1e9).
///
/// The camera model (projection with distortion, laser plane) is `geometry::CameraModel`, built by
/// `geometry::make_installation(scenario.installation)`: the stripe row of each column is the exact
/// projection of the intersection of the laser plane with the surface, solved by Newton iterations
/// to 1e-5 px in the column and 1e-7 mm in height.

#include <cstdint>
#include <memory>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "flatsight/geometry/camera_model.hpp"
#include "flatsight/sim/motion.hpp"
#include "flatsight/sim/scenario.hpp"
#include "flatsight/sim/surface.hpp"

namespace flatsight::sim {

/// Ground truth of one frame (at the middle of the exposure).
struct FrameTruth {
  std::int64_t stamp_ns = 0;
  double time_s = 0.0;
  double s_m = 0.0;             ///< strip coordinate at the laser line (world y = 0), m
  double speed_mps = 0.0;       ///< true speed
  double centre_x_mm = 0.0;     ///< world x of the strip centre line
  double flutter_mm = 0.0;      ///< vertical displacement of the whole strip
  bool strip_present = false;   ///< the strip is under the laser line (between head and tail)
  /// World x of the strip's left/right edge and the image column where the stripe crosses each
  /// edge (at the strip's top surface). NaN when the strip is not present.
  double edge_left_x_mm = 0.0, edge_right_x_mm = 0.0;
  double edge_left_col = 0.0, edge_right_col = 0.0;

  /// Per image column (size = image width):
  std::vector<double> row;        ///< sub-pixel row of the stripe centre; NaN if outside the image
  std::vector<double> x_mm;       ///< laser-plane x of that stripe point
  std::vector<double> z_mm;       ///< laser-plane z (height above the roll path) of that point
  std::vector<std::uint8_t> on_strip;  ///< 1 where the stripe lies on the strip, 0 on the roll path
  /// Relative laser light reaching the column (laser degradation x haze attenuation), 0 in a gap.
  std::vector<float> laser_factor;
  /// True if a stripe is visible in column c: row inside the image and laser_factor >= 0.1.
  bool visible(int c) const;

  /// Per fibre (size = strip.fibres; NaN when the strip is not present):
  std::vector<double> fibre_x_mm;  ///< world x where the laser line crosses fibre j
  std::vector<double> fibre_z_mm;  ///< true height of fibre j there, mm above the roll path
};

/// An image and its truth.
struct EmulatedFrame {
  cv::Mat image;   ///< CV_8UC1 (8 bit) or CV_16UC1 (12 and 16 bit), installation image size
  FrameTruth truth;
};

/// Truth of one integration interval [s0_m, s1_m] of the strip.
struct IntervalTruth {
  int index = -1;                ///< interval number (-1 for an arbitrary interval)
  double s0_m = 0.0, s1_m = 0.0; ///< strip coordinates of its ends
  /// Per fibre j: lateral position from the strip centre line (mm; the fibre's x relative to the
  /// centre line, so independent of the lateral drift), true length along the surface (m,
  /// numerical chord sum) and I-units = (length - (s1 - s0)) / (s1 - s0) * 1e5, i.e. relative to
  /// a perfectly flat fibre (a flatness profile relative to its mean differs by a constant).
  std::vector<double> fibre_x_mm;
  std::vector<double> length_m;
  std::vector<double> iunits;
  std::vector<double> target_iunits;  ///< the scenario's closed-form target at each fibre
};

/// The strip emulator. Construction precomputes everything that does not change between frames
/// (roll-path stripe, stray-light map, noise tables, per-column solver start values). All
/// methods are const and thread-safe.
class StripEmulator {
 public:
  /// Throws std::invalid_argument if `scenario.validate()` or the installation fails.
  StripEmulator(const Scenario& scenario, std::uint64_t seed);
  ~StripEmulator();
  StripEmulator(StripEmulator&&) noexcept;
  StripEmulator& operator=(StripEmulator&&) noexcept;
  StripEmulator(const StripEmulator&) = delete;
  StripEmulator& operator=(const StripEmulator&) = delete;

  const Scenario& scenario() const;
  std::uint64_t seed() const;
  /// The true camera model and laser plane (what `calibration.yaml` holds).
  const geometry::CameraModel& camera() const;
  const SurfaceModel& surface() const;
  /// OpenCV type of the images: CV_8UC1 or CV_16UC1.
  int image_type() const;
  /// Largest pixel value: 255, 4095 or 65535.
  int max_value() const;

  /// Renders the frame whose exposure is centred on time_s: image and truth.
  EmulatedFrame render_at(double time_s) const;
  /// The same into caller-owned storage (reused without reallocation when already the right
  /// size and type). Never throws for finite time_s.
  void render_into(double time_s, cv::Mat& image, FrameTruth& truth) const;
  /// Only the truth of the frame at time_s (no image).
  FrameTruth truth_at(double time_s) const;

  /// The velocimeter's latest reading at time_s (measured speed with noise, true speed, valid).
  SpeedReading velocimeter_at(double time_s) const;
  /// True line speed at time_s, m/s.
  double true_speed_mps(double time_s) const;
  /// Strip coordinate (m from the head) of the material at the laser line (world y = 0) at
  /// time_s; negative before the head arrives, above strip.length_m after the tail has passed.
  double s_m(double time_s) const;
  /// True if the strip is under the laser line at time_s.
  bool strip_present_at(double time_s) const;

  /// Number of integration intervals that fit on the strip.
  int interval_count() const;
  /// Strip coordinates [s0, s1] of interval k.
  std::pair<double, double> interval_bounds(int k) const;
  /// Number of intervals whose end has passed the laser line by time_s.
  int intervals_completed_by(double time_s) const;
  /// Truth of interval k (0 <= k < interval_count()); numerical, a few ms per interval.
  IntervalTruth interval_truth(int k) const;
  /// Truth of an arbitrary interval of the strip (s1 > s0).
  IntervalTruth interval_truth(double s0_m, double s1_m) const;

  /// Frame schedule of `flatsight simulate`: the time of the frame after one at time_s
  /// (camera.frame_rate_hz, or the speed-following rate when camera.frames_per_m > 0).
  double next_frame_time_s(double time_s) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flatsight::sim
