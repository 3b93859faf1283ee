#pragma once
/// Frame rate from strip speed, and the retry delays of a camera that went away. Pure functions
/// and a small value type: no clock, no threads.

namespace flatsight::acquisition {

/// The frame-rate range a camera accepts, Hz (min_hz <= max_hz, both > 0).
struct RateLimits {
  double min_hz = 1.0;
  double max_hz = 250.0;
};

/// The frame rate that gives `frames_per_m` frames (profiles) per metre of strip at `speed_mps`:
/// speed_mps * frames_per_m, clamped to [limits.min_hz, limits.max_hz]. A speed that is not finite
/// or is negative (strip standing, reversing, or unknown) gives limits.min_hz. Hz.
double frame_rate_for_speed(double speed_mps, double frames_per_m, const RateLimits& limits);

/// True if `wanted_hz` differs from `current_hz` by more than `relative_tolerance` of
/// `current_hz`, or nothing has been set yet (current_hz <= 0). Keeps the service from
/// re-programming the camera for every speed sample's noise.
bool rate_change_needed(double current_hz, double wanted_hz, double relative_tolerance);

/// Exponential backoff between reconnection attempts: initial_s, then doubling, at most max_s.
class Backoff {
 public:
  /// `initial_s` > 0, `max_s` >= initial_s, `factor` >= 1.
  Backoff(double initial_s, double max_s, double factor = 2.0);
  /// The delay before the next attempt, seconds; each call grows the following one.
  double next_s();
  /// Back to initial_s (after a successful connection).
  void reset();
  /// Attempts since the last reset().
  int attempts() const { return attempts_; }

 private:
  double initial_s_;
  double max_s_;
  double factor_;
  double current_s_;
  int attempts_ = 0;
};

}  // namespace flatsight::acquisition
