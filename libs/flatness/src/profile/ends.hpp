#pragma once

// Pass 4 of compute_profile: the strip's head and tail. At the head (w.strip_start) each fibre's
// trace starts where its own first sample lit the strip -- up to a frame spacing apart, and with an
// oblique laser up to k_tan * h behind the line; at the tail (w.strip_end) it ends at its last
// sample. Integrating each from there would compare fibres over different material (a fibre held
// flat over what the others measured), so the interval starts at the latest of those starts and
// ends at the earliest end. Coverage stays relative to the interval asked for.

#include "rows.hpp"
#include "state.hpp"

#include <cmath>

namespace flatsight::flatness::profile {

/// The first row with a valid sample from the data's start (at_start) or end inward; f if none.
inline std::size_t first_row_with_data(const FrameWindow& w, bool at_start) {
  const std::size_t n = static_cast<std::size_t>(w.fibre_count);
  const std::size_t f = w.frames.size();
  const std::uint8_t* v = w.valid.data();
  for (std::size_t k = 0; k < f; ++k) {
    const std::size_t i = at_start ? k : f - 1 - k;
    if (row_has_data(v + i * n, n)) return i;
  }
  return f;
}

/// `x` (the interval's start a, or its end b) moved inward to the latest start (earliest end) of
/// the fibres' traces at the strip's head (tail); `x` itself when the window holds neither. Fibres
/// first (last) seen more than `gap` m from the data's end are left out here (eq. (9) makes them
/// invalid). `seen` is scratch (n bytes).
inline double common_end(const FrameWindow& w, bool at_start, double k_tan, double gap, double x,
                         std::vector<std::uint8_t>& seen) {
  const std::size_t n = static_cast<std::size_t>(w.fibre_count);
  const std::size_t f = w.frames.size();
  if (!(at_start ? w.strip_start : w.strip_end) || f == 0 || n == 0) return x;
  const std::size_t edge = first_row_with_data(w, at_start);
  if (edge == f) return x;
  const double* h = w.heights_mm.data();
  const std::uint8_t* v = w.valid.data();
  const std::ptrdiff_t step = at_start ? 1 : -1;
  seen.assign(n, 0);
  const double s_edge = w.frames[edge].s_m;
  for (auto i = static_cast<std::ptrdiff_t>(edge);
       i >= 0 && i < static_cast<std::ptrdiff_t>(f) &&
       std::fabs(w.frames[static_cast<std::size_t>(i)].s_m - s_edge) <= gap;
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

/// The pass: [a, b] moved inward at the strip's head and tail (out.start_m, end_m). False, and the
/// interval marked invalid, when nothing of it is left.
inline bool common_material(ProfileState& st) {
  const double k_tan = st.params.laser_tan * 1e-3;
  const double gap = st.params.max_gap_m;
  st.a = std::min(st.b, common_end(st.w, true, k_tan, gap, st.a, st.sc.have_prev));
  st.b = std::max(st.a, common_end(st.w, false, k_tan, gap, st.b, st.sc.have_prev));
  st.out.start_m = st.a;
  st.out.end_m = st.b;
  if (st.b > st.a) return true;
  mark_interval_invalid(st);
  return false;
}

}  // namespace flatsight::flatness::profile
