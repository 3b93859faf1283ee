// Split stage of the peak linking (reference paper 4.2.2, first stage), exposed for testing.
#pragma once

#include <utility>
#include <vector>

#include "flatsight/stripe/akima.hpp"

namespace flatsight::stripe {

/// A run of consecutive peaks [first, last] (indices into the peak arrays) that one Akima spline
/// fits within epsilon.
struct PeakSpan {
  int first = 0;
  int last = 0;
  double sum_sq_px2 = 0.0;  ///< sum of squared distances of its peaks to the spline
  [[nodiscard]] int size() const { return last - first + 1; }
};

/// Iterative end-point fit with Akima splines. The set of all peaks (columns `cols`, strictly
/// increasing, rows `rows`, `n` of them) is fitted by an Akima spline through knots every
/// `knot_spacing` peaks (and the last peak); if the farthest peak is farther than `epsilon_px`
/// (vertically) the set is split there (that peak starts the right-hand set) and both halves are
/// fitted again, until every set fits. Sets of one or two peaks always fit. Writes the sets in
/// column order to `spans` (cleared first). Cost O(n log n) for typical input.
void split_peaks(const int* cols, const float* rows, int n, double epsilon_px, int knot_spacing,
                 std::vector<PeakSpan>& spans);

/// Scratch memory of split_peaks(), kept between calls so that a warmed-up extractor allocates
/// nothing per frame.
struct SplitWorkspace {
  std::vector<double> kx, ky;
  AkimaSpline spline;
  std::vector<std::pair<int, int>> stack;
};

/// split_peaks() with caller-owned scratch memory; same result.
void split_peaks(const int* cols, const float* rows, int n, double epsilon_px, int knot_spacing,
                 std::vector<PeakSpan>& spans, SplitWorkspace& ws);

}  // namespace flatsight::stripe
