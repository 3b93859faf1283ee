#include "flatsight/sim/motion.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "random.hpp"

namespace flatsight::sim {

namespace {
constexpr double kTwoPi = 6.283185307179586;
}

SpeedProfile::SpeedProfile(const SpeedSettings& settings) : p_(settings) {
  a1_ = p_.max_mps >= p_.initial_mps ? p_.accel_mps2 : -p_.accel_mps2;
  a3_ = p_.final_mps <= p_.max_mps ? -p_.decel_mps2 : p_.decel_mps2;
  t1_ = std::abs(p_.max_mps - p_.initial_mps) / p_.accel_mps2;
  t2_ = t1_ + p_.hold_s;
  t3_ = t2_ + std::abs(p_.max_mps - p_.final_mps) / p_.decel_mps2;
}

double SpeedProfile::base_speed(double t) const {
  if (t <= 0.0) return p_.initial_mps;
  if (t < t1_) return p_.initial_mps + a1_ * t;
  if (t < t2_) return p_.max_mps;
  if (t < t3_) return p_.max_mps + a3_ * (t - t2_);
  return p_.final_mps;
}

double SpeedProfile::base_distance(double t) const {
  if (t <= 0.0) return 0.0;
  const double c1 = std::min(t, t1_);
  double d = p_.initial_mps * c1 + 0.5 * a1_ * c1 * c1;
  if (t <= t1_) return d;
  d += p_.max_mps * (std::min(t, t2_) - t1_);
  if (t <= t2_) return d;
  const double c3 = std::min(t, t3_) - t2_;
  d += p_.max_mps * c3 + 0.5 * a3_ * c3 * c3;
  if (t <= t3_) return d;
  return d + p_.final_mps * (t - t3_);
}

double SpeedProfile::ripple_distance(double t) const {
  const double w = kTwoPi * p_.ripple_hz;
  if (p_.ripple == 0.0 || w == 0.0 || t <= 0.0) return 0.0;
  // integral of (alpha + b tau) sin(w tau) over each linear piece of the base speed.
  auto F = [w](double alpha, double b, double tau) {
    return -(alpha + b * tau) * std::cos(w * tau) / w + b * std::sin(w * tau) / (w * w);
  };
  struct Piece {
    double t0, t1, v0, b;
  };
  const Piece pieces[4] = {{0.0, t1_, p_.initial_mps, a1_},
                           {t1_, t2_, p_.max_mps, 0.0},
                           {t2_, t3_, p_.max_mps, a3_},
                           {t3_, std::numeric_limits<double>::infinity(), p_.final_mps, 0.0}};
  double r = 0.0;
  for (const Piece& pc : pieces) {
    if (t <= pc.t0) break;
    if (pc.t1 <= pc.t0) continue;
    const double end = std::min(t, pc.t1);
    const double alpha = pc.v0 - pc.b * pc.t0;
    r += F(alpha, pc.b, end) - F(alpha, pc.b, pc.t0);
  }
  return p_.ripple * r;
}

double SpeedProfile::speed_mps(double t_s) const {
  const double t = std::max(0.0, t_s);
  return std::max(0.0, base_speed(t) * (1.0 + p_.ripple * std::sin(kTwoPi * p_.ripple_hz * t)));
}

double SpeedProfile::distance_m(double t_s) const {
  const double t = std::max(0.0, t_s);
  return base_distance(t) + ripple_distance(t);
}

StripMotion::StripMotion(const StripSettings& strip, std::uint64_t seed) : s_(strip) {
  detail::Rng rng(detail::hash_keys(seed, 0x4d4f54494f4eULL));
  drift_phase_ = rng.uniform(0.0, kTwoPi);
  flutter_phase1_ = rng.uniform(0.0, kTwoPi);
  flutter_phase2_ = rng.uniform(0.0, kTwoPi);
}

double StripMotion::centre_x_mm(double t_s) const {
  return s_.lateral_offset_mm +
         s_.lateral_drift_mm * std::sin(kTwoPi * t_s / s_.lateral_drift_period_s + drift_phase_);
}

double StripMotion::flutter_mm(double t_s) const {
  // Two incommensurate components so that the flutter does not look periodic; peak <= amplitude.
  const double w = kTwoPi * s_.flutter_hz;
  return s_.flutter_mm * (0.7 * std::sin(w * t_s + flutter_phase1_) +
                          0.3 * std::sin(2.37 * w * t_s + flutter_phase2_));
}

Velocimeter::Velocimeter(const VelocimeterSettings& settings, const SpeedProfile& profile,
                         std::uint64_t seed)
    : v_(settings), profile_(&profile), seed_(detail::hash_keys(seed, 0x56454c4fULL)) {}

SpeedReading Velocimeter::sample(std::int64_t k) const {
  SpeedReading r;
  const double t = static_cast<double>(k) / v_.rate_hz;
  r.stamp_ns = static_cast<std::int64_t>(std::llround(t * 1e9));
  r.true_speed_mps = profile_->speed_mps(t);
  const auto window = static_cast<std::int64_t>(std::floor(t / v_.dropout_s));
  detail::Rng drop(detail::hash_keys(seed_, 1, static_cast<std::uint64_t>(window)));
  r.valid = !(drop.uniform() < v_.dropout_probability);
  if (!r.valid) {
    r.speed_mps = std::numeric_limits<double>::quiet_NaN();
    return r;
  }
  detail::Rng rng(detail::hash_keys(seed_, 2, static_cast<std::uint64_t>(k)));
  const double n1 = rng.normal();
  const double n2 = rng.normal();
  r.speed_mps = r.true_speed_mps * (1.0 + v_.noise_rel * n1) + v_.noise_mps * n2;
  return r;
}

SpeedReading Velocimeter::at(double t_s) const {
  // A small tolerance so that t = k / rate (computed in floating point) gives sample k.
  const auto k = static_cast<std::int64_t>(std::floor(std::max(0.0, t_s) * v_.rate_hz + 1e-9));
  return sample(k);
}

}  // namespace flatsight::sim
