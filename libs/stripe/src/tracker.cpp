#include "flatsight/stripe/tracker.hpp"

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
  return true;
}

EdgeTracker::EdgeTracker(EdgeTrackerParams params) : params_(params) {}

void EdgeTracker::reset() {
  state_ = TrackedEdges{};
  start_centre_ = 0.0;
  outliers_ = 0;
}

const TrackedEdges& EdgeTracker::update(double left, double right, bool valid) {
  state_.measured = false;
  if (!valid || !std::isfinite(left) || !std::isfinite(right) || right <= left) {
    if (++state_.missing_frames > params_.max_missing_frames) state_.valid = false;
    return state_;
  }
  if (!state_.valid) {
    state_.valid = true;
    state_.left = left;
    state_.right = right;
    start_centre_ = 0.5 * (left + right);
    outliers_ = 0;
  } else {
    const bool jump = std::abs(left - state_.left) > params_.max_step ||
                      std::abs(right - state_.right) > params_.max_step;
    if (jump && ++outliers_ < params_.outlier_frames) {
      ++state_.missing_frames;
      if (state_.missing_frames > params_.max_missing_frames) state_.valid = false;
      return state_;
    }
    const double a = jump ? 1.0 : params_.smoothing;
    state_.left += a * (left - state_.left);
    state_.right += a * (right - state_.right);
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
