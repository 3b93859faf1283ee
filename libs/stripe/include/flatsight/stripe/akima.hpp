// Akima spline interpolation (H. Akima, J. ACM 17(4), 1970), used to link stripe peaks.
#pragma once

#include <cstddef>
#include <vector>

namespace flatsight::stripe {

/// A C1 piecewise-cubic curve through knots (x_i, y_i), x strictly increasing. Tangents follow
/// Akima's rule, a weighted mean of neighbouring chord slopes that ignores an isolated outlier's
/// influence beyond its neighbours; the two end chord slopes are extrapolated linearly. Two knots
/// give a straight line. Outside [x_0, x_n-1] the end cubics are extended.
class AkimaSpline {
 public:
  AkimaSpline() = default;
  /// Builds the spline. Returns false (and leaves the spline empty) if fewer than 2 knots, sizes
  /// differ, or x is not strictly increasing.
  bool fit(const double* x, const double* y, std::size_t n);
  bool fit(const std::vector<double>& x, const std::vector<double>& y) {
    return x.size() == y.size() && fit(x.data(), y.data(), x.size());
  }
  [[nodiscard]] bool empty() const { return x_.size() < 2; }
  /// Value at `x`.
  [[nodiscard]] double operator()(double x) const;
  /// Value at `x` for increasing `x` in a loop: `interval` (start at 0) is the index of the knot
  /// interval used last and is moved forward to the one holding `x`, so that a pass over sorted
  /// abscissae costs O(points + knots) instead of a search per point. Same value as operator().
  [[nodiscard]] double at_increasing(double x, std::size_t& interval) const {
    while (interval + 2 < x_.size() && x >= x_[interval + 1]) ++interval;
    return eval(interval, x);
  }
  /// Derivative dy/dx at `x`.
  [[nodiscard]] double slope(double x) const;

 private:
  [[nodiscard]] std::size_t interval(double x) const;
  [[nodiscard]] double eval(std::size_t k, double x) const {
    const double dx = x - x_[k];
    return y_[k] + dx * (t_[k] + dx * (c2_[k] + dx * c3_[k]));
  }
  std::vector<double> x_, y_, t_;  // knots and tangents
  std::vector<double> c2_, c3_;    // per interval: the cubic y_k + t_k dx + c2 dx^2 + c3 dx^3
  std::vector<double> m_;          // scratch: chord slopes
};

}  // namespace flatsight::stripe
