#pragma once

// Pass 5 of compute_profile: the frame-level bookkeeping of the interval -- its time stamps, the
// faults of the stretches inside it, its holes and its coverage.

#include "state.hpp"

#include <cmath>

namespace flatsight::flatness::profile {

/// The time at position s, interpolated between the rows around it (held beyond the rows).
inline std::int64_t stamp_at(std::span<const FrameRecord> fr, double s) {
  const std::size_t f = fr.size();
  std::size_t i = 0;
  while (i + 1 < f && fr[i + 1].s_m < s) ++i;
  if (i + 1 >= f || !(fr[i + 1].s_m > fr[i].s_m)) return fr[i].stamp_ns;
  const double t = (s - fr[i].s_m) / (fr[i + 1].s_m - fr[i].s_m);
  return fr[i].stamp_ns + static_cast<std::int64_t>(std::llround(
                              t * static_cast<double>(fr[i + 1].stamp_ns - fr[i].stamp_ns)));
}

/// Adds the faults recorded with row `r` (those of the stretch before it) to `q`.
inline void add_faults(const FrameRecord& r, ProfileQuality& q) {
  q.flags |= r.flags;
  q.frames_missing += r.frames_missing;
  q.frames_rejected += r.frames_rejected;
  q.frames_standstill += r.frames_standstill;
  q.speed_samples_rejected += r.speed_rejected;
  q.frames_speed_zero += r.speed_zero;
  q.frames_speed_missing += r.speed_missing ? 1U : 0U;
}

/// The pass: out.start_stamp_ns / end_stamp_ns; the frames inside [a, b], the faults and holes of
/// every stretch overlapping it (a fault between rows i - 1 and i belongs to every interval
/// overlapping [s_(i-1), s_i]); st.covered_m (= out.integrated_length_m) and the coverage.
inline void interval_coverage(ProfileState& st) {
  const std::span<const FrameRecord> fr = st.w.frames;
  const std::size_t f = st.f;
  const double a = st.a, b = st.b;
  ProfileQuality& q = st.out.quality;
  st.out.start_stamp_ns = stamp_at(fr, a);
  st.out.end_stamp_ns = stamp_at(fr, b);
  const double span = clip_len(fr[0].s_m, fr[f - 1].s_m, a, b);
  double hole_len = 0.0;
  for (std::size_t i = 0; i < f; ++i) {
    if (fr[i].s_m >= a && fr[i].s_m <= b) ++q.frames;
    if (i == 0) continue;
    const double len = clip_len(fr[i - 1].s_m, fr[i].s_m, a, b);
    if (!(len > 0.0)) continue;
    add_faults(fr[i], q);
    if (fr[i].hole_before) {
      hole_len += len;
      ++q.holes;
    }
  }
  st.covered_m = std::max(0.0, span - hole_len);
  st.out.integrated_length_m = st.covered_m;
  q.coverage = st.covered_m / st.nominal_m;
}

}  // namespace flatsight::flatness::profile
