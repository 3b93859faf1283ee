#pragma once

// Pass 7 of compute_profile (the wave of eq. (2)): wave height and wavelength of each fibre's
// height trace inside [a, b], and its steepness. The trace's sums are gathered row by row in the
// eq. (9) pass's loop (TraceSums, so that the rows are read once); the crossing search is a second
// pass over the rows. The trace's mean is removed (not a fitted line: over whole wavelengths a
// sinusoid correlates with a ramp, and a fitted slope would eat part of the wave); H = 2 sqrt(2)
// RMS (exact for a sinusoid and far less sensitive to one bad sample than max - min); lambda from
// the crossings of the trace through its mean, with a hysteresis of half the RMS so that noise does
// not add crossings: consecutive crossings are half a wavelength apart.

#include "state.hpp"

#include <cmath>

namespace flatsight::flatness::profile {

constexpr double kPi = 3.14159265358979323846;

/// Each fibre's trace sums over the rows inside [a, b] (its valid samples), relative to its first
/// sample there (numerically safe): sc.sum_h, sum_h2, h0, count.
struct TraceSums {
  double* sum_h;
  double* sum_h2;
  double* h0;
  double* count;
  double* valid_row;          ///< scratch, one row of 0 / 1
  bool all_started = false;   ///< every fibre has its first sample (h0)
  double full_rows = 0.0;     ///< complete rows summed once every fibre had started
};

/// Sums reset for N fibres.
inline TraceSums start_trace_sums(ProfileScratch& sc, std::size_t n) {
  sc.sum_h.assign(n, 0.0);
  sc.sum_h2.assign(n, 0.0);
  sc.h0.assign(n, 0.0);
  sc.count.assign(n, 0.0);
  sc.valid_row.resize(n);
  return TraceSums{sc.sum_h.data(), sc.sum_h2.data(), sc.h0.data(), sc.count.data(),
                   sc.valid_row.data()};
}

/// Adds a row inside [a, b] (`full`: every fibre valid). A complete row once every fibre has
/// started is one loop without a test (its count added at the end, finish_trace_sums); otherwise
/// a fibre's first valid sample becomes its h0 and only valid samples add -- in the wide build
/// without a branch per fibre (selects, so the same bits as the loop with branches).
template <bool kWide>
[[gnu::always_inline]] inline void add_trace_row(TraceSums& t, const double* hrow,
                                                 const std::uint8_t* vrow, bool full,
                                                 std::size_t n) {
  double* sh = t.sum_h;
  double* sh2 = t.sum_h2;
  double* h0 = t.h0;
  double* cnt = t.count;
  if (full && t.all_started) {
    for (std::size_t j = 0; j < n; ++j) {
      const double d = hrow[j] - h0[j];
      sh[j] += d;
      sh2[j] += d * d;
    }
    t.full_rows += 1.0;
  } else if (kWide) {
    if (!t.all_started) {
      bool started = true;
      for (std::size_t j = 0; j < n; ++j) started = started && (vrow[j] != 0 || cnt[j] > 0.0);
      t.all_started = started;
    }
    double* valid_row = t.valid_row;
    for (std::size_t j = 0; j < n; ++j) valid_row[j] = vrow[j] != 0 ? 1.0 : 0.0;
#pragma GCC ivdep
    for (std::size_t j = 0; j < n; ++j) {
      const double v = valid_row[j];
      const double c = cnt[j];
      const double h = hrow[j];
      const double first = (c == 0.0 ? 1.0 : 0.0) * v;
      const double base = first != 0.0 ? h : h0[j];
      const double d = h - base;
      const double s1 = sh[j];
      const double s2 = sh2[j];
      h0[j] = base;
      sh[j] = v != 0.0 ? s1 + d : s1;
      sh2[j] = v != 0.0 ? s2 + d * d : s2;
      cnt[j] = c + v;
    }
  } else {
    bool started = true;
    for (std::size_t j = 0; j < n; ++j) {
      started = started && (vrow[j] != 0 || cnt[j] > 0.0);
      if (vrow[j] == 0) continue;
      if (cnt[j] == 0.0) h0[j] = hrow[j];
      const double d = hrow[j] - h0[j];
      sh[j] += d;
      sh2[j] += d * d;
      cnt[j] += 1.0;
    }
    t.all_started = started;
  }
}

/// The complete rows counted for every fibre.
inline void finish_trace_sums(TraceSums& t, std::size_t n) {
  for (std::size_t j = 0; j < n; ++j) t.count[j] += t.full_rows;
}

/// Per fibre from the trace sums: wave height (out.wave_height_mm), mean (sc.mean_h, absolute)
/// and hysteresis (sc.hyst, half the RMS; -1 for a fibre with fewer than 3 samples or an RMS not
/// above `floor_mm`: no wave). Resets the crossing search's state. False if no fibre has a wave.
inline bool wave_estimates(ProfileState& st, double floor_mm) {
  ProfileScratch& sc = st.sc;
  const std::size_t n = st.n;
  sc.mean_h.assign(n, 0.0);
  sc.hyst.assign(n, 0.0);
  sc.prev_r.assign(n, 0.0);
  sc.zero_at.assign(n, 0.0);
  sc.first_cross.assign(n, 0.0);
  sc.last_cross.assign(n, 0.0);
  sc.crossings.assign(n, 0.0);
  sc.state.assign(n, 0.0);
  sc.prev_s2.assign(n, 0.0);
  bool any = false;
  for (std::size_t j = 0; j < n; ++j) {
    st.out.wave_height_mm[j] = 0.0;
    st.out.wavelength_m[j] = 0.0;
    const double m = sc.count[j];
    sc.hyst[j] = -1.0;  // no wave estimate
    if (m < 3) continue;
    const double mean = sc.sum_h[j] / m;
    const double var = std::max(0.0, sc.sum_h2[j] / m - mean * mean);
    const double rms = std::sqrt(var);
    if (!(rms > floor_mm)) continue;
    st.out.wave_height_mm[j] = 2.0 * std::sqrt(2.0) * rms;
    sc.mean_h[j] = sc.h0[j] + mean;
    sc.hyst[j] = 0.5 * rms;
    any = true;
  }
  return any;
}

/// The crossing search's per-fibre state (sc arrays): the previous residual and position (a
/// residual of 0 means "no sample yet": no crossing against it), the last zero (the interval start
/// until the first crossing), the hysteresis state (-1, 0, 1), first and last crossing, count.
struct Crossings {
  const double* mean_h;
  const double* hyst;
  double* prev_r;
  double* prev_s;
  double* zero_at;
  double* state;
  double* first;
  double* last;
  double* count;
};

/// One row of the crossing search: for each fibre whose sample is used (`use` 1; 0 for a lost
/// sample or a fibre without a wave estimate) the mean crossing since its previous sample
/// (interpolated zero) and the hysteresis state machine; the others are left as they are. Without
/// a branch per fibre: events are too frequent (a quarter of the samples of a waving fibre) for a
/// branch to predict them; conditions are 0 / 1 doubles, all of one width, so that the loop
/// vectorises. No two arrays overlap (`ivdep`: the vectoriser need not check).
[[gnu::always_inline]] inline void crossing_row(std::size_t n, double s, const double* hrow,
                                                const double* use, const Crossings& c) {
  const double* mean_h = c.mean_h;
  const double* hyst = c.hyst;
  double* prev_r = c.prev_r;
  double* prev_s = c.prev_s;
  double* zero_at = c.zero_at;
  double* state = c.state;
  double* first = c.first;
  double* last = c.last;
  double* crossings = c.count;
#pragma GCC ivdep
  for (std::size_t j = 0; j < n; ++j) {
    const double u = use[j];
    const double r = hrow[j] - mean_h[j];
    const double pr = prev_r[j];
    const double ps = prev_s[j];
    const double crossed = ((pr < 0.0 ? 1.0 : 0.0) * (r >= 0.0 ? 1.0 : 0.0) +
                            (pr > 0.0 ? 1.0 : 0.0) * (r <= 0.0 ? 1.0 : 0.0)) * u;
    const double zc = ps + (s - ps) * (-pr / (r - pr));  // inf or NaN when not crossed: unused
    const double z = crossed != 0.0 ? zc : zero_at[j];
    const double hy = hyst[j];
    const double st = state[j];
    const double now = (r > hy ? 1.0 : 0.0) - (r < -hy ? 1.0 : 0.0);
    // now * (now - st) > 0 exactly when now != 0 and now != st (values in {-1, 0, 1}).
    const double change = (now * (now - st) > 0.0 ? 1.0 : 0.0) * u;
    // A change from one side to the other is a crossing, half a wavelength from the last.
    const double counted = change * (st != 0.0 ? 1.0 : 0.0);
    first[j] = counted * (crossings[j] == 0.0 ? 1.0 : 0.0) != 0.0 ? z : first[j];
    last[j] = counted != 0.0 ? z : last[j];
    crossings[j] += counted;
    state[j] = change != 0.0 ? now : st;
    zero_at[j] = z;
    prev_r[j] = u != 0.0 ? r : pr;
    prev_s[j] = u != 0.0 ? s : ps;
  }
}

/// crossing_row for the baseline build: two fibres per instruction (SSE2) do not pay for
/// computing every fibre's crossing, so the fibres with an event (a superset of those
/// crossing_row changes) are found in one branch-free loop and taken one by one. The same
/// operations, so the same bits.
[[gnu::always_inline]] inline void crossing_row_events(std::size_t n, double s, const double* hrow,
                                                       const double* use, double* events,
                                                       const Crossings& c) {
  const double* mean_h = c.mean_h;
  const double* hyst = c.hyst;
  double* prev_r = c.prev_r;
  double* prev_s = c.prev_s;
  double* zero_at = c.zero_at;
  double* state = c.state;
  double* crossings = c.count;
  for (std::size_t j = 0; j < n; ++j) {
    const double r = hrow[j] - mean_h[j];
    const double pr = prev_r[j];
    // The crossing condition of crossing_row, exactly.
    const double cross = (pr < 0.0 ? 1.0 : 0.0) * (r >= 0.0 ? 1.0 : 0.0) +
                         (pr > 0.0 ? 1.0 : 0.0) * (r <= 0.0 ? 1.0 : 0.0);
    const double now = (r > hyst[j] ? 1.0 : 0.0) - (r < -hyst[j] ? 1.0 : 0.0);
    events[j] = (cross + now * (now - state[j])) * use[j];
  }
  for (std::size_t j = 0; j < n; ++j) {
    if (events[j] == 0.0) continue;
    const double r = hrow[j] - mean_h[j];
    const double pr = prev_r[j];
    if ((pr < 0.0 && r >= 0.0) || (pr > 0.0 && r <= 0.0))
      zero_at[j] = prev_s[j] + (s - prev_s[j]) * (-pr / (r - pr));
    const double now = (r > hyst[j] ? 1.0 : 0.0) - (r < -hyst[j] ? 1.0 : 0.0);
    if (now != 0.0 && now != state[j]) {
      if (state[j] != 0.0) {
        if (crossings[j] == 0.0) c.first[j] = zero_at[j];
        c.last[j] = zero_at[j];
        crossings[j] += 1.0;
      }
      state[j] = now;
    }
  }
  for (std::size_t j = 0; j < n; ++j) {
    const double r = hrow[j] - mean_h[j];  // (outside the select, so that the loop vectorises)
    const double pr = prev_r[j];
    const double ps = prev_s[j];
    prev_r[j] = use[j] != 0.0 ? r : pr;
    prev_s[j] = use[j] != 0.0 ? s : ps;
  }
}

/// The crossing search over the rows inside [a, b], all fibres at once, and each fibre's
/// wavelength (out.wavelength_m; 0 with fewer than two crossings). `sc.row_full` must mark the
/// complete rows, and wave_estimates must have run.
template <bool kWide>
[[gnu::always_inline]] inline void wavelengths(ProfileState& st) {
  ProfileScratch& sc = st.sc;
  const std::size_t n = st.n;
  const double a = st.a, b = st.b;
  std::fill(sc.zero_at.begin(), sc.zero_at.end(), a);
  const Crossings c{sc.mean_h.data(), sc.hyst.data(), sc.prev_r.data(), sc.prev_s2.data(),
                    sc.zero_at.data(), sc.state.data(), sc.first_cross.data(),
                    sc.last_cross.data(), sc.crossings.data()};
  sc.active.resize(n);
  sc.use.resize(n);
  sc.events.resize(n);
  double* active = sc.active.data();
  for (std::size_t j = 0; j < n; ++j) active[j] = c.hyst[j] >= 0.0 ? 1.0 : 0.0;
  for (std::size_t i = 0; i < st.f; ++i) {
    const double s = st.w.frames[i].s_m;
    if (s < a || s > b) continue;
    const double* hrow = st.w.heights_mm.data() + i * n;
    const std::uint8_t* vrow = st.w.valid.data() + i * n;
    const double* use = active;
    if (sc.row_full[i] == 0) {  // lost samples: those are not used
      for (std::size_t j = 0; j < n; ++j) sc.use[j] = vrow[j] != 0 ? active[j] : 0.0;
      use = sc.use.data();
    }
    if constexpr (kWide) {
      crossing_row(n, s, hrow, use, c);
    } else {
      crossing_row_events(n, s, hrow, use, sc.events.data(), c);
    }
  }
  for (std::size_t j = 0; j < n; ++j)
    if (c.count[j] >= 2.0) st.out.wavelength_m[j] = 2.0 * (c.last[j] - c.first[j]) / (c.count[j] - 1.0);
}

/// Steepness (eq. 2) of each valid fibre from its wave; an invalid fibre has no wave. With less
/// than a wave between crossings: the steepness of the sinusoid with the fibre's elongation,
/// S = (200 / pi) sqrt(dL / L) (from dL / L = (pi H / 2 lambda)^2), and the wavelength that goes
/// with H.
inline void steepness(ProfileState& st) {
  FlatnessProfile& out = st.out;
  const double* excess = st.sc.excess_m.data();
  const double* fok = st.sc.ok_d.data();
  const double covered = st.covered_m;
  for (std::size_t j = 0; j < st.n; ++j) {
    if (fok[j] == 0) {
      out.wave_height_mm[j] = 0.0;
      out.wavelength_m[j] = 0.0;
      continue;
    }
    const double hh = out.wave_height_mm[j];
    const double lambda = out.wavelength_m[j];
    if (lambda > 0.0) {
      out.steepness_pct[j] = 100.0 * (hh * 1e-3) / lambda;
    } else if (hh > 0.0 && covered > 0.0 && excess[j] > 0.0) {
      const double e = excess[j] / covered;
      out.steepness_pct[j] = (200.0 / kPi) * std::sqrt(e);
      out.wavelength_m[j] = kPi * (hh * 1e-3) / (2.0 * std::sqrt(e));
    }
  }
}

/// The pass (after eq. (9)): wave height, wavelength and steepness of every fibre.
template <bool kWide>
[[gnu::always_inline]] inline void waves(ProfileState& st) {
  if (wave_estimates(st, st.params.wave_floor_mm)) wavelengths<kWide>(st);
  steepness(st);
}

}  // namespace flatsight::flatness::profile
