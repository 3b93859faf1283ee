#pragma once

// Pass 3 of compute_profile: false points in time. A sample far from the mean of its two
// neighbours in time, which agree with each other, is a false stripe point (a streak or a
// reflection linked into the stripe): left out (bridged by eq. (9) like a missing point). The
// window's first and last rows have neighbours on one side only in it: a sample there is false
// when it is far from the straight line through its next two samples inward and those agree.
// Those rows are judged in every window that holds them, since each window integrates the stretch
// from its first row to its interval's start and from its end to its last row: a false point
// there, left out only in the neighbouring window where it is an inner row, would add its height
// step to this one.

#include "rows.hpp"
#include "state.hpp"

#include <cmath>

namespace flatsight::flatness::profile {

// ... and more than kGuard times the difference of its neighbours, so that no wave is cut: on a
// sinusoid sampled k dx radians apart that ratio is about (k dx / 4) |tan phase|, which passes 1.5
// only within a few degrees of a crest, where the sample is within `tol` of its neighbours' mean
// anyway (a 500 I-unit wave of 0.7 m at 20 frames per metre: 1.6 mm). A false point next to a step
// of the stripe (a weak laser line picked at a secondary peak for a few frames) is still left out
// at 1.5 (with 3 it would not be).
constexpr double kGuard = 1.5;
// How far (rows) to look for a valid neighbour in time: false points come in clusters that lose
// their neighbours.
constexpr std::size_t kDespikeReach = 3;

/// The check's inputs (heights and validity as the pass found them) and what it left out: a copy
/// of the validity, made at the first false point.
struct FalsePointCheck {
  const double* h;
  const std::uint8_t* v;
  std::size_t n, f;
  double tol;  ///< trace_despike_mm
  ProfileScratch& sc;
  ProfileQuality& q;
  std::uint8_t* dropped = nullptr;

  void drop(std::size_t c) {
    if (dropped == nullptr) {
      sc.despiked.assign(v, v + n * f);
      dropped = sc.despiked.data();
    }
    dropped[c] = 0;
    ++q.points_despiked;
  }
  /// The nearest valid sample of fibre j before (step -1) or after (+1) row i, within
  /// kDespikeReach rows; f if none.
  std::size_t nearest(std::size_t i, std::size_t j, int step) const {
    for (std::size_t k = 1; k <= kDespikeReach; ++k) {
      if (step < 0 ? i < k : i + k >= f) break;
      const std::size_t r = step < 0 ? i - k : i + k;
      if (v[r * n + j] != 0) return r;
    }
    return f;
  }
};

/// Whether inner row i between two complete rows (all three complete) may have a false point, in
/// a loop without a branch per fibre. (GCC 12 vectorises it for x86-64-v3 only; in the baseline
/// build it would cost more than it saves.)
[[gnu::always_inline]] inline bool row_has_false_point(const FalsePointCheck& c, std::size_t i) {
  const double* h0 = c.h + (i - 1) * c.n;
  const double* h1 = c.h + i * c.n;
  const double* h2 = c.h + (i + 1) * c.n;
  const double tol = c.tol;
  std::uint64_t hits = 0;
  for (std::size_t j = 0; j < c.n; ++j) {
    const double d = std::fabs(h1[j] - 0.5 * (h0[j] + h2[j]));
    hits |= static_cast<std::uint64_t>((d > tol) & (d > kGuard * std::fabs(h2[j] - h0[j])));
  }
  return hits != 0;
}

/// Inner row i (0 < i < f - 1), fibre by fibre: against the mean of its neighbours in time or,
/// where one is missing, the nearest valid ones interpolated to row i.
[[gnu::always_inline]] inline void check_inner_row(FalsePointCheck& chk, std::size_t i) {
  const double* hh = chk.h;
  const std::uint8_t* vv = chk.v;
  const std::size_t n = chk.n;
  const double tol = chk.tol;
  for (std::size_t j = 0; j < n; ++j) {
    const std::size_t c = i * n + j;
    if (vv[c] == 0) continue;
    if (vv[c - n] != 0 && vv[c + n] != 0) {
      const double d = std::fabs(hh[c] - 0.5 * (hh[c - n] + hh[c + n]));
      if (d > tol && d > kGuard * std::fabs(hh[c + n] - hh[c - n])) chk.drop(c);
      continue;
    }
    const std::size_t p = chk.nearest(i, j, -1), q = chk.nearest(i, j, +1);
    if (p == chk.f || q == chk.f) continue;
    const double t = static_cast<double>(i - p) / static_cast<double>(q - p);
    const double hp = hh[p * n + j], hq = hh[q * n + j];
    const double d = std::fabs(hh[c] - (hp + t * (hq - hp)));
    if (d > tol && d > kGuard * std::fabs(hq - hp)) chk.drop(c);
  }
}

/// End row r against the line through its neighbour `near` and the next one `far`. A lone false
/// point of height e is e off that line, as it is off its neighbours' mean in an inner row; a wave
/// is its whole second difference off it, twice what it is off the mean, so the threshold is
/// twice `tol` (a 500 I-unit wave of 0.7 m at 20 frames per metre: 3.0 mm), and the guard on the
/// neighbours' difference over two rows there is twice it over one here.
[[gnu::always_inline]] inline void check_end_row(FalsePointCheck& chk, std::size_t r,
                                                 std::size_t near, std::size_t far) {
  const double* hh = chk.h;
  const std::uint8_t* vv = chk.v;
  const std::size_t n = chk.n;
  for (std::size_t j = 0; j < n; ++j) {
    const std::size_t c = r * n + j, c1 = near * n + j, c2 = far * n + j;
    if (vv[c] == 0 || vv[c1] == 0 || vv[c2] == 0) continue;
    const double d = std::fabs(hh[c] - (2.0 * hh[c1] - hh[c2]));
    if (d > 2.0 * chk.tol && d > 2.0 * kGuard * std::fabs(hh[c1] - hh[c2])) chk.drop(c);
  }
}

/// The pass (when trace_despike_mm > 0 and the window has 3 rows or more): the false points are
/// counted in points_despiked, and the window's validity becomes sc.despiked without them
/// (sc.row_full updated). Every check reads the validity as the pass found it.
template <bool kWide>
[[gnu::always_inline]] inline void leave_out_false_points(ProfileState& st) {
  if (!(st.params.trace_despike_mm > 0.0) || st.f < 3) return;
  FalsePointCheck chk{st.w.heights_mm.data(), st.w.valid.data(), st.n, st.f,
                      st.params.trace_despike_mm, st.sc, st.out.quality};
  const std::uint8_t* full = st.sc.row_full.data();  // before the false points are left out
  for (std::size_t i = 1; i + 1 < st.f; ++i) {
    // Three complete rows (the common case): each fibre looked at only when the row has one.
    if (kWide && full[i - 1] != 0 && full[i] != 0 && full[i + 1] != 0 && !row_has_false_point(chk, i))
      continue;
    check_inner_row(chk, i);
  }
  check_end_row(chk, 0, 1, 2);
  check_end_row(chk, st.f - 1, st.f - 2, st.f - 3);
  if (chk.dropped != nullptr) {
    st.w.valid = std::span<const std::uint8_t>(st.sc.despiked.data(), st.sc.despiked.size());
    mark_full_rows(st.w, st.sc.row_full);
  }
}

}  // namespace flatsight::flatness::profile
