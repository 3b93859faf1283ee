#include "flatsight/stripe/linking.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "flatsight/stripe/akima.hpp"

namespace flatsight::stripe {

namespace {

// Fits the Akima spline of the set [lo, hi]; returns the index of the farthest peak and writes
// its distance and the sum of squares.
int farthest_peak(const int* cols, const float* rows, int lo, int hi, int knot_spacing,
                  std::vector<double>& kx, std::vector<double>& ky, AkimaSpline& spline,
                  double& max_dev, double& sum_sq) {
  kx.clear();
  ky.clear();
  for (int k = lo; k <= hi; k += knot_spacing) {
    kx.push_back(cols[k]);
    ky.push_back(rows[k]);
  }
  if (kx.back() != cols[hi]) {
    // A last interval much shorter than the spacing makes the end tangent unstable: move the
    // last knot to the end instead of adding one.
    if (kx.size() >= 3 && hi - (lo + static_cast<int>(kx.size() - 1) * knot_spacing) < knot_spacing / 2) {
      kx.back() = cols[hi];
      ky.back() = rows[hi];
    } else {
      kx.push_back(cols[hi]);
      ky.push_back(rows[hi]);
    }
  }
  spline.fit(kx, ky);
  max_dev = -1.0;
  sum_sq = 0.0;
  int arg = lo;
  std::size_t interval = 0;  // the peaks are in column order
  for (int i = lo; i <= hi; ++i) {
    const double d = std::abs(static_cast<double>(rows[i]) - spline.at_increasing(cols[i], interval));
    sum_sq += d * d;
    if (d > max_dev) {
      max_dev = d;
      arg = i;
    }
  }
  return arg;
}

}  // namespace

void split_peaks(const int* cols, const float* rows, int n, double epsilon_px, int knot_spacing,
                 std::vector<PeakSpan>& spans) {
  SplitWorkspace ws;
  split_peaks(cols, rows, n, epsilon_px, knot_spacing, spans, ws);
}

void split_peaks(const int* cols, const float* rows, int n, double epsilon_px, int knot_spacing,
                 std::vector<PeakSpan>& spans, SplitWorkspace& ws) {
  spans.clear();
  if (n <= 0) return;
  knot_spacing = std::max(knot_spacing, 1);
  auto& kx = ws.kx;
  auto& ky = ws.ky;
  auto& spline = ws.spline;
  // Depth-first on an explicit stack, right half pushed first so that spans come out in order.
  auto& stack = ws.stack;
  stack.clear();
  stack.emplace_back(0, n - 1);
  while (!stack.empty()) {
    const auto [lo, hi] = stack.back();
    stack.pop_back();
    if (hi - lo + 1 <= 2) {
      spans.push_back({lo, hi, 0.0});
      continue;
    }
    double max_dev = 0.0;
    double sum_sq = 0.0;
    const int d = farthest_peak(cols, rows, lo, hi, knot_spacing, kx, ky, spline, max_dev, sum_sq);
    if (max_dev <= epsilon_px) {
      spans.push_back({lo, hi, sum_sq});
      continue;
    }
    const int split = d == lo ? lo + 1 : d;  // the farthest peak starts the right-hand set
    stack.emplace_back(split, hi);
    stack.emplace_back(lo, split - 1);
  }
}

}  // namespace flatsight::stripe
