#pragma once
/// Motion of the emulated strip: line speed profile, distance run, lateral drift, vertical
/// flutter, and the velocimeter that measures the speed.
///
/// Time t in seconds from the start of the scenario (t = 0); positions along the line in metres.

#include <cstdint>

#include "flatsight/sim/scenario.hpp"

namespace flatsight::sim {

/// The true line speed: accelerate, hold, decelerate, then constant; with a sinusoidal ripple.
/// Distance is integrated in closed form (exact at any t).
class SpeedProfile {
 public:
  explicit SpeedProfile(const SpeedSettings& settings);
  /// True speed at t, m/s (never negative). t < 0 is treated as t = 0.
  double speed_mps(double t_s) const;
  /// Distance run by the line from t = 0 to t, metres.
  double distance_m(double t_s) const;
  /// Ends of the phases: end of acceleration, end of hold, end of deceleration (seconds).
  double accel_end_s() const { return t1_; }
  double hold_end_s() const { return t2_; }
  double decel_end_s() const { return t3_; }

 private:
  double base_speed(double t) const;
  double base_distance(double t) const;
  double ripple_distance(double t) const;

  SpeedSettings p_;
  double t1_ = 0.0, t2_ = 0.0, t3_ = 0.0;
  double a1_ = 0.0, a3_ = 0.0;  // signed accelerations of phases 1 and 3
};

/// Rigid motions of the whole strip (both are pure functions of t).
class StripMotion {
 public:
  StripMotion(const StripSettings& strip, std::uint64_t seed);
  /// World x of the strip's centre line at t, mm.
  double centre_x_mm(double t_s) const;
  /// Vertical displacement of the whole strip at t (flutter), mm.
  double flutter_mm(double t_s) const;

 private:
  StripSettings s_;
  double drift_phase_ = 0.0;
  double flutter_phase1_ = 0.0;
  double flutter_phase2_ = 0.0;
};

/// One reading of the velocimeter.
struct SpeedReading {
  std::int64_t stamp_ns = 0;     ///< time of the sample (the velocimeter's own sampling instant)
  double speed_mps = 0.0;        ///< measured speed (NaN when not valid)
  double true_speed_mps = 0.0;   ///< true speed at stamp_ns
  bool valid = true;             ///< false during a dropout
};

/// The laser surface velocimeter: samples at rate_hz, each sample with Gaussian noise; time is
/// cut into windows of dropout_s, each invalid with dropout_probability. Deterministic from seed.
class Velocimeter {
 public:
  Velocimeter(const VelocimeterSettings& settings, const SpeedProfile& profile, std::uint64_t seed);
  /// The latest sample taken at or before t (samples at k / rate_hz, k >= 0).
  SpeedReading at(double t_s) const;
  /// Sample k (taken at t = k / rate_hz).
  SpeedReading sample(std::int64_t k) const;

 private:
  VelocimeterSettings v_;
  const SpeedProfile* profile_;
  std::uint64_t seed_;
};

}  // namespace flatsight::sim
