#include "flatsight/sim/motion.hpp"

#include <catch2/catch.hpp>
#include <cmath>

using namespace flatsight::sim;

TEST_CASE("the distance run is the integral of the speed, ripple included", "[sim][motion]") {
  SpeedSettings p;
  p.initial_mps = 0.3;
  p.max_mps = 3.3;
  p.accel_mps2 = 0.7;
  p.hold_s = 5.0;
  p.decel_mps2 = 1.1;
  p.final_mps = 0.2;
  p.ripple = 0.05;
  p.ripple_hz = 1.3;
  const SpeedProfile profile(p);
  // Simpson's rule with 1 ms steps: error far below 1e-6 m over 20 s of smooth pieces.
  double d = 0.0;
  const double dt = 1e-3;
  for (int k = 0; k < 20000; ++k) {
    const double t = k * dt;
    d += dt / 6.0 * (profile.speed_mps(t) + 4.0 * profile.speed_mps(t + dt / 2) + profile.speed_mps(t + dt));
    if ((k + 1) % 2500 == 0) CHECK(profile.distance_m(t + dt) == Approx(d).margin(1e-6));
  }
}

TEST_CASE("the speed profile accelerates, holds and decelerates", "[sim][motion]") {
  SpeedSettings p;
  p.initial_mps = 0.5;
  p.max_mps = 200.0 / 60.0;
  p.accel_mps2 = 0.5;
  p.hold_s = 10.0;
  p.decel_mps2 = 1.0;
  p.final_mps = 1.0;
  p.ripple = 0.0;
  const SpeedProfile profile(p);
  CHECK(profile.speed_mps(0.0) == Approx(0.5));
  CHECK(profile.accel_end_s() == Approx((p.max_mps - 0.5) / 0.5));
  CHECK(profile.speed_mps(profile.accel_end_s() + 1.0) == Approx(p.max_mps));
  CHECK(profile.speed_mps(profile.hold_end_s() + 0.5) == Approx(p.max_mps - 0.5));
  CHECK(profile.speed_mps(profile.decel_end_s() + 100.0) == Approx(1.0));
}

TEST_CASE("the velocimeter has the configured noise and dropouts", "[sim][motion]") {
  SpeedSettings p;
  p.initial_mps = 2.0;
  p.max_mps = 2.0;
  p.hold_s = 1e6;
  p.ripple = 0.0;
  const SpeedProfile profile(p);
  VelocimeterSettings v;
  v.rate_hz = 100.0;
  v.noise_mps = 0.01;
  v.noise_rel = 0.0;
  v.dropout_probability = 0.2;
  v.dropout_s = 0.1;
  const Velocimeter velo(v, profile, 7);
  int valid = 0, n = 20000;
  double sum2 = 0.0;
  for (int k = 0; k < n; ++k) {
    const SpeedReading r = velo.sample(k);
    CHECK(r.true_speed_mps == Approx(2.0));
    if (!r.valid) {
      CHECK(std::isnan(r.speed_mps));
      continue;
    }
    ++valid;
    sum2 += (r.speed_mps - 2.0) * (r.speed_mps - 2.0);
  }
  // 2000 dropout windows: the invalid fraction is 0.2 +- 0.03 (3.4 sigma of a binomial).
  CHECK(1.0 - double(valid) / n == Approx(0.2).margin(0.03));
  // 16000 samples: the noise standard deviation is within 3 %.
  CHECK(std::sqrt(sum2 / valid) == Approx(0.01).epsilon(0.03));
  // The reading at t is the latest sample at or before t, and repeatable.
  const SpeedReading a = velo.at(1.2345);
  CHECK(a.stamp_ns == 1230000000);
  CHECK(velo.at(1.2345).speed_mps == a.speed_mps);
}

TEST_CASE("the strip drifts and flutters within the configured amplitudes", "[sim][motion]") {
  StripSettings s;
  s.lateral_offset_mm = 10.0;
  s.lateral_drift_mm = 20.0;
  s.flutter_mm = 2.0;
  const StripMotion m(s, 3);
  double xlo = 1e9, xhi = -1e9, flo = 1e9, fhi = -1e9;
  for (int k = 0; k < 100000; ++k) {
    const double t = k * 0.001;
    xlo = std::min(xlo, m.centre_x_mm(t));
    xhi = std::max(xhi, m.centre_x_mm(t));
    flo = std::min(flo, m.flutter_mm(t));
    fhi = std::max(fhi, m.flutter_mm(t));
  }
  CHECK(xlo == Approx(-10.0).margin(0.01));
  CHECK(xhi == Approx(30.0).margin(0.01));
  CHECK(fhi <= 2.0 + 1e-12);
  CHECK(flo >= -2.0 - 1e-12);
  CHECK(fhi - flo > 2.0);
}
