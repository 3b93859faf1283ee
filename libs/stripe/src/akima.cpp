#include "flatsight/stripe/akima.hpp"

#include <algorithm>
#include <cmath>

namespace flatsight::stripe {

bool AkimaSpline::fit(const double* x, const double* y, std::size_t n) {
  x_.clear();
  y_.clear();
  t_.clear();
  c2_.clear();
  c3_.clear();
  if (n < 2) return false;
  for (std::size_t i = 1; i < n; ++i) {
    if (!(x[i] > x[i - 1])) return false;
  }
  x_.assign(x, x + n);
  y_.assign(y, y + n);
  t_.resize(n);
  if (n == 2) {
    const double m = (y[1] - y[0]) / (x[1] - x[0]);
    t_[0] = t_[1] = m;
  } else {
    // Chord slopes m[k+2] for chord k (between knots k and k+1), with two extrapolated slopes at
    // each end so that every knot has two chords on each side.
    m_.resize(n + 3);
    double* m = m_.data();
    for (std::size_t k = 0; k + 1 < n; ++k) m[k + 2] = (y[k + 1] - y[k]) / (x[k + 1] - x[k]);
    m[1] = 2.0 * m[2] - m[3];
    m[0] = 2.0 * m[1] - m[2];
    m[n + 1] = 2.0 * m[n] - m[n - 1];
    m[n + 2] = 2.0 * m[n + 1] - m[n];
    for (std::size_t i = 0; i < n; ++i) {
      // Knot i lies between chords i-1 (m[i+1]) and i (m[i+2]).
      const double w_left = std::abs(m[i + 3] - m[i + 2]);
      const double w_right = std::abs(m[i + 1] - m[i]);
      const double den = w_left + w_right;
      t_[i] = den > 1e-12 ? (w_left * m[i + 1] + w_right * m[i + 2]) / den : 0.5 * (m[i + 1] + m[i + 2]);
    }
  }
  // Cubic Hermite form of each interval: y_k + t_k*dx + c2*dx^2 + c3*dx^3.
  c2_.resize(n - 1);
  c3_.resize(n - 1);
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double h = x_[k + 1] - x_[k];
    const double d = (y_[k + 1] - y_[k]) / h;
    c2_[k] = (3.0 * d - 2.0 * t_[k] - t_[k + 1]) / h;
    c3_[k] = (t_[k] + t_[k + 1] - 2.0 * d) / (h * h);
  }
  return true;
}

std::size_t AkimaSpline::interval(double x) const {
  // Index k of the interval [x_k, x_k+1] holding x (end intervals extended).
  const auto it = std::upper_bound(x_.begin() + 1, x_.end() - 1, x);
  return static_cast<std::size_t>(it - x_.begin()) - 1;
}

double AkimaSpline::operator()(double x) const {
  if (x_.size() < 2) return 0.0;
  return eval(interval(x), x);
}

double AkimaSpline::slope(double x) const {
  if (x_.size() < 2) return 0.0;
  const std::size_t k = interval(x);
  const double dx = x - x_[k];
  return t_[k] + dx * (2.0 * c2_[k] + 3.0 * dx * c3_[k]);
}

}  // namespace flatsight::stripe
