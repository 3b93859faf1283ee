#include "flatsight/flatness/integration.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace flatsight::flatness {

namespace {

bool fail(std::string* error, const char* what) {
  if (error != nullptr) *error = what;
  return false;
}

bool finite_positive(double v) { return std::isfinite(v) && v > 0.0; }

// Length of [lo, hi] inside [a, b].
double clip_len(double lo, double hi, double a, double b) {
  const double l = std::max(lo, a);
  const double h = std::min(hi, b);
  return h > l ? h - l : 0.0;
}

constexpr double kMinAdvanceM = 1e-9;  // below this the strip has not moved (standstill)
// Positions are sums of many small steps: a frame this close to an interval end reaches it.
constexpr double kReachM = 1e-9;
constexpr double kPi = 3.14159265358979323846;

// How far the material under the line lags the line's position on the fibre of a row that lags
// most, m: max(0, max over valid fibres of k_tan * h) with k_tan in m per mm (see laser_tan). A row
// at s has shown the material up to b on every fibre once s - lag >= b.
double material_lag_m(const double* heights_mm, const std::uint8_t* valid, std::size_t n, double k_tan) {
  if (k_tan == 0.0) return 0.0;
  double lag = 0.0;
  for (std::size_t j = 0; j < n; ++j)
    if (valid[j] != 0) lag = std::max(lag, k_tan * heights_mm[j]);
  return lag;
}


// The strip's head (w.strip_start) or tail (w.strip_end): each fibre's trace starts (ends) where
// its own first (last) sample lit the strip -- up to a frame spacing apart, and with an oblique
// laser up to k_tan * h behind the line. Integrating each from there would compare fibres over
// different material (a fibre held flat over what the others measured), so the interval starts
// at the latest of those starts (ends at the earliest end): `x` (a or b) moved inward. Fibres
// first (last) seen more than `gap` from the data's end are left out here (eq. (9) makes them
// invalid). `seen` is scratch (n bytes).
double common_end(const FrameWindow& w, bool at_start, double k_tan, double gap, double x,
                  std::vector<std::uint8_t>& seen) {
  const std::size_t n = static_cast<std::size_t>(w.fibre_count);
  const std::size_t f = w.frames.size();
  if (!(at_start ? w.strip_start : w.strip_end) || f == 0 || n == 0) return x;
  const double* h = w.heights_mm.data();
  const std::uint8_t* v = w.valid.data();
  auto any_valid = [&](std::size_t i) {
    return std::any_of(v + i * n, v + (i + 1) * n, [](std::uint8_t c) { return c != 0; });
  };
  // Rows from the data's end inward: i = edge, edge + step, ...
  std::size_t edge = at_start ? 0 : f - 1;
  const std::ptrdiff_t step = at_start ? 1 : -1;
  while (!any_valid(edge)) {
    if (edge == (at_start ? f - 1 : 0)) return x;
    edge = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(edge) + step);
  }
  seen.assign(n, 0);
  const double s_edge = w.frames[edge].s_m;
  for (auto i = static_cast<std::ptrdiff_t>(edge);
       i >= 0 && i < static_cast<std::ptrdiff_t>(f) && std::fabs(w.frames[static_cast<std::size_t>(i)].s_m - s_edge) <= gap;
       i += step) {
    const std::size_t r = static_cast<std::size_t>(i);
    for (std::size_t j = 0; j < n; ++j) {
      if (seen[j] != 0 || v[r * n + j] == 0) continue;
      seen[j] = 1;
      const double m = w.frames[r].s_m - k_tan * h[r * n + j];
      x = at_start ? std::max(x, m) : std::min(x, m);
    }
  }
  return x;
}

}  // namespace

bool IntegrationParams::validate(std::string* error) const {
  if (fibre_count < 1 || fibre_count > 1024) return fail(error, "fibre_count: expected 1..1024");
  if (!(interval_m > 0.0 && interval_m <= 1000.0)) return fail(error, "interval_m: expected (0, 1000] m");
  if (!(overlap >= 0.0 && overlap <= 0.95)) return fail(error, "overlap: expected a fraction in [0, 0.95]");
  if (reference != ReferenceFibre::kShortest && reference != ReferenceFibre::kCentre &&
      reference != ReferenceFibre::kMean)
    return fail(error, "reference: expected shortest, centre or mean");
  if (!finite_positive(max_gap_m)) return fail(error, "max_gap_m: expected a finite value > 0 m");
  if (!(min_coverage >= 0.0 && min_coverage <= 1.0)) return fail(error, "min_coverage: expected [0, 1]");
  if (!(min_valid_fibre_fraction >= 0.0 && min_valid_fibre_fraction <= 1.0))
    return fail(error, "min_valid_fibre_fraction: expected [0, 1]");
  if (speed_wait_ns < 0) return fail(error, "speed_wait_ns: expected >= 0");
  if (max_speed_age_ns <= 0) return fail(error, "max_speed_age_ns: expected > 0");
  if (!finite_positive(max_speed_mps)) return fail(error, "max_speed_mps: expected a finite value > 0");
  if (!(wave_floor_mm >= 0.0) || !std::isfinite(wave_floor_mm))
    return fail(error, "wave_floor_mm: expected a finite value >= 0");
  if (max_frames_per_interval < 4) return fail(error, "max_frames_per_interval: expected >= 4");
  if (!(std::fabs(laser_tan) <= 10.0)) return fail(error, "laser_tan: expected a finite value in [-10, 10]");
  if (!(trace_despike_mm >= 0.0) || !std::isfinite(trace_despike_mm))
    return fail(error, "trace_despike_mm: expected a finite value >= 0");
  if (rigid_min_fibres < 2) return fail(error, "rigid_min_fibres: expected an integer >= 2");
  if (!(rigid_match_mm > 0.0) || !std::isfinite(rigid_match_mm))
    return fail(error, "rigid_match_mm: expected a finite value > 0");
  if (!(rigid_max_mm > 0.0) || !std::isfinite(rigid_max_mm))
    return fail(error, "rigid_max_mm: expected a finite value > 0");
  if (!(rigid_gate > 0.0 && rigid_gate <= 1.0)) return fail(error, "rigid_gate: expected (0, 1]");
  return shape.validate(error);
}

// ---------------------------------------------------------------------------------------------
// compute_profile

namespace {

// One row of the crossing search of wave_of_traces: for each fibre whose sample is used
// (`use` 1; 0 for a lost sample or a fibre without a wave estimate) the mean crossing since its
// previous sample (interpolated zero) and the hysteresis state machine; the others are left as
// they are. Without a branch per fibre: events are too frequent (a quarter of the samples of a
// waving fibre) for a branch to predict them; conditions are 0 / 1 doubles, all of one width, so
// that the loop vectorises. No two arrays overlap (`ivdep`: the vectoriser need not check).
[[gnu::always_inline]] inline void crossing_row(std::size_t n, double s, const double* hrow,
                                                const double* mean_h, const double* hyst,
                                                const double* use, double* prev_r,
                                                double* prev_s, double* zero_at, double* state,
                                                double* first, double* last, double* crossings) {
#pragma GCC ivdep
  for (std::size_t j = 0; j < n; ++j) {
    const double u = use[j];
    const double r = hrow[j] - mean_h[j];
    const double pr = prev_r[j];
    const double ps = prev_s[j];
    // A previous residual of 0 means "no sample yet": no crossing against it.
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

// Wave height (peak-to-peak, mm) and wavelength (m) of each fibre's height trace inside [a, b]
// (its valid samples), from the sums gathered by the eq. (9) pass. The trace's mean is removed
// (not a fitted line: over whole wavelengths a sinusoid correlates with a ramp, and a fitted slope
// would eat part of the wave); H = 2 sqrt(2) RMS (exact for a sinusoid and far less sensitive to
// one bad sample than max - min); lambda from the crossings of the trace through its mean, with a
// hysteresis of half the RMS so that noise does not add crossings: consecutive crossings are half
// a wavelength apart. One pass over the rows, all fibres at once. `sc.row_full` must mark the
// complete rows of `w.valid` (mark_full_rows).
template <bool kWide>
[[gnu::always_inline]] inline void wave_of_traces(const FrameWindow& w, double a, double b,
                                                  double floor_mm, ProfileScratch& sc,
                                                  FlatnessProfile& out) {
  const std::size_t n = static_cast<std::size_t>(w.fibre_count);
  const std::size_t f = w.frames.size();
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
    out.wave_height_mm[j] = 0.0;
    out.wavelength_m[j] = 0.0;
    const double m = sc.count[j];
    if (m < 3) {
      sc.hyst[j] = -1.0;  // no wave estimate
      continue;
    }
    const double mean = sc.sum_h[j] / m;
    const double var = std::max(0.0, sc.sum_h2[j] / m - mean * mean);
    const double rms = std::sqrt(var);
    if (!(rms > floor_mm)) {
      sc.hyst[j] = -1.0;
      continue;
    }
    out.wave_height_mm[j] = 2.0 * std::sqrt(2.0) * rms;
    sc.mean_h[j] = sc.h0[j] + mean;
    sc.hyst[j] = 0.5 * rms;
    any = true;
  }
  if (!any) return;
  // Until a fibre's first crossing is seen its "last zero" is the interval start; a previous
  // residual of 0 means "no sample yet" (no crossing can be detected against it).
  std::fill(sc.zero_at.begin(), sc.zero_at.end(), a);
  const double* mean_h = sc.mean_h.data();
  const double* hyst = sc.hyst.data();
  double* prev_r = sc.prev_r.data();
  double* prev_s = sc.prev_s2.data();
  double* zero_at = sc.zero_at.data();
  double* state = sc.state.data();
  sc.active.resize(n);
  sc.use.resize(n);
  sc.events.resize(n);
  double* active = sc.active.data();
  for (std::size_t j = 0; j < n; ++j) active[j] = hyst[j] >= 0.0 ? 1.0 : 0.0;
  for (std::size_t i = 0; i < f; ++i) {
    const double s = w.frames[i].s_m;
    if (s < a || s > b) continue;
    const double* hrow = w.heights_mm.data() + i * n;
    const std::uint8_t* vrow = w.valid.data() + i * n;
    const double* use = active;
    if (sc.row_full[i] == 0) {  // lost samples: those are not used
      for (std::size_t j = 0; j < n; ++j) sc.use[j] = vrow[j] != 0 ? active[j] : 0.0;
      use = sc.use.data();
    }
    if constexpr (kWide) {
      crossing_row(n, s, hrow, mean_h, hyst, use, prev_r, prev_s, zero_at, state,
                   sc.first_cross.data(), sc.last_cross.data(), sc.crossings.data());
    } else {
      // Two fibres per instruction (SSE2) do not pay for computing every fibre's crossing: find
      // the fibres with an event (a superset of those crossing_row changes) in one branch-free
      // pass, then take those one by one. The same operations, so the same bits.
      double* events = sc.events.data();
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
        // crossing_row for fibre j alone, as branches.
        const double r = hrow[j] - mean_h[j];
        const double pr = prev_r[j];
        if ((pr < 0.0 && r >= 0.0) || (pr > 0.0 && r <= 0.0))
          zero_at[j] = prev_s[j] + (s - prev_s[j]) * (-pr / (r - pr));
        const double now = (r > hyst[j] ? 1.0 : 0.0) - (r < -hyst[j] ? 1.0 : 0.0);
        if (now != 0.0 && now != state[j]) {
          if (state[j] != 0.0) {
            if (sc.crossings[j] == 0.0) sc.first_cross[j] = zero_at[j];
            sc.last_cross[j] = zero_at[j];
            sc.crossings[j] += 1.0;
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
  }
  for (std::size_t j = 0; j < n; ++j)
    if (sc.crossings[j] >= 2.0)
      out.wavelength_m[j] = 2.0 * (sc.last_cross[j] - sc.first_cross[j]) / (sc.crossings[j] - 1.0);
}

// The rigid vertical motion of the whole strip over the window's rows (flutter): the mean trace
// of the fibres that are flat over [a, b] (see IntegrationParams::rigid_motion_compensation).
// On success `sc.corrected` holds the heights minus that trace (row-major like the window),
// `out.rigid_*` say what was removed, and true is returned; false leaves the heights as they are.
// `sc.row_full` must mark the complete rows of `w.valid` (mark_full_rows).
template <bool kWide>
[[gnu::always_inline]] inline bool remove_rigid_motion(const FrameWindow& w, double a, double b,
                                                       const IntegrationParams& params,
                                                       ProfileScratch& sc, FlatnessProfile& out) {
  const std::size_t n = static_cast<std::size_t>(w.fibre_count);
  const std::size_t f = w.frames.size();
  const double* h = w.heights_mm.data();
  const std::uint8_t* v = w.valid.data();
  const auto need = static_cast<std::size_t>(params.rigid_min_fibres);
  if (n < 2 || n < need) return false;
  // The rows inside [a, b] (records are sorted by s).
  std::size_t i0 = 0;
  while (i0 < f && w.frames[i0].s_m < a) ++i0;
  std::size_t i1 = i0;
  while (i1 < f && w.frames[i1].s_m <= b) ++i1;
  const std::size_t rows_in = i1 - i0;
  if (rows_in < 4) return false;
  // Sums over the rows of x[j] = row[j] - row[ref(j)] for every j at once: ref(j) = j + 1
  // (neighbours) or a fixed fibre; `ref` < 0 means x = row. Complete rows take a loop the compiler
  // vectorises; a sample counts where both ends are valid. Values are mm of heights, so the
  // one-pass variance loses nothing that matters (|x| < 1e3, variances > 1e-6 mm^2).
  // (Inlined so that each build of compute_profile has its own copy.)
  auto accumulate = [&](std::ptrdiff_t ref, std::size_t count) __attribute__((always_inline)) {
    sc.pair_sum.assign(count, 0.0);
    sc.pair_sum2.assign(count, 0.0);
    sc.pair_count.assign(count, 0.0);
    sc.valid_row.resize(n);
    double* s1 = sc.pair_sum.data();
    double* s2 = sc.pair_sum2.data();
    double* c = sc.pair_count.data();
    double* vd = sc.valid_row.data();
    double full_rows = 0.0;  // complete rows count for every fibre: added to c at the end
    for (std::size_t i = i0; i < i1; ++i) {
      const double* row = h + i * n;
      const std::uint8_t* vr = v + i * n;
      const bool full = sc.row_full[i] != 0;
      if (kWide && !full) {
        // Without a branch per fibre: a sample adds where both ends are valid (selects, so the
        // same bits as the loops below).
        if (ref >= 0 && vr[ref] == 0) continue;
        for (std::size_t j = 0; j < n; ++j) vd[j] = vr[j] != 0 ? 1.0 : 0.0;
        const double base = ref >= 0 ? row[ref] : 0.0;
        const std::size_t step = ref == -2 ? 1 : 0;  // the other end: the neighbour or the base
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
        continue;
      }
      if (ref == -2) {  // neighbours
        if (full) {
          full_rows += 1.0;
          for (std::size_t j = 0; j < count; ++j) {
            const double x = row[j] - row[j + 1];
            s1[j] += x;
            s2[j] += x * x;
          }
        } else {
          for (std::size_t j = 0; j < count; ++j) {
            if (vr[j] == 0 || vr[j + 1] == 0) continue;
            const double x = row[j] - row[j + 1];
            s1[j] += x;
            s2[j] += x * x;
            c[j] += 1.0;
          }
        }
        continue;
      }
      const double base = ref >= 0 ? row[ref] : 0.0;
      if (ref >= 0 && vr[ref] == 0) continue;
      if (full) {
        full_rows += 1.0;
        for (std::size_t j = 0; j < count; ++j) {
          const double x = row[j] - base;
          s1[j] += x;
          s2[j] += x * x;
        }
      } else {
        for (std::size_t j = 0; j < count; ++j) {
          if (vr[j] == 0) continue;
          const double x = row[j] - base;
          s1[j] += x;
          s2[j] += x * x;
          c[j] += 1.0;
        }
      }
    }
    for (std::size_t j = 0; j < count; ++j) c[j] += full_rows;
  };
  // Variance of the accumulated x[j]; -1 with fewer than half the rows (too few to judge).
  auto variance = [&](std::size_t j) {
    const double m = sc.pair_count[j];
    if (2.0 * m < static_cast<double>(rows_in) || m < 3.0) return -1.0;
    const double mean = sc.pair_sum[j] / m;
    return std::max(0.0, sc.pair_sum2[j] / m - mean * mean);
  };
  // Each fibre's trace: its mean (for the reference trace below) and variance.
  accumulate(-1, n);
  sc.trace_var.resize(n);
  sc.mean_h.resize(n);
  sc.sorted_var.clear();
  for (std::size_t j = 0; j < n; ++j) {
    sc.trace_var[j] = variance(j);
    sc.mean_h[j] = sc.pair_count[j] > 0.0 ? sc.pair_sum[j] / sc.pair_count[j] : 0.0;
    if (sc.trace_var[j] >= 0.0) sc.sorted_var.push_back(sc.trace_var[j]);
  }
  if (sc.sorted_var.size() < need) return false;
  // Flat fibres all carry the same trace, the rigid motion. The seed is the quietest fibre that a
  // neighbour agrees with (within `rigid_match_mm`); the flat set is every fibre that agrees with
  // the seed.
  const double tol = params.rigid_match_mm * params.rigid_match_mm;
  accumulate(-2, n - 1);
  std::size_t seed = n;
  for (std::size_t j = 0; j < n; ++j) {
    if (sc.trace_var[j] < 0.0 || (seed < n && sc.trace_var[j] >= sc.trace_var[seed])) continue;
    const double left = j > 0 ? variance(j - 1) : -1.0;
    const double right = j + 1 < n ? variance(j) : -1.0;
    if ((left >= 0.0 && left <= tol) || (right >= 0.0 && right <= tol)) seed = j;
  }
  if (seed == n) return false;
  accumulate(static_cast<std::ptrdiff_t>(seed), n);
  sc.trace_ok.assign(n, 0);
  std::size_t quiet = 0;
  double quiet_var = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double dv = variance(k);
    if (sc.trace_var[k] < 0.0 || dv < 0.0 || dv > tol) continue;
    sc.trace_ok[k] = 1;
    quiet_var += sc.trace_var[k];
    ++quiet;
  }
  if (quiet < need) return false;
  quiet_var /= static_cast<double>(quiet);
  // A strip that waves everywhere alike (a herringbone) has no flat part to take as reference.
  auto high = sc.sorted_var.begin() + static_cast<std::ptrdiff_t>((sc.sorted_var.size() * 9) / 10);
  std::nth_element(sc.sorted_var.begin(), high, sc.sorted_var.end());
  if (!(quiet_var < params.rigid_gate * *high)) return false;
  // Rigid motion is small; a run whose common trace is larger is a wave shared by neighbours.
  if (!(quiet_var <= params.rigid_max_mm * params.rigid_max_mm)) return false;
  // The flat fibres' mean trace, each fibre relative to its own mean over [a, b]; rows where no
  // flat fibre is valid take the trace interpolated from the nearest rows that have it.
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
  std::size_t last = f;
  for (std::size_t i = 0; i < f; ++i) {
    if (std::isnan(sc.trace[i])) continue;
    if (last == f) {
      for (std::size_t k = 0; k < i; ++k) sc.trace[k] = sc.trace[i];
    } else if (i > last + 1) {
      for (std::size_t k = last + 1; k < i; ++k) {
        const double t = static_cast<double>(k - last) / static_cast<double>(i - last);
        sc.trace[k] = sc.trace[last] + t * (sc.trace[i] - sc.trace[last]);
      }
    }
    last = i;
  }
  if (last == f) return false;
  for (std::size_t k = last + 1; k < f; ++k) sc.trace[k] = sc.trace[last];
  sc.corrected.resize(f * n);
  double sq = 0.0;
  for (std::size_t i = 0; i < f; ++i) {
    const double t = sc.trace[i];
    const double* hr = h + i * n;
    double* cr = sc.corrected.data() + i * n;
    for (std::size_t j = 0; j < n; ++j) cr[j] = hr[j] - t;
    if (i >= i0 && i < i1) sq += t * t;
  }
  out.rigid_motion_mm = std::sqrt(sq / static_cast<double>(rows_in));
  out.rigid_reference_fibres = static_cast<std::uint32_t>(quiet);
  return true;
}

// Whether each row of the window is complete (every fibre valid): row_full[i] = 1 or 0.
inline void mark_full_rows(const FrameWindow& w, std::vector<std::uint8_t>& row_full) {
  const std::size_t n = static_cast<std::size_t>(w.fibre_count);
  const std::size_t f = w.frames.size();
  row_full.resize(f);
  for (std::size_t i = 0; i < f; ++i)
    row_full[i] = std::memchr(w.valid.data() + i * n, 0, n) == nullptr ? 1 : 0;
}

// The body of compute_profile, inlined into each of its builds below. kWide: the x86-64-v3 build,
// whose per-fibre loops compute every fibre without a branch (four per instruction); the baseline
// (two per instruction) keeps a branch where computing every fibre costs more. Both variants do
// the same operations on the fibres they change, so they give the same bits.
template <bool kWide>
[[gnu::always_inline]] inline void profile_body(const FrameWindow& window, std::uint32_t interval,
                                                double a, double b, const IntegrationParams& params,
                                                ProfileScratch& scratch, FlatnessProfile& out) {
  FrameWindow w = window;  // spans only: the heights are swapped for corrected ones below
  const std::size_t n = static_cast<std::size_t>(std::max(w.fibre_count, 0));
  const std::size_t f = w.frames.size();
  out.interval = interval;
  out.start_m = a;
  out.end_m = b;
  out.reference = params.reference;
  out.reference_fibre = -1;
  out.reference_length_m = 0.0;
  out.integrated_length_m = 0.0;
  out.length_m.assign(n, 0.0);
  out.iunits.assign(n, 0.0);
  out.steepness_pct.assign(n, 0.0);
  out.wave_height_mm.assign(n, 0.0);
  out.wavelength_m.assign(n, 0.0);
  out.fibre_valid.assign(n, 0);
  out.fibre_x_mm.clear();
  out.shape_residual_iu = 0.0;
  out.defect = DefectClass::kUnknown;
  out.defect_score = 0.0;
  out.max_iunits = 0.0;
  out.range_iunits = 0.0;
  out.start_stamp_ns = 0;
  out.end_stamp_ns = 0;
  ProfileQuality& q = out.quality;
  q = ProfileQuality{};
  const bool sizes_ok = n > 0 && w.heights_mm.size() == f * n && w.valid.size() == f * n &&
                        (w.fibre_x_mm.empty() || w.fibre_x_mm.size() == f * n);
  if (!sizes_ok || f == 0 || !(b > a)) {
    q.flags |= quality_flags::kIntervalInvalid;
    out.shape_coefficients.assign(static_cast<std::size_t>(params.shape.polynomial_degree), 0.0);
    out.zone_iunits.assign(static_cast<std::size_t>(params.shape.zone_count), 0.0);
    return;
  }
  out.rigid_motion_mm = 0.0;
  out.rigid_reference_fibres = 0;
  // Complete rows of the window as measured; updated below if false points are left out. Every
  // pass over the rows reads it instead of scanning the validity again.
  mark_full_rows(w, scratch.row_full);
  if (params.rigid_motion_compensation && remove_rigid_motion<kWide>(w, a, b, params, scratch, out)) {
    w.heights_mm = std::span<const double>(scratch.corrected.data(), scratch.corrected.size());
  }
  // A sample far from the mean of its two neighbours in time, which agree with each other, is a
  // false stripe point (a streak or a reflection linked into the stripe): left out (bridged). The
  // window's first and last rows have neighbours on one side only in it: a sample there is false
  // when it is far from the straight line through its next two samples inward and those agree.
  // Those rows are judged in every window that holds them, since each window integrates the
  // stretch from its first row to its interval's start and from its end to its last row: a false
  // point there, left out only in the neighbouring window where it is an inner row, would add its
  // height step to this one.
  if (params.trace_despike_mm > 0.0 && f >= 3) {
    const double* hh = w.heights_mm.data();
    const std::uint8_t* vv = w.valid.data();
    const double tol = params.trace_despike_mm;
    // ... and more than kGuard times the difference of its neighbours, so that no wave is cut: on
    // a sinusoid sampled k dx radians apart that ratio is about (k dx / 4) |tan phase|, which
    // passes 1.5 only within a few degrees of a crest, where the sample is within `tol` of its
    // neighbours' mean anyway (a 500 I-unit wave of 0.7 m at 20 frames per metre: 1.6 mm). A
    // false point next to a step of the stripe (a weak laser line picked at a secondary peak for
    // a few frames) is still left out at 1.5; at 3 it was not.
    constexpr double kGuard = 1.5;
    std::uint8_t* dv = nullptr;  // a copy of the validity, made at the first false point
    auto drop = [&](std::size_t c) {
      if (dv == nullptr) {
        scratch.despiked.assign(w.valid.begin(), w.valid.end());
        dv = scratch.despiked.data();
      }
      dv[c] = 0;
      ++q.points_despiked;
    };
    // The nearest valid sample of fibre j before (step -1) or after (+1) row i, within
    // kDespikeReach rows; f if none. False points come in clusters that lose their neighbours.
    constexpr std::size_t kDespikeReach = 3;
    auto nearest = [&](std::size_t i, std::size_t j, int step) {
      for (std::size_t k = 1; k <= kDespikeReach; ++k) {
        if (step < 0 ? i < k : i + k >= f) break;
        const std::size_t r = step < 0 ? i - k : i + k;
        if (vv[r * n + j] != 0) return r;
      }
      return f;
    };
    const std::uint8_t* full = scratch.row_full.data();  // before the false points are left out
    for (std::size_t i = 1; i + 1 < f; ++i) {
      if (kWide && full[i - 1] != 0 && full[i] != 0 && full[i + 1] != 0) {
        // Three complete rows (the common case): whether row i has a false point, in a loop
        // without a branch per fibre, and each fibre looked at only when it has. (GCC 12
        // vectorises this loop for x86-64-v3 only; in the baseline build it would cost more than
        // it saves.)
        const double* h0 = hh + (i - 1) * n;
        const double* h1 = hh + i * n;
        const double* h2 = hh + (i + 1) * n;
        std::uint64_t hits = 0;
        for (std::size_t j = 0; j < n; ++j) {
          const double d = std::fabs(h1[j] - 0.5 * (h0[j] + h2[j]));
          hits |= static_cast<std::uint64_t>((d > tol) & (d > kGuard * std::fabs(h2[j] - h0[j])));
        }
        if (hits == 0) continue;
      }
      for (std::size_t j = 0; j < n; ++j) {
        const std::size_t c = i * n + j;
        if (vv[c] == 0) continue;
        if (vv[c - n] != 0 && vv[c + n] != 0) {
          const double d = std::fabs(hh[c] - 0.5 * (hh[c - n] + hh[c + n]));
          if (d > tol && d > kGuard * std::fabs(hh[c + n] - hh[c - n])) drop(c);
          continue;
        }
        // A neighbour is missing: the nearest valid ones, interpolated to row i.
        const std::size_t p = nearest(i, j, -1), q2 = nearest(i, j, +1);
        if (p == f || q2 == f) continue;
        const double t = static_cast<double>(i - p) / static_cast<double>(q2 - p);
        const double hp = hh[p * n + j], hq = hh[q2 * n + j];
        const double d = std::fabs(hh[c] - (hp + t * (hq - hp)));
        if (d > tol && d > kGuard * std::fabs(hq - hp)) drop(c);
      }
    }
    // One-sided: row r against the line through its neighbour `near` and the next one `far`. A
    // lone false point of height e is e off that line, as it is off its neighbours' mean above;
    // a wave is its whole second difference off it, twice what it is off the mean, so the
    // threshold is twice `tol` (a 500 I-unit wave of 0.7 m at 20 frames per metre: 3.0 mm), and
    // the guard on the neighbours' difference over two rows above is twice it over one here.
    auto ends = [&](std::size_t r, std::size_t near, std::size_t far) {
      for (std::size_t j = 0; j < n; ++j) {
        const std::size_t c = r * n + j, c1 = near * n + j, c2 = far * n + j;
        if (vv[c] == 0 || vv[c1] == 0 || vv[c2] == 0) continue;
        const double d = std::fabs(hh[c] - (2.0 * hh[c1] - hh[c2]));
        if (d > 2.0 * tol && d > 2.0 * kGuard * std::fabs(hh[c1] - hh[c2])) drop(c);
      }
    };
    ends(0, 1, 2);
    ends(f - 1, f - 2, f - 3);
    if (dv != nullptr) {
      w.valid = std::span<const std::uint8_t>(scratch.despiked.data(), scratch.despiked.size());
      mark_full_rows(w, scratch.row_full);
    }
  }
  // At the strip's head and tail: only the material every fibre was measured on, false points left out
  // (coverage stays relative to the interval asked for).
  const double nominal_length = b - a;
  a = std::min(b, common_end(w, true, params.laser_tan * 1e-3, params.max_gap_m, a, scratch.have_prev));
  b = std::max(a, common_end(w, false, params.laser_tan * 1e-3, params.max_gap_m, b, scratch.have_prev));
  out.start_m = a;
  out.end_m = b;
  if (!(b > a)) {
    q.flags |= quality_flags::kIntervalInvalid;
    out.shape_coefficients.assign(static_cast<std::size_t>(params.shape.polynomial_degree), 0.0);
    out.zone_iunits.assign(static_cast<std::size_t>(params.shape.zone_count), 0.0);
    return;
  }
  const FrameRecord* fr = w.frames.data();

  // Time at the interval ends (interpolated between the frames around them).
  auto stamp_at = [&](double s) -> std::int64_t {
    std::size_t i = 0;
    while (i + 1 < f && fr[i + 1].s_m < s) ++i;
    if (i + 1 >= f || !(fr[i + 1].s_m > fr[i].s_m)) return fr[i].stamp_ns;
    const double t = (s - fr[i].s_m) / (fr[i + 1].s_m - fr[i].s_m);
    return fr[i].stamp_ns + static_cast<std::int64_t>(std::llround(
                                t * static_cast<double>(fr[i + 1].stamp_ns - fr[i].stamp_ns)));
  };
  out.start_stamp_ns = stamp_at(a);
  out.end_stamp_ns = stamp_at(b);

  // Frame-level bookkeeping: faults of the stretches inside the interval, holes, coverage.
  const double span = clip_len(fr[0].s_m, fr[f - 1].s_m, a, b);
  double hole_len = 0.0;
  for (std::size_t i = 0; i < f; ++i) {
    if (fr[i].s_m >= a && fr[i].s_m <= b) ++q.frames;
    if (i == 0) continue;
    const double len = clip_len(fr[i - 1].s_m, fr[i].s_m, a, b);
    if (!(len > 0.0)) continue;
    q.flags |= fr[i].flags;
    q.frames_missing += fr[i].frames_missing;
    q.frames_rejected += fr[i].frames_rejected;
    q.frames_standstill += fr[i].frames_standstill;
    q.speed_samples_rejected += fr[i].speed_rejected;
    q.frames_speed_zero += fr[i].speed_zero;
    q.frames_speed_missing += fr[i].speed_missing ? 1U : 0U;
    if (fr[i].hole_before) {
      hole_len += len;
      ++q.holes;
    }
  }
  const double covered = std::max(0.0, span - hole_len);
  out.integrated_length_m = covered;
  q.coverage = covered / nominal_length;

  // Eq. (9), frame by frame over all fibres at once (rows are contiguous, so the common case --
  // two consecutive complete frames -- is one tight loop over the fibres), piece by piece
  // between holes. Per fibre: the last valid sample (prev_*), the accumulated excess over the
  // flat length, whether the fibre is still valid, and how many samples were bridged. All of it in
  // doubles (flags 0 / 1, counts and row indices exact), so that every per-fibre loop is of one
  // width and vectorises; fibre_ok and interpolated are written out at the end.
  scratch.excess_m.assign(n, 0.0);
  scratch.ok_d.assign(n, covered > 0.0 ? 1.0 : 0.0);
  scratch.interpolated_d.assign(n, 0.0);
  scratch.prev_s.assign(n, 0.0);
  scratch.prev_h.assign(n, 0.0);
  scratch.prev_i_d.assign(n, 0.0);
  scratch.have_prev_d.assign(n, 0.0);
  scratch.valid_row.resize(n);
  scratch.sum_h.assign(n, 0.0);
  scratch.sum_h2.assign(n, 0.0);
  scratch.h0.assign(n, 0.0);
  scratch.count.assign(n, 0.0);
  double* excess = scratch.excess_m.data();
  double* fok = scratch.ok_d.data();
  double* interp = scratch.interpolated_d.data();
  double* prev_s = scratch.prev_s.data();
  double* prev_h = scratch.prev_h.data();
  double* prev_i = scratch.prev_i_d.data();
  double* have_prev = scratch.have_prev_d.data();
  double* valid_row = scratch.valid_row.data();
  const double* heights = w.heights_mm.data();
  const std::uint8_t* vmask = w.valid.data();
  const double gap = params.max_gap_m;

  // While `uniform` >= 0 every fibre's last valid sample is row `uniform` (per-fibre state is not
  // kept up to date; `materialise` writes it out when a row with invalid fibres comes).
  std::ptrdiff_t uniform = -1;
  auto materialise = [&] {
    if (uniform < 0) return;
    const auto u = static_cast<std::size_t>(uniform);
    const double* hu = heights + u * n;
    for (std::size_t j = 0; j < n; ++j) {
      prev_s[j] = fr[u].s_m;
      prev_h[j] = hu[j] * 1e-3;
      prev_i[j] = static_cast<double>(u);
      have_prev[j] = 1.0;
    }
    uniform = -1;
  };
  std::size_t piece_i = 0;
  double piece_s = fr[0].s_m;
  // Bridges the end of a piece (last valid sample .. row end_i) by holding the last height.
  auto close_piece = [&](std::size_t end_i) {
    materialise();
    const double end_s = fr[end_i].s_m;
    for (std::size_t j = 0; j < n; ++j) {
      if (have_prev[j] == 0.0) {
        if (clip_len(piece_s, end_s, a, b) > 0.0) {
          if (end_s - piece_s > gap) fok[j] = 0.0;
          interp[j] += static_cast<double>(end_i - piece_i + 1);
        }
      } else if (prev_s[j] < end_s && clip_len(prev_s[j], end_s, a, b) > 0.0) {
        if (end_s - prev_s[j] > gap) fok[j] = 0.0;
        interp[j] += static_cast<double>(end_i) - prev_i[j];
      }
    }
  };

  // The material under the laser line at height z (mm) is z * laser_tan / 1000 m behind the
  // line's position s: chords run between material points (k_tan: m of strip per mm of height).
  const double k_tan = params.laser_tan * 1e-3;
  std::size_t last_row = f - 1;
  bool all_started = false;  // every fibre has its first trace sample (h0)
  double trace_full_rows = 0.0;  // complete rows summed once every fibre had started
  for (std::size_t i = 0; i < f; ++i) {
    const double s = fr[i].s_m;
    const double* hrow = heights + i * n;
    const std::uint8_t* vrow = vmask + i * n;
    if (i > 0 && fr[i].hole_before) {
      close_piece(i - 1);
      std::fill_n(have_prev, n, 0.0);
      piece_i = i;
      piece_s = s;
    }
    const bool in_interval = s >= a && s <= b;
    if (in_interval && scratch.row_full[i] != 0 && all_started) {
      // Trace sums for the wave estimate, relative to each fibre's first sample (numerically safe).
      double* sh = scratch.sum_h.data();
      double* sh2 = scratch.sum_h2.data();
      const double* h0 = scratch.h0.data();
      for (std::size_t j = 0; j < n; ++j) {
        const double d = hrow[j] - h0[j];
        sh[j] += d;
        sh2[j] += d * d;
      }
      trace_full_rows += 1.0;  // added to every fibre's count below
    } else if (in_interval && kWide) {
      // The same without a branch per fibre: a fibre's first valid sample becomes its h0, and
      // only valid samples add (selects, so the same bits as the loop below).
      double* sh = scratch.sum_h.data();
      double* sh2 = scratch.sum_h2.data();
      double* h0 = scratch.h0.data();
      double* cnt = scratch.count.data();
      if (!all_started) {
        all_started = true;
        for (std::size_t j = 0; j < n; ++j)
          all_started = all_started && (vrow[j] != 0 || cnt[j] > 0.0);
      }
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
    } else if (in_interval) {
      all_started = true;
      for (std::size_t j = 0; j < n; ++j) {
        all_started = all_started && (vrow[j] != 0 || scratch.count[j] > 0.0);
        if (vrow[j] == 0) continue;
        if (scratch.count[j] == 0.0) scratch.h0[j] = hrow[j];
        const double d = hrow[j] - scratch.h0[j];
        scratch.sum_h[j] += d;
        scratch.sum_h2[j] += d * d;
        scratch.count[j] += 1.0;
      }
    }
    if (uniform >= 0 && static_cast<std::size_t>(uniform) == i - 1 && scratch.row_full[i] != 0) {
      // Fast path: every fibre goes from row i - 1 to row i.
      const double ps = fr[i - 1].s_m;
      const double ds = s - ps;
      const double* hp = heights + (i - 1) * n;
      if (k_tan == 0.0) {
        const double lo = std::max(ps, a);
        const double hi = std::min(s, b);
        if (hi > lo && ds > 0.0) {
          const double wgt = (hi - lo) / ds;
          const double ds2 = ds * ds;
          // The excess over the flat length, sqrt(dh^2 + ds^2) - ds: the cancellation costs at
          // most an ulp of ds (1e-17 m) per chord, 1e-11 I-units per interval; no division, and
          // the loop vectorises (the target is built with -fno-math-errno).
          for (std::size_t j = 0; j < n; ++j) {
            const double dh = (hrow[j] - hp[j]) * 1e-3;
            excess[j] += (std::sqrt(dh * dh + ds2) - ds) * wgt;
          }
        }
      } else if (ds > 0.0) {
        // Each fibre's chord between the material points under the line (see laser_tan).
        for (std::size_t j = 0; j < n; ++j) {
          const double sp = ps - k_tan * hp[j];
          const double sc = s - k_tan * hrow[j];
          const double dsj = sc - sp;
          const double dh = (hrow[j] - hp[j]) * 1e-3;
          const double lo = std::max(sp, a);
          const double hi = std::min(sc, b);
          const double wgt = (hi > lo && dsj > 0.0) ? (hi - lo) / dsj : 0.0;
          excess[j] += (std::sqrt(dh * dh + dsj * dsj) - dsj) * wgt;
        }
      }
      uniform = static_cast<std::ptrdiff_t>(i);
    } else {
      materialise();
      // Every fibre on from its last valid sample (a row with lost samples, or after one): the
      // chord to this row's sample where both exist, the bridging bookkeeping, and the first
      // sample of a piece.
      const double piece_clip = clip_len(piece_s, s, a, b) > 0.0 ? 1.0 : 0.0;
      const double piece_far = s - piece_s > gap ? 1.0 : 0.0;
      const double piece_rows = static_cast<double>(i - piece_i);
      const double di = static_cast<double>(i);
      const double lt = params.laser_tan;
      if constexpr (kWide) {
        // Without a branch per fibre: conditions are 0 / 1 doubles, and a fibre's excess takes its
        // chord only where the chord counts (a select, so the same bits as the loop below).
        for (std::size_t j = 0; j < n; ++j) valid_row[j] = vrow[j] != 0 ? 1.0 : 0.0;
#pragma GCC ivdep
        for (std::size_t j = 0; j < n; ++j) {
          const double v = valid_row[j];
          const double hp = have_prev[j];
          const double h = hrow[j] * 1e-3;
          const double ps = prev_s[j];
          const double ph = prev_h[j];
          const double pi = prev_i[j];
          // The first sample of a piece: the stretch from the piece's start is held flat.
          const double start = v * (1.0 - hp) * piece_clip;
          // Material coordinates of the chord's ends (see laser_tan; h in m here).
          const double ds = s - ps;
          const double sp = ps - lt * ph;
          const double sc = s - lt * h;
          const double dsj = sc - sp;
          const double lo = std::max(sp, a);
          const double hi = std::min(sc, b);
          const double chord = v * hp * (hi > lo ? 1.0 : 0.0) * (ds > 0.0 ? 1.0 : 0.0) *
                               (dsj > 0.0 ? 1.0 : 0.0);
          const double bridged = chord * (di - pi > 1.0 ? 1.0 : 0.0);
          const double lost = start * piece_far + bridged * (ds > gap ? 1.0 : 0.0);
          fok[j] = lost != 0.0 ? 0.0 : fok[j];
          interp[j] += start * piece_rows + bridged * (di - pi - 1.0);
          const double dh = h - ph;
          const double e = (std::sqrt(dh * dh + dsj * dsj) - dsj) * ((hi - lo) / dsj);
          excess[j] = chord != 0.0 ? excess[j] + e : excess[j];
          have_prev[j] = v != 0.0 ? 1.0 : hp;
          prev_s[j] = v != 0.0 ? s : ps;
          prev_h[j] = v != 0.0 ? h : ph;
          prev_i[j] = v != 0.0 ? di : pi;
        }
      } else {
        // Two fibres per instruction (SSE2) do not pay for a chord of every fibre: a branch.
        for (std::size_t j = 0; j < n; ++j) {
          if (vrow[j] == 0) continue;
          const double h = hrow[j] * 1e-3;
          if (have_prev[j] == 0.0) {
            if (piece_clip != 0.0) {
              if (piece_far != 0.0) fok[j] = 0.0;
              interp[j] += piece_rows;
            }
          } else {
            const double ds = s - prev_s[j];
            const double sp = prev_s[j] - lt * prev_h[j];
            const double sc = s - lt * h;
            const double dsj = sc - sp;
            const double lo = std::max(sp, a);
            const double hi = std::min(sc, b);
            if (hi > lo && ds > 0.0 && dsj > 0.0) {
              if (di - prev_i[j] > 1.0) {
                if (ds > gap) fok[j] = 0.0;
                interp[j] += di - prev_i[j] - 1.0;
              }
              const double dh = h - prev_h[j];
              excess[j] += (std::sqrt(dh * dh + dsj * dsj) - dsj) * ((hi - lo) / dsj);
            }
          }
          have_prev[j] = 1.0;
          prev_s[j] = s;
          prev_h[j] = h;
          prev_i[j] = di;
        }
      }
      if (scratch.row_full[i] != 0) uniform = static_cast<std::ptrdiff_t>(i);
    }
    // Done once every fibre's material point under the line has passed b.
    if (s >= b && s - material_lag_m(hrow, vrow, n, k_tan) >= b) {
      last_row = i;
      break;
    }
  }
  // The end of the data: fibres whose last valid sample is before the last row are held flat.
  close_piece(last_row);
  for (std::size_t j = 0; j < n; ++j) scratch.count[j] += trace_full_rows;
  scratch.fibre_ok.resize(n);
  scratch.interpolated.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    scratch.fibre_ok[j] = fok[j] != 0.0 ? 1 : 0;
    scratch.interpolated[j] = static_cast<std::uint32_t>(interp[j]);
  }

  // Wave height and wavelength per fibre (eq. 2), from the trace inside [a, b].
  wave_of_traces<kWide>(w, a, b, params.wave_floor_mm, scratch, out);
  for (std::size_t j = 0; j < n; ++j) {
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
      // Less than a wave between crossings: the steepness of the sinusoid with this fibre's
      // elongation, S = (200 / pi) sqrt(dL / L) (from dL / L = (pi H / 2 lambda)^2), and the
      // wavelength that goes with H.
      const double e = excess[j] / covered;
      out.steepness_pct[j] = (200.0 / kPi) * std::sqrt(e);
      out.wavelength_m[j] = kPi * (hh * 1e-3) / (2.0 * std::sqrt(e));
    }
  }

  // Reference fibre and I-units (eq. 1).
  std::size_t valid_count = 0;
  for (std::size_t j = 0; j < n; ++j) valid_count += scratch.fibre_ok[j];
  double ref_excess = 0.0;
  bool have_ref = valid_count > 0;
  if (have_ref) {
    switch (params.reference) {
      case ReferenceFibre::kShortest: {
        std::size_t best = n;
        for (std::size_t j = 0; j < n; ++j)
          if (scratch.fibre_ok[j] != 0 && (best == n || scratch.excess_m[j] < scratch.excess_m[best])) best = j;
        ref_excess = scratch.excess_m[best];
        out.reference_fibre = static_cast<std::int32_t>(best);
        break;
      }
      case ReferenceFibre::kCentre: {
        // Nearest valid fibre to the centre (N - 1) / 2; the left one on a tie.
        std::size_t best = n;
        double best_d = 0.0;
        const double c = 0.5 * static_cast<double>(n - 1);
        for (std::size_t j = 0; j < n; ++j) {
          if (scratch.fibre_ok[j] == 0) continue;
          const double d = std::fabs(static_cast<double>(j) - c);
          if (best == n || d < best_d) {
            best = j;
            best_d = d;
          }
        }
        ref_excess = scratch.excess_m[best];
        out.reference_fibre = static_cast<std::int32_t>(best);
        break;
      }
      case ReferenceFibre::kMean: {
        double sum = 0.0;
        for (std::size_t j = 0; j < n; ++j)
          if (scratch.fibre_ok[j] != 0) sum += scratch.excess_m[j];
        ref_excess = sum / static_cast<double>(valid_count);
        break;
      }
    }
  }
  const double ref_len = covered + ref_excess;
  out.reference_length_m = have_ref ? ref_len : 0.0;
  bool first = true;
  double lo_iu = 0.0, hi_iu = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    q.points_interpolated += scratch.interpolated[j];
    if (scratch.fibre_ok[j] == 0) {
      ++q.fibres_invalid;
      continue;
    }
    out.fibre_valid[j] = 1;
    out.length_m[j] = covered + scratch.excess_m[j];
    const double iu = ref_len > 0.0 ? (scratch.excess_m[j] - ref_excess) / ref_len * 1e5 : 0.0;
    out.iunits[j] = std::isfinite(iu) ? iu : 0.0;
    if (first) {
      lo_iu = hi_iu = out.iunits[j];
      first = false;
    } else {
      lo_iu = std::min(lo_iu, out.iunits[j]);
      hi_iu = std::max(hi_iu, out.iunits[j]);
    }
  }
  out.max_iunits = hi_iu;
  out.range_iunits = hi_iu - lo_iu;
  if (q.points_interpolated > 0) q.flags |= quality_flags::kFibresInterpolated;
  if (q.fibres_invalid > 0) q.flags |= quality_flags::kFibresInvalid;
  q.fibre_valid_fraction = static_cast<double>(valid_count) / static_cast<double>(n);

  // Mean fibre positions across the roll path over the interval's frames.
  if (!w.fibre_x_mm.empty()) {
    out.fibre_x_mm.assign(n, 0.0F);
    std::size_t used = 0;
    for (std::size_t i = 0; i < f; ++i) {
      if (fr[i].s_m < a || fr[i].s_m > b) continue;
      ++used;
      for (std::size_t j = 0; j < n; ++j) out.fibre_x_mm[j] += w.fibre_x_mm[i * n + j];
    }
    if (used > 0)
      for (std::size_t j = 0; j < n; ++j) out.fibre_x_mm[j] /= static_cast<float>(used);
  }

  // Elongation of each fibre against a flat one (for the all-long test of the shape analysis).
  scratch.elongation.assign(n, 0.0);
  if (covered > 0.0)
    for (std::size_t j = 0; j < n; ++j) scratch.elongation[j] = scratch.excess_m[j] / covered * 1e5;
  analyse_shape(out.iunits, out.fibre_valid, params.shape, scratch.shape, scratch.elongation);
  out.shape_coefficients = scratch.shape.coefficients;
  out.zone_iunits = scratch.shape.zone_iunits;
  out.shape_residual_iu = scratch.shape.residual_iu;
  out.defect = scratch.shape.defect;
  out.defect_score = scratch.shape.defect_score;

  q.usable = valid_count > 0 && q.coverage >= params.min_coverage &&
             q.fibre_valid_fraction >= params.min_valid_fibre_fraction;
  if (!q.usable) q.flags |= quality_flags::kIntervalInvalid;
}

// Two builds of the same code: `flatten` inlines every helper above into each, and the second is
// compiled for x86-64-v3 (AVX2: four fibres per instruction in the per-row loops instead of two).
// They give the same bits: every loop computes each fibre alone, in the same order of operations,
// and there is no FMA contraction (-ffp-contract=off, libs/flatness/CMakeLists.txt).
[[gnu::flatten]] void compute_profile_baseline(const FrameWindow& window, std::uint32_t interval,
                                               double a, double b, const IntegrationParams& params,
                                               ProfileScratch& scratch, FlatnessProfile& out) {
  profile_body<false>(window, interval, a, b, params, scratch, out);
}

#if defined(__x86_64__)
[[gnu::flatten, gnu::target("arch=x86-64-v3")]] void compute_profile_x86_64_v3(
    const FrameWindow& window, std::uint32_t interval, double a, double b,
    const IntegrationParams& params, ProfileScratch& scratch, FlatnessProfile& out) {
  profile_body<true>(window, interval, a, b, params, scratch, out);
}
#endif

}  // namespace

bool x86_64_v3_supported() noexcept {
#if defined(__x86_64__)
  static const bool supported = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("x86-64-v3") != 0;
  }();
  return supported;
#else
  return false;
#endif
}

bool compute_profile_build(ProfileBuild build, const FrameWindow& window, std::uint32_t interval,
                           double start_m, double end_m, const IntegrationParams& params,
                           ProfileScratch& scratch, FlatnessProfile& out) {
  switch (build) {
    case ProfileBuild::kBaseline:
      compute_profile_baseline(window, interval, start_m, end_m, params, scratch, out);
      return true;
    case ProfileBuild::kX86_64_v3:
#if defined(__x86_64__)
      if (!x86_64_v3_supported()) return false;
      compute_profile_x86_64_v3(window, interval, start_m, end_m, params, scratch, out);
      return true;
#else
      return false;
#endif
  }
  return false;
}

void compute_profile(const FrameWindow& window, std::uint32_t interval, double start_m,
                     double end_m, const IntegrationParams& params, ProfileScratch& scratch,
                     FlatnessProfile& out) {
#if defined(__x86_64__)
  if (x86_64_v3_supported()) {
    compute_profile_x86_64_v3(window, interval, start_m, end_m, params, scratch, out);
    return;
  }
#endif
  compute_profile_baseline(window, interval, start_m, end_m, params, scratch, out);
}

// ---------------------------------------------------------------------------------------------
// FlatnessIntegrator

FlatnessIntegrator::FlatnessIntegrator(const IntegrationParams& params) : params_(params) {
  std::string error;
  if (!params_.validate(&error)) throw std::invalid_argument("flatness integration: " + error);
  n_ = params_.fibre_count;
  step_m_ = params_.interval_m * (1.0 - params_.overlap);
}

void FlatnessIntegrator::begin_strip(std::string strip_id) {
  strip_id_ = std::move(strip_id);
  started_ = true;
  pending_.clear();
  free_slots_.clear();
  pending_heights_.clear();
  pending_valid_.clear();
  pending_x_.clear();
  records_.clear();
  heights_.clear();
  valid_.clear();
  xs_.clear();
  has_x_ = false;
  trimmed_ = false;
  have_frame_ = false;
  have_prev_ = false;
  last_s_m_ = 0.0;
  carry_ = FrameRecord{};
  still_ = FrameRecord{};
  next_interval_ = 0;
  done_.clear();
  frames_accepted_ = 0;
  frames_rejected_total_ = 0;
  speed_rejected_total_ = 0;
}

void FlatnessIntegrator::add_speed(std::int64_t stamp_ns, double speed_mps) noexcept {
  if (have_speed_stamp_ && stamp_ns <= last_speed_stamp_ns_) {
    carry_.flags |= quality_flags::kTimeBackwards;
    ++carry_.speed_rejected;
    ++speed_rejected_total_;
    return;
  }
  if (!std::isfinite(speed_mps) || speed_mps > params_.max_speed_mps) {
    carry_.flags |= quality_flags::kSpeedMissing;
    ++carry_.speed_rejected;
    ++speed_rejected_total_;
    return;
  }
  if (speed_mps < 0.0) {
    carry_.flags |= quality_flags::kSpeedNonPositive;
    ++carry_.speed_rejected;
    ++speed_rejected_total_;
    return;
  }
  have_speed_stamp_ = true;
  last_speed_stamp_ns_ = stamp_ns;
  speeds_.push_back(Speed{stamp_ns, speed_mps});
  if (started_) resolve_pending(false);
  // Between strips (or with no frames waiting) keep only what a frame could still use: samples
  // within the hold age and the wait of the newest, and never more than a bounded number.
  const std::int64_t horizon = stamp_ns - 2 * params_.max_speed_age_ns - params_.speed_wait_ns;
  while (speeds_.size() > 1 && (speeds_.size() > 100000 ||
                                (pending_.empty() && speeds_[1].stamp_ns <= horizon)))
    speeds_.pop_front();
}

FrameStatus FlatnessIntegrator::add_frame(std::uint64_t seq, std::int64_t stamp_ns,
                                          std::span<const double> heights_mm,
                                          std::span<const std::uint8_t> valid,
                                          std::span<const float> fibre_x_mm) noexcept {
  if (!started_) return FrameStatus::kNotStarted;
  const std::size_t n = static_cast<std::size_t>(n_);
  if (heights_mm.size() != n || valid.size() != n || (!fibre_x_mm.empty() && fibre_x_mm.size() != n)) {
    ++carry_.frames_rejected;
    ++frames_rejected_total_;
    return FrameStatus::kRejectedSize;
  }
  if (have_frame_ && stamp_ns <= last_stamp_ns_) {
    carry_.flags |= quality_flags::kTimeBackwards;
    ++carry_.frames_rejected;
    ++frames_rejected_total_;
    return FrameStatus::kRejectedStamp;
  }
  if (have_frame_ && seq > last_seq_ + 1) {
    carry_.flags |= quality_flags::kFrameGap;
    carry_.frames_missing += static_cast<std::uint32_t>(std::min<std::uint64_t>(seq - last_seq_ - 1, 0xffffffffU));
  }
  have_frame_ = true;
  last_seq_ = seq;
  last_stamp_ns_ = stamp_ns;

  std::size_t slot;
  if (!free_slots_.empty()) {
    slot = free_slots_.back();
    free_slots_.pop_back();
  } else {
    slot = pending_heights_.size() / n;
    pending_heights_.resize(pending_heights_.size() + n);
    pending_valid_.resize(pending_valid_.size() + n);
    pending_x_.resize(pending_x_.size() + n);
  }
  std::copy(heights_mm.begin(), heights_mm.end(), pending_heights_.begin() + static_cast<std::ptrdiff_t>(slot * n));
  for (std::size_t j = 0; j < n; ++j) {
    const double h = heights_mm[j];
    pending_valid_[slot * n + j] = (valid[j] != 0 && std::isfinite(h)) ? 1 : 0;
  }
  if (!fibre_x_mm.empty()) {
    std::copy(fibre_x_mm.begin(), fibre_x_mm.end(), pending_x_.begin() + static_cast<std::ptrdiff_t>(slot * n));
  } else {
    std::fill_n(pending_x_.begin() + static_cast<std::ptrdiff_t>(slot * n), n, 0.0F);
  }
  Pending p;
  p.seq = seq;
  p.stamp_ns = stamp_ns;
  p.slot = slot;
  p.has_x = !fibre_x_mm.empty();
  p.rec = carry_;
  carry_ = FrameRecord{};
  pending_.push_back(p);
  // Bound the wait even if frame stamps crawl: never hold more than a second's worth of frames.
  resolve_pending(pending_.size() > 1000);
  return FrameStatus::kAccepted;
}

void FlatnessIntegrator::end_strip() noexcept {
  if (!started_) return;
  resolve_pending(true);
  complete_intervals(true);  // an interval whose end the strip's tail left in rows without data
  started_ = false;
}

bool FlatnessIntegrator::pop_profile(FlatnessProfile& out) noexcept {
  if (done_.empty()) return false;
  out = std::move(done_.front());
  done_.pop_front();
  return true;
}

bool FlatnessIntegrator::speed_at(std::int64_t t, bool force, double* v, bool* missing) const noexcept {
  *missing = false;
  *v = 0.0;
  // First sample at or after t, and the one before it.
  auto it = std::lower_bound(speeds_.begin(), speeds_.end(), t,
                             [](const Speed& sp, std::int64_t x) { return sp.stamp_ns < x; });
  const bool has_b = it != speeds_.end();
  const bool has_a = it != speeds_.begin();
  const std::int64_t age = params_.max_speed_age_ns;
  if (has_b) {
    const Speed& sb = *it;
    if (sb.stamp_ns == t) {
      *v = sb.speed_mps;
      return true;
    }
    if (has_a) {
      const Speed& sa = *(it - 1);
      const std::int64_t da = t - sa.stamp_ns;
      const std::int64_t db = sb.stamp_ns - t;
      if (da <= age && db <= age) {
        const double x = static_cast<double>(da) / static_cast<double>(sb.stamp_ns - sa.stamp_ns);
        *v = sa.speed_mps + x * (sb.speed_mps - sa.speed_mps);
        return true;
      }
      if (da <= age) {
        *v = sa.speed_mps;
        return true;
      }
      if (db <= age) {
        *v = sb.speed_mps;
        return true;
      }
      *missing = true;
      return true;
    }
    if (sb.stamp_ns - t <= age) {
      *v = sb.speed_mps;
      return true;
    }
    *missing = true;
    return true;
  }
  // No sample after t yet: wait (in frame time) for one, then hold the last.
  if (!force && last_stamp_ns_ - t < params_.speed_wait_ns) return false;
  if (has_a && t - (it - 1)->stamp_ns <= age) {
    *v = (it - 1)->speed_mps;
    return true;
  }
  *missing = true;
  return true;
}

void FlatnessIntegrator::resolve_pending(bool force) noexcept {
  while (!pending_.empty()) {
    const Pending& p = pending_.front();
    double v = 0.0;
    bool missing = false;
    if (!speed_at(p.stamp_ns, force, &v, &missing)) break;
    integrate_frame(p, v, missing);
    free_slots_.push_back(p.slot);
    pending_.pop_front();
  }
  // Speed samples older than the one bracketing the oldest frame still to integrate are done with.
  const std::int64_t keep_from = pending_.empty() ? last_stamp_ns_ : pending_.front().stamp_ns;
  while (speeds_.size() > 1 && speeds_[1].stamp_ns <= keep_from) speeds_.pop_front();
}

void FlatnessIntegrator::integrate_frame(const Pending& p, double v, bool missing) noexcept {
  const std::size_t n = static_cast<std::size_t>(n_);
  FrameRecord rec = p.rec;
  rec.stamp_ns = p.stamp_ns;
  rec.speed_missing = missing;
  if (missing) rec.flags |= quality_flags::kSpeedMissing;
  // Without a speed the strip is taken to keep the last known one, so that the position (and the
  // interval boundaries) stay the best estimate; the stretch is still left out (a hole).
  const double v_use = missing ? (have_prev_ ? prev_speed_mps_ : 0.0) : v;
  rec.speed_mps = v_use;
  if (!missing && v == 0.0) {
    rec.flags |= quality_flags::kSpeedNonPositive;
    ++rec.speed_zero;
  }
  double s = 0.0;
  if (have_prev_) {
    const double dt = static_cast<double>(p.stamp_ns - prev_stamp_ns_) * 1e-9;
    const double ds = 0.5 * (prev_speed_mps_ + v_use) * dt;
    s = prev_s_m_ + ds;
    if (!(ds > kMinAdvanceM)) {
      // The strip has not moved: keep the time and speed (for the next trapezoid), drop the
      // heights, and pass the frame's faults on to the next record.
      still_.flags |= rec.flags;
      still_.frames_missing += rec.frames_missing;
      still_.frames_rejected += rec.frames_rejected;
      still_.frames_standstill += rec.frames_standstill + 1;
      still_.speed_rejected += rec.speed_rejected;
      still_.speed_zero += rec.speed_zero;
      still_.speed_missing = still_.speed_missing || missing;
      prev_stamp_ns_ = p.stamp_ns;
      prev_speed_mps_ = v_use;
      prev_missing_ = prev_missing_ || missing;
      return;
    }
    rec.hole_before = missing || prev_missing_ || ds > params_.max_gap_m || still_.speed_missing;
  }
  // Faults carried over from dropped standstill frames.
  rec.flags |= still_.flags;
  rec.frames_missing += still_.frames_missing;
  rec.frames_rejected += still_.frames_rejected;
  rec.frames_standstill += still_.frames_standstill;
  rec.speed_rejected += still_.speed_rejected;
  rec.speed_zero += still_.speed_zero;
  rec.speed_missing = rec.speed_missing || still_.speed_missing;
  still_ = FrameRecord{};
  rec.s_m = s;

  have_prev_ = true;
  prev_stamp_ns_ = p.stamp_ns;
  prev_speed_mps_ = v_use;
  prev_missing_ = missing;
  prev_s_m_ = s;
  last_s_m_ = s;

  if (p.has_x && !has_x_ && records_.empty()) has_x_ = true;
  records_.push_back(rec);
  const auto off = static_cast<std::ptrdiff_t>(p.slot * n);
  heights_.insert(heights_.end(), pending_heights_.begin() + off, pending_heights_.begin() + off + static_cast<std::ptrdiff_t>(n));
  valid_.insert(valid_.end(), pending_valid_.begin() + off, pending_valid_.begin() + off + static_cast<std::ptrdiff_t>(n));
  xs_.insert(xs_.end(), pending_x_.begin() + off, pending_x_.begin() + off + static_cast<std::ptrdiff_t>(n));
  ++frames_accepted_;
  complete_intervals();
  trim();
}

void FlatnessIntegrator::complete_intervals(bool strip_end) noexcept {
  const std::size_t n = static_cast<std::size_t>(n_);
  while (!records_.empty()) {
    const double a = static_cast<double>(next_interval_) * step_m_;
    const double b = a + params_.interval_m;
    // The material at b must have passed the line on every fibre (see laser_tan).
    const double k_tan = params_.laser_tan * 1e-3;
    auto passed = [&](std::size_t row) {
      return records_[row].s_m - material_lag_m(&heights_[row * n], &valid_[row * n], n, k_tan) >= b - kReachM;
    };
    if (!passed(records_.size() - 1)) break;
    auto by_s = [](const FrameRecord& r, double x) { return r.s_m < x; };
    // Last record with s <= a, first with s >= b.
    auto ub = std::upper_bound(records_.begin(), records_.end(), a,
                               [](double x, const FrameRecord& r) { return x < r.s_m; });
    const std::size_t lo = ub == records_.begin() ? 0 : static_cast<std::size_t>(ub - records_.begin()) - 1;
    std::size_t hi = static_cast<std::size_t>(
        std::lower_bound(records_.begin(), records_.end(), b - kReachM, by_s) - records_.begin());
    while (hi + 1 < records_.size() && !passed(hi)) ++hi;
    // The interval's end inside a loss of every fibre (rows fed while the strip is away): wait
    // for valid data past it (then the loss is bridged like any other) or for the strip's end
    // (then it is the strip's tail).
    auto any_valid = [&](std::size_t row) {
      return std::any_of(valid_.begin() + static_cast<std::ptrdiff_t>(row * n),
                         valid_.begin() + static_cast<std::ptrdiff_t>((row + 1) * n),
                         [](std::uint8_t x) { return x != 0; });
    };
    bool tail = false;
    if (!any_valid(hi)) {
      std::size_t k = hi;
      while (k + 1 < records_.size() && !(any_valid(k) && passed(k))) ++k;
      if (any_valid(k) && passed(k)) {
        hi = k;
      } else if (strip_end) {
        hi = records_.size() - 1;
        tail = true;
      } else {
        break;
      }
    }
    const std::size_t cnt = hi - lo + 1;
    FrameWindow w;
    w.frames = std::span<const FrameRecord>(records_.data() + lo, cnt);
    w.heights_mm = std::span<const double>(heights_.data() + lo * n, cnt * n);
    w.valid = std::span<const std::uint8_t>(valid_.data() + lo * n, cnt * n);
    if (has_x_) w.fibre_x_mm = std::span<const float>(xs_.data() + lo * n, cnt * n);
    w.fibre_count = n_;
    w.strip_start = lo == 0 && !trimmed_;
    w.strip_end = tail;
    done_.emplace_back();
    FlatnessProfile& prof = done_.back();
    compute_profile(w, next_interval_, a, b, params_, scratch_, prof);
    prof.strip_id = strip_id_;
    ++next_interval_;
  }
}

void FlatnessIntegrator::trim() noexcept {
  const std::size_t n = static_cast<std::size_t>(n_);
  const double a = static_cast<double>(next_interval_) * step_m_;
  // Keep from the last record with s <= a (the next interval's first stretch starts there).
  auto ub = std::upper_bound(records_.begin(), records_.end(), a,
                             [](double x, const FrameRecord& r) { return x < r.s_m; });
  std::size_t drop = ub == records_.begin() ? 0 : static_cast<std::size_t>(ub - records_.begin()) - 1;
  // Memory bound at very low speed: never keep more than the configured frames; the interval that
  // loses its head then has less coverage (and says so).
  const std::size_t cap = static_cast<std::size_t>(params_.max_frames_per_interval);
  if (records_.size() > cap) drop = std::max(drop, records_.size() - cap);
  if (drop == 0 || (drop < 64 && records_.size() < cap)) return;
  if (drop > 0) trimmed_ = true;
  records_.erase(records_.begin(), records_.begin() + static_cast<std::ptrdiff_t>(drop));
  heights_.erase(heights_.begin(), heights_.begin() + static_cast<std::ptrdiff_t>(drop * n));
  valid_.erase(valid_.begin(), valid_.begin() + static_cast<std::ptrdiff_t>(drop * n));
  xs_.erase(xs_.begin(), xs_.begin() + static_cast<std::ptrdiff_t>(drop * n));
}

}  // namespace flatsight::flatness
