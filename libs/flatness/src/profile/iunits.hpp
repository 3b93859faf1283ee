#pragma once

// Pass 8 of compute_profile: the reference fibre and the I-units (eq. 1), then the fibres' mean
// positions across the roll path and the profile's shape (analyse_shape) and usability.

#include "state.hpp"

#include <cmath>

namespace flatsight::flatness::profile {

/// The valid fibre nearest to the centre (N - 1) / 2, the left one on a tie; n if none.
inline std::size_t centre_fibre(const std::vector<std::uint8_t>& ok, std::size_t n) {
  std::size_t best = n;
  double best_d = 0.0;
  const double c = 0.5 * static_cast<double>(n - 1);
  for (std::size_t j = 0; j < n; ++j) {
    if (ok[j] == 0) continue;
    const double d = std::fabs(static_cast<double>(j) - c);
    if (best == n || d < best_d) {
      best = j;
      best_d = d;
    }
  }
  return best;
}

/// The reference's excess length (eq. 1's L_ref less the covered length) over the valid fibres;
/// out.reference_fibre for kShortest and kCentre. Needs at least one valid fibre.
inline double reference_excess(ProfileState& st) {
  const std::vector<std::uint8_t>& ok = st.sc.fibre_ok;
  const std::vector<double>& excess = st.sc.excess_m;
  const std::size_t n = st.n;
  std::size_t best = n;
  switch (st.params.reference) {
    case ReferenceFibre::kShortest:
      for (std::size_t j = 0; j < n; ++j)
        if (ok[j] != 0 && (best == n || excess[j] < excess[best])) best = j;
      break;
    case ReferenceFibre::kCentre:
      best = centre_fibre(ok, n);
      break;
    case ReferenceFibre::kMean: {
      double sum = 0.0;
      for (std::size_t j = 0; j < n; ++j)
        if (ok[j] != 0) sum += excess[j];
      return sum / static_cast<double>(st.valid_count);
    }
  }
  st.out.reference_fibre = static_cast<std::int32_t>(best);
  return excess[best];
}

/// The pass: I-units of the valid fibres against the reference (out.iunits, length_m,
/// fibre_valid, max_iunits, range_iunits), the counts and flags of bridged samples and invalid
/// fibres, and st.valid_count.
inline void iunits(ProfileState& st) {
  FlatnessProfile& out = st.out;
  ProfileQuality& q = out.quality;
  const ProfileScratch& sc = st.sc;
  const std::size_t n = st.n;
  st.valid_count = 0;
  for (std::size_t j = 0; j < n; ++j) st.valid_count += sc.fibre_ok[j];
  const bool have_ref = st.valid_count > 0;
  const double ref_excess = have_ref ? reference_excess(st) : 0.0;
  const double ref_len = st.covered_m + ref_excess;
  out.reference_length_m = have_ref ? ref_len : 0.0;
  bool first = true;
  double lo_iu = 0.0, hi_iu = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    q.points_interpolated += sc.interpolated[j];
    if (sc.fibre_ok[j] == 0) {
      ++q.fibres_invalid;
      continue;
    }
    out.fibre_valid[j] = 1;
    out.length_m[j] = st.covered_m + sc.excess_m[j];
    const double iu = ref_len > 0.0 ? (sc.excess_m[j] - ref_excess) / ref_len * 1e5 : 0.0;
    out.iunits[j] = std::isfinite(iu) ? iu : 0.0;
    lo_iu = first ? out.iunits[j] : std::min(lo_iu, out.iunits[j]);
    hi_iu = first ? out.iunits[j] : std::max(hi_iu, out.iunits[j]);
    first = false;
  }
  out.max_iunits = hi_iu;
  out.range_iunits = hi_iu - lo_iu;
  if (q.points_interpolated > 0) q.flags |= quality_flags::kFibresInterpolated;
  if (q.fibres_invalid > 0) q.flags |= quality_flags::kFibresInvalid;
  q.fibre_valid_fraction = static_cast<double>(st.valid_count) / static_cast<double>(n);
}

/// The fibres' mean positions across the roll path over the rows inside [a, b] (out.fibre_x_mm;
/// left empty when the window has none).
inline void fibre_positions(ProfileState& st) {
  if (st.w.fibre_x_mm.empty()) return;
  const std::size_t n = st.n;
  std::vector<float>& x = st.out.fibre_x_mm;
  x.assign(n, 0.0F);
  std::size_t used = 0;
  for (std::size_t i = 0; i < st.f; ++i) {
    if (st.w.frames[i].s_m < st.a || st.w.frames[i].s_m > st.b) continue;
    ++used;
    for (std::size_t j = 0; j < n; ++j) x[j] += st.w.fibre_x_mm[i * n + j];
  }
  if (used > 0)
    for (std::size_t j = 0; j < n; ++j) x[j] /= static_cast<float>(used);
}

/// The profile's shape (analyse_shape, with each fibre's elongation against a flat one for its
/// all-long test) and whether it is usable (coverage and valid fibres; kIntervalInvalid if not).
inline void shape_and_usability(ProfileState& st) {
  ProfileScratch& sc = st.sc;
  FlatnessProfile& out = st.out;
  sc.elongation.assign(st.n, 0.0);
  if (st.covered_m > 0.0)
    for (std::size_t j = 0; j < st.n; ++j) sc.elongation[j] = sc.excess_m[j] / st.covered_m * 1e5;
  analyse_shape(out.iunits, out.fibre_valid, st.params.shape, sc.shape, sc.elongation);
  out.shape_coefficients = sc.shape.coefficients;
  out.zone_iunits = sc.shape.zone_iunits;
  out.shape_residual_iu = sc.shape.residual_iu;
  out.defect = sc.shape.defect;
  out.defect_score = sc.shape.defect_score;
  ProfileQuality& q = out.quality;
  q.usable = st.valid_count > 0 && q.coverage >= st.params.min_coverage &&
             q.fibre_valid_fraction >= st.params.min_valid_fibre_fraction;
  if (!q.usable) q.flags |= quality_flags::kIntervalInvalid;
}

}  // namespace flatsight::flatness::profile
