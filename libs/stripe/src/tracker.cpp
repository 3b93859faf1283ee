#include "flatsight/stripe/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace flatsight::stripe {

bool EdgeTrackerParams::validate(std::string* error) const {
  auto fail = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  if (!(smoothing > 0.0 && smoothing <= 1.0)) return fail("smoothing: expected a number in (0, 1]");
  if (!(max_step > 0.0) || !std::isfinite(max_step)) return fail("max_step: expected a positive number");
  if (outlier_frames < 1) return fail("outlier_frames: expected an integer >= 1");
  if (max_missing_frames < 0) return fail("max_missing_frames: expected an integer >= 0");
  if (!(width_tolerance > 0.0) || !std::isfinite(width_tolerance))
    return fail("width_tolerance: expected a positive number");
  if (width_frames < 1) return fail("width_frames: expected an integer >= 1");
  if (!(width_quantile >= 0.5 && width_quantile <= 1.0))
    return fail("width_quantile: expected a number in [0.5, 1]");
  if (settle_frames < 1) return fail("settle_frames: expected an integer >= 1");
  return true;
}

EdgeTracker::EdgeTracker(EdgeTrackerParams params) : params_(params) {}

void EdgeTracker::reset() {
  state_ = TrackedEdges{};
  start_centre_ = 0.0;
  tracked_width_ = 0.0;
  widths_.clear();
  outliers_ = 0;
  growing_ = 0;
  steady_ = 0;
}

const TrackedEdges& EdgeTracker::update(double left, double right, bool valid) {
  state_.measured = false;
  state_.edges_used = 0;
  if (!valid || !std::isfinite(left) || !std::isfinite(right) || right <= left) {
    if (++state_.missing_frames > params_.max_missing_frames) state_.valid = false;
    return state_;
  }
  const double width = right - left;
  // A strip appears progressively under an oblique laser (its crests are lit only once the head
  // is past them): while the track is younger than `width_frames`, frames that contain it and are
  // wider than it by more than the tolerance, two in a row, are the strip still appearing, and the
  // track starts again from the second. (One stray point beyond an edge is one frame.)
  const double tol = params_.width_tolerance;
  // Once the head has settled (settle_frames frames in a row as wide as the track), never.
  const bool growing = state_.valid && static_cast<int>(widths_.size()) < params_.width_frames &&
                       steady_ < params_.settle_frames && width > tracked_width_ + tol &&
                       left <= state_.left + tol && right >= state_.right - tol;
  growing_ = growing ? growing_ + 1 : 0;
  if (growing_ >= 2) {
    state_.valid = false;
    growing_ = 0;
  }
  if (!state_.valid) widths_.clear();
  widths_.push_back(width);
  while (static_cast<int>(widths_.size()) > params_.width_frames) widths_.pop_front();
  sorted_.assign(widths_.begin(), widths_.end());
  const auto k = static_cast<std::ptrdiff_t>(
      std::lround(params_.width_quantile * static_cast<double>(sorted_.size() - 1)));
  std::nth_element(sorted_.begin(), sorted_.begin() + k, sorted_.end());
  const double quantile_width = sorted_[static_cast<std::size_t>(k)];
  if (!state_.valid) {
    state_.valid = true;
    state_.left = left;
    state_.right = right;
    tracked_width_ = width;
    start_centre_ = 0.5 * (left + right);
    outliers_ = 0;
    steady_ = 0;
    state_.edges_used = 2;
  } else {
    tracked_width_ += params_.smoothing * (quantile_width - tracked_width_);
    // Both edges when the frame is as wide as the track; else the edge nearer its track.
    const bool both = std::abs(width - tracked_width_) <= params_.width_tolerance;
    if (steady_ < params_.settle_frames) steady_ = both ? steady_ + 1 : 0;
    const double dl = left - state_.left;
    const double dr = right - state_.right;
    const bool use_left = std::abs(dl) <= std::abs(dr);
    const double step = both ? std::abs(0.5 * (dl + dr)) : std::abs(use_left ? dl : dr);
    const double limit = both ? params_.max_step : std::min(params_.max_step, params_.width_tolerance);
    const bool jump = step > limit;
    if (jump && ++outliers_ < params_.outlier_frames) {
      ++state_.missing_frames;
      if (state_.missing_frames > params_.max_missing_frames) state_.valid = false;
      return state_;
    }
    const double a = jump ? 1.0 : params_.smoothing;
    if (both) {
      const double centre = 0.5 * (state_.left + state_.right) + a * 0.5 * (dl + dr);
      state_.left = centre - 0.5 * tracked_width_;
      state_.right = centre + 0.5 * tracked_width_;
      state_.edges_used = 2;
    } else if (use_left) {
      state_.left += a * dl;
      state_.right = state_.left + tracked_width_;
      state_.edges_used = 1;
    } else {
      state_.right += a * dr;
      state_.left = state_.right - tracked_width_;
      state_.edges_used = 1;
    }
    outliers_ = 0;
  }
  state_.measured = true;
  state_.missing_frames = 0;
  state_.centre = 0.5 * (state_.left + state_.right);
  state_.width = state_.right - state_.left;
  state_.lateral_shift = state_.centre - start_centre_;
  return state_;
}

const TrackedEdges& EdgeTracker::update(const ExtractionResult& result) {
  const bool ok = result.ok() && result.surface_first_column >= 0 &&
                  result.surface_last_column > result.surface_first_column;
  return update(result.surface_first_column, result.surface_last_column, ok);
}

std::vector<double> EdgeTracker::fibre_positions(int n) const {
  std::vector<double> x;
  if (!state_.valid || n <= 0) return x;
  x.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) x[i] = state_.left + (i + 0.5) * state_.width / n;
  return x;
}

}  // namespace flatsight::stripe
