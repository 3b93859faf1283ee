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
  /// Derivative dy/dx at `x`.
  [[nodiscard]] double slope(double x) const;

 private:
  [[nodiscard]] std::size_t interval(double x) const;
  std::vector<double> x_, y_, t_;  // knots and tangents
};

}  // namespace flatsight::stripe
