#pragma once

// Pass 1 of compute_profile: the output reset, the window's sizes checked, and which rows are
// complete (every fibre valid), which every later pass reads instead of scanning the validity.

#include "state.hpp"

#include <cstring>

namespace flatsight::flatness::profile {

/// Whether each row of `w` is complete (every fibre valid): row_full[i] = 1 or 0.
inline void mark_full_rows(const FrameWindow& w, std::vector<std::uint8_t>& row_full) {
  const std::size_t n = static_cast<std::size_t>(w.fibre_count);
  const std::size_t f = w.frames.size();
  row_full.resize(f);
  for (std::size_t i = 0; i < f; ++i)
    row_full[i] = std::memchr(w.valid.data() + i * n, 0, n) == nullptr ? 1 : 0;
}

/// An interval without a profile: kIntervalInvalid, and the shape's arrays at their sizes, zero.
inline void mark_interval_invalid(ProfileState& st) {
  st.out.quality.flags |= quality_flags::kIntervalInvalid;
  st.out.shape_coefficients.assign(static_cast<std::size_t>(st.params.shape.polynomial_degree), 0.0);
  st.out.zone_iunits.assign(static_cast<std::size_t>(st.params.shape.zone_count), 0.0);
}

/// Resets `out` to an empty profile of interval [a, b] with N fibres. False (and the interval
/// marked invalid) when the window's sizes do not agree, it has no rows, or b <= a.
inline bool start_profile(ProfileState& st, std::uint32_t interval) {
  FlatnessProfile& out = st.out;
  const std::size_t n = st.n;
  out.interval = interval;
  out.start_m = st.a;
  out.end_m = st.b;
  out.reference = st.params.reference;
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
  out.quality = ProfileQuality{};
  const std::size_t f = st.f;
  const bool sizes_ok = n > 0 && st.w.heights_mm.size() == f * n && st.w.valid.size() == f * n &&
                        (st.w.fibre_x_mm.empty() || st.w.fibre_x_mm.size() == f * n);
  if (!sizes_ok || f == 0 || !(st.b > st.a)) {
    mark_interval_invalid(st);
    return false;
  }
  out.rigid_motion_mm = 0.0;
  out.rigid_reference_fibres = 0;
  // Complete rows of the window as measured; updated if false points are left out.
  mark_full_rows(st.w, st.sc.row_full);
  return true;
}

}  // namespace flatsight::flatness::profile
