// Lateral tracking of the strip edges across frames.
#pragma once

#include <deque>
#include <string>
#include <vector>

#include "flatsight/stripe/result.hpp"

namespace flatsight::stripe {

/// Parameters of EdgeTracker. Units are those of the edges given to update() (image columns, or
/// millimetres across the roll path after calibration).
struct EdgeTrackerParams {
  /// Weight of the new measurement in the exponential smoothing of each edge, in (0, 1]
  /// (1 = no smoothing).
  double smoothing = 0.5;
  /// A measured edge farther than this from the tracked one is an outlier (a frame where the
  /// stripe end was lost) and is ignored, unless it persists for `outlier_frames` frames in a row
  /// (then the strip really moved, and the tracker jumps to it).
  double max_step = 40.0;
  int outlier_frames = 3;
  /// After this many frames in a row without edges the track is lost (valid = false) and the next
  /// measurement starts a new one.
  int max_missing_frames = 10;
  /// The strip's width is constant along a strip. The tracked width is a high quantile of the
  /// widths measured over the last `width_frames` frames (stripe ends are mostly lost inside the
  /// strip: its edge at roll level in a wave trough, a laser gap at the edge). A frame whose
  /// width differs from it by more than `width_tolerance` lost an end: only the edge that agrees
  /// with its track within `width_tolerance` is used, the other is placed at the tracked width.
  /// While the track is younger than `width_frames`, two frames in a row that contain it and are
  /// wider by more than `width_tolerance` start it again (a strip's head seen growing).
  double width_tolerance = 10.0;
  int width_frames = 41;
  double width_quantile = 0.7;  ///< in [0.5, 1]
  /// A head has appeared once this many frames in a row were as wide as the track (within
  /// `width_tolerance`): from then on a wider frame is false points beyond an edge (a spot on the
  /// roll path taken for product), never the strip still appearing, however young the track.
  /// (A strip's head seen growing is never that steady: a demo run restarted a 34-frame track at
  /// 1842 mm from three frames with a spot 344 mm beyond the left edge.) >= 1.
  int settle_frames = 10;
  /// Checks the fields; names the first bad one in `error`.
  [[nodiscard]] bool validate(std::string* error = nullptr) const;
};

/// The tracked strip, in the units of the input edges.
struct TrackedEdges {
  bool valid = false;          ///< a track exists (false before the first strip, and when lost)
  bool measured = false;       ///< this frame's edges were measured and accepted
  int edges_used = 0;          ///< 2: both edges; 1: one edge, the other from the width; 0: none
  double left = 0.0;           ///< smoothed left edge (smaller x)
  double right = 0.0;          ///< smoothed right edge
  double centre = 0.0;         ///< (left + right) / 2
  double width = 0.0;          ///< right - left
  double lateral_shift = 0.0;  ///< centre minus the centre when the track started
  int missing_frames = 0;      ///< consecutive frames without accepted edges
};

/// Follows the two edges of the strip from frame to frame, so that the fibres stay attached to
/// the strip when it moves sideways (fibre i of N lies at left + (i + 0.5) * width / N). The
/// width is tracked apart from the centre: a stripe end can only be lost inside the strip, so
/// frames narrower than the track use the one edge that agrees with it. Small and stateful: one
/// instance per camera stream.
class EdgeTracker {
 public:
  explicit EdgeTracker(EdgeTrackerParams params = {});
  /// Feeds one frame's edges (`valid` false when the frame had no strip). Returns the track.
  const TrackedEdges& update(double left, double right, bool valid);
  /// Feeds one extraction result (edges = surface_first_column / surface_last_column, in columns).
  const TrackedEdges& update(const ExtractionResult& result);
  [[nodiscard]] const TrackedEdges& edges() const { return state_; }
  /// Forgets the track (new strip).
  void reset();
  /// Centres of `n` equal fibres between the tracked edges, from the left edge (empty if no track).
  [[nodiscard]] std::vector<double> fibre_positions(int n) const;

 private:
  EdgeTrackerParams params_;
  TrackedEdges state_;
  double start_centre_ = 0.0;
  double tracked_width_ = 0.0;      // smoothed quantile of the recent widths
  std::deque<double> widths_;       // the last width_frames measured widths
  std::vector<double> sorted_;      // scratch for the quantile
  int outliers_ = 0;
  int growing_ = 0;                 // consecutive young-track frames wider than it (see update)
  int steady_ = 0;                  // consecutive frames as wide as the track, up to settle_frames
};

}  // namespace flatsight::stripe
