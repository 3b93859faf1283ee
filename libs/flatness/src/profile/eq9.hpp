#pragma once

// Pass 6 of compute_profile: eq. (9), the fibre lengths. Frame by frame over all fibres at once
// (rows are contiguous, so the common case -- two consecutive complete rows -- is one tight loop
// over the fibres), piece by piece between holes; chords run between the material points under
// an oblique laser line (see laser_tan). What is accumulated is each fibre's excess over the flat
// length, sqrt(dh^2 + ds^2) - ds. The same loop over the rows gathers the trace sums of the wave
// estimate (waves.hpp), so that every row is read once.

#include "state.hpp"
#include "waves.hpp"

#include <cmath>

namespace flatsight::flatness::profile {

/// The per-fibre state of eq. (9): the last valid sample (prev_*), the accumulated excess, whether
/// the fibre is still valid (ok), how many samples were bridged. All of it in doubles (flags 0 / 1,
/// counts and row indices exact), so that every per-fibre loop is of one width and vectorises.
/// While `uniform` >= 0 every fibre's last valid sample is row `uniform` (the per-fibre prev_* are
/// not kept up to date: materialise writes them out when a row with lost samples comes). A piece
/// is the stretch since the last hole.
struct Eq9Fibres {
  double* excess;
  double* ok;
  double* interp;
  double* prev_s;
  double* prev_h;  ///< m
  double* prev_i;
  double* have_prev;
  double* valid_row;  ///< scratch, one row of 0 / 1
  const FrameRecord* fr;
  const double* heights;
  std::size_t n;
  double a, b;
  double gap;      ///< max_gap_m
  double lt;       ///< laser_tan
  double k_tan;    ///< laser_tan in m of strip per mm of height
  std::ptrdiff_t uniform = -1;
  std::size_t piece_i = 0;
  double piece_s = 0.0;
};

/// The state reset for the window of `st` (every fibre valid if anything is covered).
inline Eq9Fibres start_eq9(const ProfileState& st) {
  ProfileScratch& sc = st.sc;
  const std::size_t n = st.n;
  sc.excess_m.assign(n, 0.0);
  sc.ok_d.assign(n, st.covered_m > 0.0 ? 1.0 : 0.0);
  sc.interpolated_d.assign(n, 0.0);
  sc.prev_s.assign(n, 0.0);
  sc.prev_h.assign(n, 0.0);
  sc.prev_i_d.assign(n, 0.0);
  sc.have_prev_d.assign(n, 0.0);
  sc.valid_row.resize(n);
  const double lt = st.params.laser_tan;
  return Eq9Fibres{sc.excess_m.data(), sc.ok_d.data(), sc.interpolated_d.data(), sc.prev_s.data(),
                   sc.prev_h.data(), sc.prev_i_d.data(), sc.have_prev_d.data(), sc.valid_row.data(),
                   st.w.frames.data(), st.w.heights_mm.data(), n, st.a, st.b, st.params.max_gap_m,
                   lt, lt * 1e-3, -1, 0, st.w.frames[0].s_m};
}

/// Writes out the per-fibre last sample while `uniform` stands for it.
inline void materialise(Eq9Fibres& e) {
  if (e.uniform < 0) return;
  const auto u = static_cast<std::size_t>(e.uniform);
  const double* hu = e.heights + u * e.n;
  for (std::size_t j = 0; j < e.n; ++j) {
    e.prev_s[j] = e.fr[u].s_m;
    e.prev_h[j] = hu[j] * 1e-3;
    e.prev_i[j] = static_cast<double>(u);
    e.have_prev[j] = 1.0;
  }
  e.uniform = -1;
}

/// Bridges the end of a piece (each fibre's last valid sample .. row end_i) by holding the last
/// height: counted as bridged, and the fibre invalid when that is longer than max_gap_m.
inline void close_piece(Eq9Fibres& e, std::size_t end_i) {
  materialise(e);
  const double end_s = e.fr[end_i].s_m;
  for (std::size_t j = 0; j < e.n; ++j) {
    if (e.have_prev[j] == 0.0) {
      if (clip_len(e.piece_s, end_s, e.a, e.b) > 0.0) {
        if (end_s - e.piece_s > e.gap) e.ok[j] = 0.0;
        e.interp[j] += static_cast<double>(end_i - e.piece_i + 1);
      }
    } else if (e.prev_s[j] < end_s && clip_len(e.prev_s[j], end_s, e.a, e.b) > 0.0) {
      if (end_s - e.prev_s[j] > e.gap) e.ok[j] = 0.0;
      e.interp[j] += static_cast<double>(end_i) - e.prev_i[j];
    }
  }
}

/// Every fibre from complete row i - 1 to complete row i (the fast path), each chord clipped to
/// [a, b] in proportion to the part of it inside.
[[gnu::always_inline]] inline void chords_complete_row(Eq9Fibres& e, std::size_t i) {
  const std::size_t n = e.n;
  const double a = e.a, b = e.b, k_tan = e.k_tan;
  double* excess = e.excess;
  const double s = e.fr[i].s_m;
  const double ps = e.fr[i - 1].s_m;
  const double ds = s - ps;
  const double* hrow = e.heights + i * n;
  const double* hp = e.heights + (i - 1) * n;
  if (k_tan == 0.0) {
    const double lo = std::max(ps, a);
    const double hi = std::min(s, b);
    if (hi > lo && ds > 0.0) {
      const double wgt = (hi - lo) / ds;
      const double ds2 = ds * ds;
      // The cancellation costs at most an ulp of ds (1e-17 m) per chord, 1e-11 I-units per
      // interval; no division, and the loop vectorises (the target is built with -fno-math-errno).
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
  e.uniform = static_cast<std::ptrdiff_t>(i);
}

/// What chords_lost_row needs of row i besides the fibres: its position and index, and whether
/// the stretch from the piece's start reaches into [a, b] (`piece_clip`), is longer than
/// max_gap_m (`piece_far`), and over how many rows (`piece_rows`); all 0 / 1 or exact doubles.
struct RowChord {
  double s, di, piece_clip, piece_far, piece_rows;
};

/// chords_lost_row for the wide build, without a branch per fibre: conditions are 0 / 1 doubles,
/// and a fibre's excess takes its chord only where the chord counts (a select, so the same bits
/// as chords_lost_row_branches).
[[gnu::always_inline]] inline void chords_lost_row_selects(Eq9Fibres& e, const RowChord& r,
                                                           const double* hrow,
                                                           const std::uint8_t* vrow) {
  const std::size_t n = e.n;
  const double a = e.a, b = e.b, gap = e.gap, lt = e.lt;
  const double s = r.s, di = r.di, piece_clip = r.piece_clip, piece_far = r.piece_far,
               piece_rows = r.piece_rows;
  double* excess = e.excess;
  double* fok = e.ok;
  double* interp = e.interp;
  double* prev_s = e.prev_s;
  double* prev_h = e.prev_h;
  double* prev_i = e.prev_i;
  double* have_prev = e.have_prev;
  double* valid_row = e.valid_row;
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
    const double ex = (std::sqrt(dh * dh + dsj * dsj) - dsj) * ((hi - lo) / dsj);
    excess[j] = chord != 0.0 ? excess[j] + ex : excess[j];
    have_prev[j] = v != 0.0 ? 1.0 : hp;
    prev_s[j] = v != 0.0 ? s : ps;
    prev_h[j] = v != 0.0 ? h : ph;
    prev_i[j] = v != 0.0 ? di : pi;
  }
}

/// chords_lost_row for the baseline build: two fibres per instruction (SSE2) do not pay for a
/// chord of every fibre, so a branch.
[[gnu::always_inline]] inline void chords_lost_row_branches(Eq9Fibres& e, const RowChord& r,
                                                            const double* hrow,
                                                            const std::uint8_t* vrow) {
  const std::size_t n = e.n;
  const double a = e.a, b = e.b, gap = e.gap, lt = e.lt;
  const double s = r.s, di = r.di, piece_clip = r.piece_clip, piece_far = r.piece_far,
               piece_rows = r.piece_rows;
  double* excess = e.excess;
  double* fok = e.ok;
  double* interp = e.interp;
  double* prev_s = e.prev_s;
  double* prev_h = e.prev_h;
  double* prev_i = e.prev_i;
  double* have_prev = e.have_prev;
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

/// Every fibre on from its last valid sample to row i (a row with lost samples, or the first
/// after one): the chord to this row's sample where both exist, the bridging bookkeeping, and the
/// first sample of a piece.
template <bool kWide>
[[gnu::always_inline]] inline void chords_lost_row(Eq9Fibres& e, std::size_t i,
                                                   const std::uint8_t* vrow, bool full) {
  materialise(e);
  const double s = e.fr[i].s_m;
  const RowChord r{s, static_cast<double>(i), clip_len(e.piece_s, s, e.a, e.b) > 0.0 ? 1.0 : 0.0,
                   s - e.piece_s > e.gap ? 1.0 : 0.0, static_cast<double>(i - e.piece_i)};
  const double* hrow = e.heights + i * e.n;
  if constexpr (kWide) {
    chords_lost_row_selects(e, r, hrow, vrow);
  } else {
    chords_lost_row_branches(e, r, hrow, vrow);
  }
  if (full) e.uniform = static_cast<std::ptrdiff_t>(i);
}

/// The rows of eq. (9) with the trace sums: returns the last row integrated (done once every
/// fibre's material point under the line has passed b).
template <bool kWide>
[[gnu::always_inline]] inline std::size_t eq9_rows(ProfileState& st, Eq9Fibres& e, TraceSums& t) {
  const std::size_t n = st.n, f = st.f;
  const double a = st.a, b = st.b;
  const std::uint8_t* row_full = st.sc.row_full.data();
  const std::uint8_t* vmask = st.w.valid.data();
  for (std::size_t i = 0; i < f; ++i) {
    const double s = e.fr[i].s_m;
    const double* hrow = e.heights + i * n;
    const std::uint8_t* vrow = vmask + i * n;
    if (i > 0 && e.fr[i].hole_before) {
      close_piece(e, i - 1);
      std::fill_n(e.have_prev, n, 0.0);
      e.piece_i = i;
      e.piece_s = s;
    }
    const bool full = row_full[i] != 0;
    if (s >= a && s <= b) add_trace_row<kWide>(t, hrow, vrow, full, n);
    if (e.uniform >= 0 && static_cast<std::size_t>(e.uniform) == i - 1 && full) {
      chords_complete_row(e, i);
    } else {
      chords_lost_row<kWide>(e, i, vrow, full);
    }
    if (s >= b && s - material_lag_m(hrow, vrow, n, e.k_tan) >= b) return i;
  }
  return f - 1;
}

/// The pass: each fibre's excess length (sc.excess_m), validity (sc.ok_d, sc.fibre_ok), bridged
/// samples (sc.interpolated) and trace sums. At the end of the data, fibres whose last valid sample
/// is before the last row are held flat.
template <bool kWide>
[[gnu::always_inline]] inline void fibre_lengths(ProfileState& st) {
  Eq9Fibres e = start_eq9(st);
  TraceSums t = start_trace_sums(st.sc, st.n);
  close_piece(e, eq9_rows<kWide>(st, e, t));
  finish_trace_sums(t, st.n);
  ProfileScratch& sc = st.sc;
  sc.fibre_ok.resize(st.n);
  sc.interpolated.resize(st.n);
  for (std::size_t j = 0; j < st.n; ++j) {
    sc.fibre_ok[j] = e.ok[j] != 0.0 ? 1 : 0;
    sc.interpolated[j] = static_cast<std::uint32_t>(e.interp[j]);
  }
}

}  // namespace flatsight::flatness::profile
