#include "flatsight/acquisition/rate_control.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace flatsight::acquisition {

double frame_rate_for_speed(double speed_mps, double frames_per_m, const RateLimits& limits) {
  assert(limits.min_hz > 0.0 && limits.min_hz <= limits.max_hz);
  if (!std::isfinite(speed_mps) || speed_mps < 0.0 || !std::isfinite(frames_per_m) ||
      frames_per_m <= 0.0) {
    return limits.min_hz;
  }
  return std::clamp(speed_mps * frames_per_m, limits.min_hz, limits.max_hz);
}

bool rate_change_needed(double current_hz, double wanted_hz, double relative_tolerance) {
  if (!(current_hz > 0.0)) return true;
  return std::abs(wanted_hz - current_hz) > relative_tolerance * current_hz;
}

Backoff::Backoff(double initial_s, double max_s, double factor)
    : initial_s_(initial_s), max_s_(std::max(max_s, initial_s)), factor_(std::max(factor, 1.0)),
      current_s_(initial_s) {
  assert(initial_s > 0.0);
}

double Backoff::next_s() {
  const double delay = current_s_;
  current_s_ = std::min(current_s_ * factor_, max_s_);
  ++attempts_;
  return delay;
}

void Backoff::reset() {
  current_s_ = initial_s_;
  attempts_ = 0;
}

}  // namespace flatsight::acquisition
