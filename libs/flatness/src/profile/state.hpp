#pragma once

// The explicit state the passes of compute_profile work on, and the helpers several passes share.
// The passes (one header per stage in this directory, in the order compute_profile runs them;
// docs/flatness.md has the table) are templates inlined into each of compute_profile's two builds
// (integration.cpp): kWide is the x86-64-v3 build, whose per-fibre loops compute every fibre
// without a branch (four per instruction); the baseline (two per instruction) keeps a branch where
// computing every fibre costs more. Both variants do the same operations on the fibres they change,
// so they give the same bits.

#include "flatsight/flatness/integration.hpp"

#include <algorithm>
#include <cstddef>

namespace flatsight::flatness::profile {

/// One interval's computation in progress. The window's spans are replaced as passes correct the
/// heights (rigid motion) or leave samples out (false points); [a, b] moves inward at the strip's
/// head and tail.
struct ProfileState {
  FrameWindow w;             ///< the rows: spans into the caller's window or into `sc`
  std::size_t n = 0;         ///< fibres
  std::size_t f = 0;         ///< rows
  double a = 0.0, b = 0.0;   ///< the interval integrated, m (material positions)
  double nominal_m = 0.0;    ///< the length asked for (coverage is relative to it)
  double covered_m = 0.0;    ///< the flat length integrated (the interval less its holes), m
  std::size_t valid_count = 0;  ///< fibres with a valid length
  const IntegrationParams& params;
  ProfileScratch& sc;
  FlatnessProfile& out;
};

/// Length of [lo, hi] inside [a, b].
inline double clip_len(double lo, double hi, double a, double b) {
  const double l = std::max(lo, a);
  const double h = std::min(hi, b);
  return h > l ? h - l : 0.0;
}

/// How far the material under the line lags the line's position on the fibre of a row that lags
/// most, m: max(0, max over valid fibres of k_tan * h) with k_tan in m per mm (see laser_tan). A
/// row at s has shown the material up to b on every fibre once s - lag >= b.
inline double material_lag_m(const double* heights_mm, const std::uint8_t* valid, std::size_t n,
                             double k_tan) {
  if (k_tan == 0.0) return 0.0;
  double lag = 0.0;
  for (std::size_t j = 0; j < n; ++j)
    if (valid[j] != 0) lag = std::max(lag, k_tan * heights_mm[j]);
  return lag;
}

/// Whether a row of n validity flags has a valid sample.
inline bool row_has_data(const std::uint8_t* row, std::size_t n) {
  return std::any_of(row, row + n, [](std::uint8_t c) { return c != 0; });
}

/// The rows of the window inside [a, b]: [begin, end) (rows are sorted by s).
struct RowRange {
  std::size_t begin = 0, end = 0;
  std::size_t size() const { return end - begin; }
};
inline RowRange rows_inside(const FrameWindow& w, double a, double b) {
  const std::size_t f = w.frames.size();
  RowRange r;
  while (r.begin < f && w.frames[r.begin].s_m < a) ++r.begin;
  r.end = r.begin;
  while (r.end < f && w.frames[r.end].s_m <= b) ++r.end;
  return r;
}

}  // namespace flatsight::flatness::profile
