#pragma once

// Pass 2 of compute_profile: the rigid vertical motion of the whole strip (flutter) over the
// window's rows, the mean trace of the fibres that are flat over [a, b], subtracted from every
// fibre (see IntegrationParams::rigid_motion_compensation and docs/flatness.md).

#include "state.hpp"

#include <cmath>

namespace flatsight::flatness::profile {

/// What accumulate_differences sums: x[j] = row[j] - row[ref(j)] with ref(j) = j + 1
/// (kNeighbours), a fixed fibre (ref >= 0), or nothing (kTraces: x = row).
constexpr std::ptrdiff_t kTraces = -1;
constexpr std::ptrdiff_t kNeighbours = -2;

/// One row with lost samples of accumulate_differences, without a branch per fibre: a sample adds
/// where both ends are valid (selects, so the same bits as accumulate_row).
[[gnu::always_inline]] inline void accumulate_row_selects(const double* row, const std::uint8_t* vr,
                                                          std::ptrdiff_t ref, std::size_t n,
                                                          std::size_t count, ProfileScratch& sc) {
  double* s1 = sc.pair_sum.data();
  double* s2 = sc.pair_sum2.data();
  double* c = sc.pair_count.data();
  double* vd = sc.valid_row.data();
  for (std::size_t j = 0; j < n; ++j) vd[j] = vr[j] != 0 ? 1.0 : 0.0;
  const double base = ref >= 0 ? row[ref] : 0.0;
  const std::size_t step = ref == kNeighbours ? 1 : 0;  // the other end: the neighbour or the base
#pragma GCC ivdep
  for (std::size_t j = 0; j < count; ++j) {
    const double m = vd[j] * (step != 0 ? vd[j + step] : 1.0);
    const double x = row[j] - (step != 0 ? row[j + step] : base);
    const double a1 = s1[j];
    const double a2 = s2[j];
    s1[j] = m != 0.0 ? a1 + x : a1;
    s2[j] = m != 0.0 ? a2 + x * x : a2;
    c[j] += m;
  }
}

/// One row of accumulate_differences, with a branch per fibre on rows with lost samples; a
/// complete row does not count (`full`: the caller adds complete rows to every count at the end).
[[gnu::always_inline]] inline void accumulate_row(const double* row, const std::uint8_t* vr,
                                                  std::ptrdiff_t ref, bool full, std::size_t count,
                                                  ProfileScratch& sc) {
  double* s1 = sc.pair_sum.data();
  double* s2 = sc.pair_sum2.data();
  double* c = sc.pair_count.data();
  if (ref == kNeighbours && full) {
    for (std::size_t j = 0; j < count; ++j) {
      const double x = row[j] - row[j + 1];
      s1[j] += x;
      s2[j] += x * x;
    }
    return;
  }
  if (ref == kNeighbours) {
    for (std::size_t j = 0; j < count; ++j) {
      if (vr[j] == 0 || vr[j + 1] == 0) continue;
      const double x = row[j] - row[j + 1];
      s1[j] += x;
      s2[j] += x * x;
      c[j] += 1.0;
    }
    return;
  }
  const double base = ref >= 0 ? row[ref] : 0.0;
  if (full) {
    for (std::size_t j = 0; j < count; ++j) {
      const double x = row[j] - base;
      s1[j] += x;
      s2[j] += x * x;
    }
    return;
  }
  for (std::size_t j = 0; j < count; ++j) {
    if (vr[j] == 0) continue;
    const double x = row[j] - base;
    s1[j] += x;
    s2[j] += x * x;
    c[j] += 1.0;
  }
}

/// Sums of x[j] and x[j]^2 and the sample counts over the rows `in`, for j < count, into
/// sc.pair_sum, pair_sum2, pair_count. A sample counts where both ends are valid (a row whose
/// fixed reference fibre is lost counts for none). Values are mm of heights, so the one-pass
/// variance loses nothing that matters (|x| < 1e3, variances > 1e-6 mm^2). `sc.row_full` must mark
/// the complete rows.
template <bool kWide>
[[gnu::always_inline]] inline void accumulate_differences(const ProfileState& st, RowRange in,
                                                          std::ptrdiff_t ref, std::size_t count) {
  ProfileScratch& sc = st.sc;
  const std::size_t n = st.n;
  sc.pair_sum.assign(count, 0.0);
  sc.pair_sum2.assign(count, 0.0);
  sc.pair_count.assign(count, 0.0);
  sc.valid_row.resize(n);
  double full_rows = 0.0;  // complete rows count for every fibre: added to the counts at the end
  for (std::size_t i = in.begin; i < in.end; ++i) {
    const double* row = st.w.heights_mm.data() + i * n;
    const std::uint8_t* vr = st.w.valid.data() + i * n;
    const bool full = sc.row_full[i] != 0;
    if (ref >= 0 && vr[ref] == 0) continue;
    if (kWide && !full) {
      accumulate_row_selects(row, vr, ref, n, count, sc);
      continue;
    }
    if (full) full_rows += 1.0;
    accumulate_row(row, vr, ref, full, count, sc);
  }
  for (std::size_t j = 0; j < count; ++j) sc.pair_count[j] += full_rows;
}

/// Variance of the accumulated x[j]; -1 with fewer than half the rows (too few to judge).
inline double accumulated_variance(const ProfileScratch& sc, std::size_t rows_in, std::size_t j) {
  const double m = sc.pair_count[j];
  if (2.0 * m < static_cast<double>(rows_in) || m < 3.0) return -1.0;
  const double mean = sc.pair_sum[j] / m;
  return std::max(0.0, sc.pair_sum2[j] / m - mean * mean);
}

/// Each fibre's trace over the rows `in`: its mean (sc.mean_h) and variance (sc.trace_var, -1 if
/// too few samples; the judged ones also in sc.sorted_var). False if fewer than
/// rigid_min_fibres fibres can be judged.
template <bool kWide>
[[gnu::always_inline]] inline bool trace_statistics(const ProfileState& st, RowRange in) {
  ProfileScratch& sc = st.sc;
  const std::size_t n = st.n;
  accumulate_differences<kWide>(st, in, kTraces, n);
  sc.trace_var.resize(n);
  sc.mean_h.resize(n);
  sc.sorted_var.clear();
  for (std::size_t j = 0; j < n; ++j) {
    sc.trace_var[j] = accumulated_variance(sc, in.size(), j);
    sc.mean_h[j] = sc.pair_count[j] > 0.0 ? sc.pair_sum[j] / sc.pair_count[j] : 0.0;
    if (sc.trace_var[j] >= 0.0) sc.sorted_var.push_back(sc.trace_var[j]);
  }
  return sc.sorted_var.size() >= static_cast<std::size_t>(st.params.rigid_min_fibres);
}

/// The seed of the flat set: the quietest fibre that a neighbour agrees with (their difference's
/// variance at most `tol`, mm^2); n if none.
template <bool kWide>
[[gnu::always_inline]] inline std::size_t find_seed(const ProfileState& st, RowRange in, double tol) {
  const ProfileScratch& sc = st.sc;
  const std::size_t n = st.n;
  accumulate_differences<kWide>(st, in, kNeighbours, n - 1);
  std::size_t seed = n;
  for (std::size_t j = 0; j < n; ++j) {
    if (sc.trace_var[j] < 0.0 || (seed < n && sc.trace_var[j] >= sc.trace_var[seed])) continue;
    const double left = j > 0 ? accumulated_variance(sc, in.size(), j - 1) : -1.0;
    const double right = j + 1 < n ? accumulated_variance(sc, in.size(), j) : -1.0;
    if ((left >= 0.0 && left <= tol) || (right >= 0.0 && right <= tol)) seed = j;
  }
  return seed;
}

/// The flat set: every fibre whose trace agrees with the seed's (sc.trace_ok = 1). Returns its
/// size and the mean of its trace variances (`quiet_var`).
template <bool kWide>
[[gnu::always_inline]] inline std::size_t flat_set(const ProfileState& st, RowRange in,
                                                   std::size_t seed, double tol, double& quiet_var) {
  ProfileScratch& sc = st.sc;
  const std::size_t n = st.n;
  accumulate_differences<kWide>(st, in, static_cast<std::ptrdiff_t>(seed), n);
  sc.trace_ok.assign(n, 0);
  std::size_t quiet = 0;
  quiet_var = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double dv = accumulated_variance(sc, in.size(), k);
    if (sc.trace_var[k] < 0.0 || dv < 0.0 || dv > tol) continue;
    sc.trace_ok[k] = 1;
    quiet_var += sc.trace_var[k];
    ++quiet;
  }
  if (quiet > 0) quiet_var /= static_cast<double>(quiet);
  return quiet;
}

/// Whether a flat set whose mean trace variance is `quiet_var` carries a rigid motion: quieter
/// than rigid_gate times the fibres' 90th percentile (a strip that waves everywhere alike, a
/// herringbone, has no flat part to take as reference) and at most rigid_max_mm in RMS (a larger
/// common trace is a wave shared by neighbours). Reorders sc.sorted_var.
inline bool is_rigid_motion(ProfileState& st, double quiet_var) {
  std::vector<double>& var = st.sc.sorted_var;
  auto high = var.begin() + static_cast<std::ptrdiff_t>((var.size() * 9) / 10);
  std::nth_element(var.begin(), high, var.end());
  if (!(quiet_var < st.params.rigid_gate * *high)) return false;
  return quiet_var <= st.params.rigid_max_mm * st.params.rigid_max_mm;
}

/// Fills the NaN rows of `trace` (f rows) from the nearest rows that have a value: interpolated
/// between two, held before the first and after the last. False if no row has one.
inline bool fill_trace_gaps(std::vector<double>& trace, std::size_t f) {
  std::size_t last = f;
  for (std::size_t i = 0; i < f; ++i) {
    if (std::isnan(trace[i])) continue;
    if (last == f) {
      for (std::size_t k = 0; k < i; ++k) trace[k] = trace[i];
    } else if (i > last + 1) {
      for (std::size_t k = last + 1; k < i; ++k) {
        const double t = static_cast<double>(k - last) / static_cast<double>(i - last);
        trace[k] = trace[last] + t * (trace[i] - trace[last]);
      }
    }
    last = i;
  }
  if (last == f) return false;
  for (std::size_t k = last + 1; k < f; ++k) trace[k] = trace[last];
  return true;
}

/// The flat fibres' mean trace per row (sc.trace), each fibre relative to its own mean over
/// [a, b]; rows where no flat fibre is valid take it interpolated. False if no row has one.
inline bool mean_flat_trace(const ProfileState& st) {
  ProfileScratch& sc = st.sc;
  const std::size_t n = st.n, f = st.f;
  const double* h = st.w.heights_mm.data();
  const std::uint8_t* v = st.w.valid.data();
  sc.trace.assign(f, NAN);
  for (std::size_t i = 0; i < f; ++i) {
    double sum = 0.0;
    std::size_t cnt = 0;
    for (std::size_t j = 0; j < n; ++j) {
      if (sc.trace_ok[j] == 0 || v[i * n + j] == 0) continue;
      sum += h[i * n + j] - sc.mean_h[j];
      ++cnt;
    }
    if (cnt > 0) sc.trace[i] = sum / static_cast<double>(cnt);
  }
  return fill_trace_gaps(sc.trace, f);
}

/// sc.corrected = the heights less sc.trace (row-major like the window), and out.rigid_* (the
/// trace's RMS over the rows `in`, the flat set's size).
inline void subtract_trace(ProfileState& st, RowRange in, std::size_t quiet) {
  ProfileScratch& sc = st.sc;
  const std::size_t n = st.n, f = st.f;
  sc.corrected.resize(f * n);
  double sq = 0.0;
  for (std::size_t i = 0; i < f; ++i) {
    const double t = sc.trace[i];
    const double* hr = st.w.heights_mm.data() + i * n;
    double* cr = sc.corrected.data() + i * n;
    for (std::size_t j = 0; j < n; ++j) cr[j] = hr[j] - t;
    if (i >= in.begin && i < in.end) sq += t * t;
  }
  st.out.rigid_motion_mm = std::sqrt(sq / static_cast<double>(in.size()));
  st.out.rigid_reference_fibres = static_cast<std::uint32_t>(quiet);
}

/// The pass: when rigid_motion_compensation is on and a flat set is found, the window's heights
/// become sc.corrected; otherwise they stay as they are (out.rigid_* 0). Flat fibres all carry
/// the same trace, the rigid motion: the seed is the quietest fibre a neighbour agrees with
/// (within rigid_match_mm), the flat set every fibre that agrees with the seed.
template <bool kWide>
[[gnu::always_inline]] inline void remove_rigid_motion(ProfileState& st) {
  const IntegrationParams& params = st.params;
  const auto need = static_cast<std::size_t>(params.rigid_min_fibres);
  if (!params.rigid_motion_compensation || st.n < 2 || st.n < need) return;
  const RowRange in = rows_inside(st.w, st.a, st.b);
  if (in.size() < 4) return;
  if (!trace_statistics<kWide>(st, in)) return;
  const double tol = params.rigid_match_mm * params.rigid_match_mm;
  const std::size_t seed = find_seed<kWide>(st, in, tol);
  if (seed == st.n) return;
  double quiet_var = 0.0;
  const std::size_t quiet = flat_set<kWide>(st, in, seed, tol, quiet_var);
  if (quiet < need || !is_rigid_motion(st, quiet_var)) return;
  if (!mean_flat_trace(st)) return;
  subtract_trace(st, in, quiet);
  st.w.heights_mm = std::span<const double>(st.sc.corrected.data(), st.sc.corrected.size());
}

}  // namespace flatsight::flatness::profile
