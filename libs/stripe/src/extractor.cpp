#include "flatsight/stripe/extractor.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <type_traits>

#include <opencv2/core.hpp>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "flatsight/stripe/akima.hpp"
#include "flatsight/stripe/linking.hpp"
#include "peak.hpp"

namespace flatsight::stripe {

using detail::Peak;
using detail::PeakConfig;

struct StripeExtractor::Workspace {
  // Global search area per column: rows [top, bottom]; top > bottom when the column is not searched.
  std::vector<std::uint16_t> top, bottom;
  std::vector<std::uint8_t> max8;
  std::vector<std::uint16_t> max16;
  std::vector<std::uint16_t> arg;
  // Second pass: rows excluded around the first peak, the second maximum and its row; the
  // background of the first peak; the candidate rows (NaN: none) of each column.
  std::vector<std::uint16_t> ex_lo, ex_hi, arg2;
  std::vector<std::uint8_t> max8b;
  std::vector<std::uint16_t> max16b;
  std::vector<float> bg1, raw1, cand1, cand2, wsq1;
  std::vector<double> wsum;  // prefix sums of the one-candidate columns' squared widths
  // Tracking the kept splines into the columns with two candidates.
  std::vector<char> claimed;
  std::vector<int> track_c, ext_c;
  std::vector<float> track_r, ext_r;
  std::vector<char> es;
  // Significant peaks of the global area, in column order.
  std::vector<int> pc;
  std::vector<float> pr;
  std::vector<PeakSpan> spans, run_spans;
  SplitWorkspace split;
  std::vector<char> keep;
  std::vector<int> kept;  // indices of kept spans
  // Measured columns after linking (column order), for gap filling.
  std::vector<int> mc;
  std::vector<float> mr;
  std::vector<double> kx, ky;
  std::vector<char> span_start;  // parallel to mc: first point of a kept span
  std::vector<int> accepted_c;
  std::vector<float> accepted_r;
  AkimaSpline spline;
  // Gaps of the product stripe to fill after smoothing: the index j of the kept point before
  // the gap, and the range [acc0, acc1) of its re-detected points in accepted_c.
  struct GapFill {
    int j, acc0, acc1;
  };
  std::vector<GapFill> gap_fills;
  // Per column: a break of the stripe just before it (smoothing stops there); inside a gap that
  // will be filled (smoothing continues across it).
  std::vector<char> brk, bridged;
  // Per column: a faint end of a piece at a gap, dropped (not re-detected by the gap stage).
  std::vector<char> trimmed;
  // Pieces of the kept points (index ranges into mc) for drop_stray_pieces().
  std::vector<int> piece_first, piece_last;
  std::vector<char> piece_alive;
  // Smoothing: measured columns, their rows, the smoothed rows; Savitzky-Golay coefficients of
  // the quadratic at the centre of a full window of +-h columns, row h of (H+1) x (2H+1).
  std::vector<int> sc;
  std::vector<double> sy, sm;
  std::vector<double> sg;
  int sg_half = -1;
};

namespace {

// Rows are compared as signed 16-bit lanes in the SIMD loop: images have at most kMaxRows rows.
constexpr int kMaxRows = 32000;
constexpr std::uint16_t kEmptyTop = 32767;

// Least-squares slope of rows over columns of the points [i0, i1] of (c, r).
double ls_slope(const int* c, const float* r, int i0, int i1) {
  const int n = i1 - i0 + 1;
  if (n < 2) return 0.0;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (int i = i0; i <= i1; ++i) {
    sx += c[i];
    sy += r[i];
    sxx += static_cast<double>(c[i]) * c[i];
    sxy += static_cast<double>(c[i]) * r[i];
  }
  const double den = n * sxx - sx * sx;
  return den > 0 ? (n * sxy - sx * sy) / den : 0.0;
}

// The least-squares line through (c[i], r[i]), i in [i0, i1], at column x.
double ls_line_at(const int* c, const float* r, int i0, int i1, double x) {
  const int n = i1 - i0 + 1;
  double sx = 0, sy = 0;
  for (int i = i0; i <= i1; ++i) {
    sx += c[i];
    sy += r[i];
  }
  return sy / n + ls_slope(c, r, i0, i1) * (x - sx / n);
}

// Cubic Hermite between (x0, y0, m0) and (x1, y1, m1).
struct Hermite {
  double x0, y0, m0, x1, y1, m1;
  [[nodiscard]] double operator()(double x) const {
    const double h = x1 - x0;
    if (h <= 0) return y0;
    const double t = (x - x0) / h, t2 = t * t, t3 = t2 * t;
    return (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * h * m0 + (-2 * t3 + 3 * t2) * y1 +
           (t3 - t2) * h * m1;
  }
};

// True if the straight-line extrapolations of both ends meet the other end within `tol` px.
bool continues(const Hermite& h, double tol) {
  const double dx = h.x1 - h.x0;
  return std::abs(h.y0 + h.m0 * dx - h.y1) <= tol && std::abs(h.y1 - h.m1 * dx - h.y0) <= tol;
}

// Hermite across a gap from the points ending at index j (left) to those starting at j+1
// (right); slopes from up to kSlopePoints neighbouring points within kSlopeColumns columns on
// each side (a long base: stripe ends are where real stripes are least reliable).
constexpr int kSlopePoints = 24;
constexpr int kSlopeColumns = 40;
Hermite bridge(const int* c, const float* r, int n, int j) {
  int l0 = j;
  while (l0 > 0 && j - l0 < kSlopePoints && c[j] - c[l0 - 1] <= kSlopeColumns) --l0;
  int r1 = j + 1;
  while (r1 + 1 < n && r1 - (j + 1) < kSlopePoints && c[r1 + 1] - c[j + 1] <= kSlopeColumns) ++r1;
  const double ml = ls_slope(c, r, l0, j);
  const double mr = ls_slope(c, r, j + 1, r1);
  return {static_cast<double>(c[j]), r[j], ml, static_cast<double>(c[j + 1]), r[j + 1], mr};
}

// Row-major maximum per column over the area of the column profile smoothed across rows,
// s(r) = avg(avg(I(r-1), I(r+1)), I(r)) with avg(a, b) = (a + b + 1) >> 1 (about [1 2 1] / 4;
// rows outside the image repeat the edge row): a peak as wide as the stripe keeps its height
// while a line one or two pixels thin loses about half of it, so that of a thin stray line and
// the stripe at equal brightness the stripe is taken. Reads each row once, contiguous in memory
// (the neighbour rows are in cache). With an exclusion band [ex_lo[c], ex_hi[c]] (ex_lo > ex_hi:
// none) those rows are left out: the second pass looks for another peak away from the first.
// The per-pixel test is done 16 (8-bit) or 8 (16-bit) columns at a time with SSE2; the scalar
// loop does the tail and gives the same results.
template <typename T>
inline int smooth3(T up, T mid, T down) {
  const int a = (static_cast<int>(up) + static_cast<int>(down) + 1) >> 1;
  return (a + static_cast<int>(mid) + 1) >> 1;
}

template <typename T, typename M>
void area_argmax_scalar(const T* pu, const T* p, const T* pd, int c0, int c1, std::uint16_t rr,
                        const std::uint16_t* top, const std::uint16_t* bottom, const std::uint16_t* ex_lo,
                        const std::uint16_t* ex_hi, M* maxv, std::uint16_t* arg) {
  for (int c = c0; c <= c1; ++c) {
    const M v = static_cast<M>(pu != p || pd != p ? smooth3<T>(pu[c], p[c], pd[c]) : p[c]);
    bool upd = (v > maxv[c]) & (rr >= top[c]) & (rr <= bottom[c]);
    if (ex_lo) upd = upd & ((rr < ex_lo[c]) | (rr > ex_hi[c]));
    maxv[c] = upd ? v : maxv[c];
    arg[c] = upd ? rr : arg[c];
  }
}

template <typename T>
inline void neighbour_rows(const cv::Mat& img, int r, const T*& pu, const T*& p, const T*& pd, bool smooth) {
  p = img.ptr<T>(r);
  pu = smooth && r > 0 ? img.ptr<T>(r - 1) : p;
  pd = smooth && r + 1 < img.rows ? img.ptr<T>(r + 1) : p;
}

template <typename T, typename M>
void area_argmax(const cv::Mat& img, int c0, int c1, int r0, int r1, const std::uint16_t* top,
                 const std::uint16_t* bottom, const std::uint16_t* ex_lo, const std::uint16_t* ex_hi, bool smooth,
                 M* maxv, std::uint16_t* arg) {
  for (int c = c0; c <= c1; ++c) {
    maxv[c] = 0;
    arg[c] = top[c];
  }
  for (int r = r0; r <= r1; ++r) {
    const T *pu, *p, *pd;
    neighbour_rows<T>(img, r, pu, p, pd, smooth);
    const auto rr = static_cast<std::uint16_t>(r);
    int c = c0;
#if defined(__SSE2__)
    const __m128i vr = _mm_set1_epi16(static_cast<short>(r));
    const __m128i ones = _mm_set1_epi8(-1);
    auto outside = [&](int k) {
      const __m128i t = _mm_loadu_si128(reinterpret_cast<const __m128i*>(top + k));
      const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(bottom + k));
      __m128i o = _mm_or_si128(_mm_cmpgt_epi16(t, vr), _mm_cmpgt_epi16(vr, b));
      if (ex_lo) {
        const __m128i el = _mm_loadu_si128(reinterpret_cast<const __m128i*>(ex_lo + k));
        const __m128i eh = _mm_loadu_si128(reinterpret_cast<const __m128i*>(ex_hi + k));
        const __m128i out_ex = _mm_or_si128(_mm_cmpgt_epi16(el, vr), _mm_cmpgt_epi16(vr, eh));
        o = _mm_or_si128(o, _mm_xor_si128(out_ex, ones));
      }
      return o;
    };
    auto blend = [](__m128i mask, __m128i a, __m128i b) {  // mask ? a : b
      return _mm_or_si128(_mm_and_si128(mask, a), _mm_andnot_si128(mask, b));
    };
    auto load = [](const T* q) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(q)); };
    if constexpr (sizeof(T) == 1) {
      for (; c + 16 <= c1 + 1; c += 16) {
        const __m128i v = smooth ? _mm_avg_epu8(_mm_avg_epu8(load(pu + c), load(pd + c)), load(p + c)) : load(p + c);
        const __m128i m = _mm_loadu_si128(reinterpret_cast<const __m128i*>(maxv + c));
        const __m128i out8 = _mm_packs_epi16(outside(c), outside(c + 8));
        const __m128i not_greater = _mm_cmpeq_epi8(_mm_max_epu8(v, m), m);
        const __m128i upd = _mm_xor_si128(_mm_or_si128(not_greater, out8), ones);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(maxv + c), blend(upd, v, m));
        __m128i* a = reinterpret_cast<__m128i*>(arg + c);
        _mm_storeu_si128(a, blend(_mm_unpacklo_epi8(upd, upd), vr, _mm_loadu_si128(a)));
        _mm_storeu_si128(a + 1, blend(_mm_unpackhi_epi8(upd, upd), vr, _mm_loadu_si128(a + 1)));
      }
    } else {
      const __m128i bias = _mm_set1_epi16(static_cast<short>(0x8000));
      for (; c + 8 <= c1 + 1; c += 8) {
        const __m128i v = smooth ? _mm_avg_epu16(_mm_avg_epu16(load(pu + c), load(pd + c)), load(p + c)) : load(p + c);
        const __m128i m = _mm_loadu_si128(reinterpret_cast<const __m128i*>(maxv + c));
        const __m128i greater = _mm_cmpgt_epi16(_mm_xor_si128(v, bias), _mm_xor_si128(m, bias));
        const __m128i upd = _mm_andnot_si128(outside(c), greater);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(maxv + c), blend(upd, v, m));
        __m128i* a = reinterpret_cast<__m128i*>(arg + c);
        _mm_storeu_si128(a, blend(upd, vr, _mm_loadu_si128(a)));
      }
    }
#endif
    area_argmax_scalar<T, M>(pu, p, pd, c, c1, rr, top, bottom, ex_lo, ex_hi, maxv, arg);
  }
}

#if defined(__SSE2__)
// 8-bit frames: the smoothed maximum and its first row as one signed 16-bit key per column,
// key = ((s ^ 0x80) << 8) | (255 - (r - band_first)), so that the largest key is the largest
// value and, among equal values, the smallest row (as area_argmax). The area is walked in blocks
// of 16 * V columns, top to bottom, with the block's keys in registers: a row costs, per 16
// columns, three loads (the row and its neighbours, in cache), two averages, an unpack and a max
// per 8 columns; the area test is made only on the rows where part of the block is outside (on
// every row with an exclusion band). Rows go in bands of 256 (the row code is one byte).
template <int V, bool kExclude, bool kSmooth>
void block_argmax_u8(const cv::Mat& img, int c, int r_lo, int r_hi, int all_lo, int all_hi,
                     const std::uint16_t* top, const std::uint16_t* bottom, const std::uint16_t* ex_lo,
                     const std::uint16_t* ex_hi, std::uint8_t* maxv, std::uint16_t* arg) {
  const __m128i flip = _mm_set1_epi8(static_cast<char>(0x80));
  const __m128i ones = _mm_set1_epi8(-1);
  const std::size_t step = img.step[0];
  const int last_row = img.rows - 1;
  for (int band = r_lo; band <= r_hi; band += 256) {
    const int band_end = std::min(r_hi, band + 255);
    __m128i acc[2 * V];
    for (auto& a : acc) a = _mm_set1_epi16(std::numeric_limits<std::int16_t>::min());
    const std::uint8_t* p = img.ptr<std::uint8_t>(band) + c;
    for (int r = band; r <= band_end; ++r, p += step) {
      const std::uint8_t* pu = kSmooth && r > 0 ? p - step : p;
      const std::uint8_t* pd = kSmooth && r < last_row ? p + step : p;
      const __m128i code = _mm_set1_epi8(static_cast<char>(255 - (r - band)));
      const bool partial = kExclude || r < all_lo || r > all_hi;  // part of the block masked
      const __m128i vr = _mm_set1_epi16(static_cast<short>(r));
      for (int k = 0; k < V; ++k) {
        auto load = [&](const std::uint8_t* q) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(q + 16 * k)); };
        __m128i v = load(p);
        if constexpr (kSmooth) v = _mm_avg_epu8(_mm_avg_epu8(load(pu), load(pd)), v);
        if (partial) {
          auto outside = [&](int j) {
            const __m128i t = _mm_loadu_si128(reinterpret_cast<const __m128i*>(top + j));
            const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(bottom + j));
            __m128i o = _mm_or_si128(_mm_cmpgt_epi16(t, vr), _mm_cmpgt_epi16(vr, b));
            if constexpr (kExclude) {
              const __m128i el = _mm_loadu_si128(reinterpret_cast<const __m128i*>(ex_lo + j));
              const __m128i eh = _mm_loadu_si128(reinterpret_cast<const __m128i*>(ex_hi + j));
              const __m128i out_ex = _mm_or_si128(_mm_cmpgt_epi16(el, vr), _mm_cmpgt_epi16(vr, eh));
              o = _mm_or_si128(o, _mm_xor_si128(out_ex, ones));
            }
            return o;
          };
          const int j = c + 16 * k;
          v = _mm_andnot_si128(_mm_packs_epi16(outside(j), outside(j + 8)), v);  // masked: 0
        }
        v = _mm_xor_si128(v, flip);
        acc[2 * k] = _mm_max_epi16(acc[2 * k], _mm_unpacklo_epi8(code, v));
        acc[2 * k + 1] = _mm_max_epi16(acc[2 * k + 1], _mm_unpackhi_epi8(code, v));
      }
    }
    alignas(16) std::int16_t keys[16 * V];
    for (int k = 0; k < 2 * V; ++k) _mm_store_si128(reinterpret_cast<__m128i*>(keys + 8 * k), acc[k]);
    for (int i = 0; i < 16 * V; ++i) {
      const int col = c + i;
      const auto kk = static_cast<std::uint16_t>(keys[i]);
      const auto v = static_cast<std::uint8_t>((kk >> 8) ^ 0x80);
      const int row = band + 255 - (kk & 0xff);
      // A masked pixel enters as value 0, which never beats the initial maximum 0.
      if (v > maxv[col] && row >= top[col] && row <= bottom[col]) {
        maxv[col] = v;
        arg[col] = static_cast<std::uint16_t>(row);
      }
    }
  }
}

void area_argmax_u8(const cv::Mat& img, int c0, int c1, const std::uint16_t* top, const std::uint16_t* bottom,
                    const std::uint16_t* ex_lo, const std::uint16_t* ex_hi, bool smooth, std::uint8_t* maxv,
                    std::uint16_t* arg) {
  for (int c = c0; c <= c1; ++c) {
    maxv[c] = 0;
    arg[c] = top[c];
  }
  auto bounds = [&](int c, int n, int& all_lo, int& all_hi, int& any_lo, int& any_hi) {
    all_lo = 0;
    all_hi = kMaxRows;
    any_lo = kMaxRows;
    any_hi = -1;
    for (int k = c; k < c + n; ++k) {
      all_lo = std::max<int>(all_lo, top[k]);
      all_hi = std::min<int>(all_hi, bottom[k]);
      if (top[k] > bottom[k]) continue;
      any_lo = std::min<int>(any_lo, top[k]);
      any_hi = std::max<int>(any_hi, bottom[k]);
    }
  };
  int c = c0;
  int all_lo, all_hi, any_lo, any_hi;
  auto block = [&](auto v_tag, int n) {
    constexpr int V = decltype(v_tag)::value;
    bounds(c, n, all_lo, all_hi, any_lo, any_hi);
    if (any_lo > any_hi) return;
    if (ex_lo) {
      block_argmax_u8<V, true, true>(img, c, any_lo, any_hi, all_lo, all_hi, top, bottom, ex_lo, ex_hi, maxv, arg);
    } else if (smooth) {
      block_argmax_u8<V, false, true>(img, c, any_lo, any_hi, all_lo, all_hi, top, bottom, ex_lo, ex_hi, maxv, arg);
    } else {
      block_argmax_u8<V, false, false>(img, c, any_lo, any_hi, all_lo, all_hi, top, bottom, ex_lo, ex_hi, maxv, arg);
    }
  };
  for (; c + 64 <= c1 + 1; c += 64) block(std::integral_constant<int, 4>{}, 64);
  for (; c + 16 <= c1 + 1; c += 16) block(std::integral_constant<int, 1>{}, 16);
  if (c <= c1) {
    bounds(c, c1 - c + 1, all_lo, all_hi, any_lo, any_hi);
    for (int r = any_lo; r <= any_hi; ++r) {
      const std::uint8_t *pu, *p, *pd;
      neighbour_rows<std::uint8_t>(img, r, pu, p, pd, smooth);
      area_argmax_scalar<std::uint8_t, std::uint8_t>(pu, p, pd, c, c1, static_cast<std::uint16_t>(r), top, bottom,
                                                     ex_lo, ex_hi, maxv, arg);
    }
  }
}
#endif

template <typename T>
class Run {
 public:
  Run(const cv::Mat& img, const ExtractionParams& p, StripeExtractor::Workspace& ws,
      ExtractionResult& res)
      : img_(img), p_(p), ws_(ws), res_(res), w_(img.cols), h_(img.rows) {
    const double white = p.white_level > 0 ? p.white_level
                                           : static_cast<double>(std::numeric_limits<T>::max());
    cfg_ = PeakConfig::from(p, white);
    cfg_global_ = cfg_;
    cfg_global_.want_width = p.roll_path.has_value() && (p.thin_line_sigma_px > 0.0 || p.wide_peak_ratio > 0.0);
  }

  void operator()() {
    auto& d = res_.diagnostics;
    ws_.top.assign(static_cast<std::size_t>(w_), kEmptyTop);
    ws_.bottom.assign(static_cast<std::size_t>(w_), 0);
    ws_.brk.assign(static_cast<std::size_t>(w_), 0);
    ws_.bridged.assign(static_cast<std::size_t>(w_), 0);
    ws_.trimmed.assign(static_cast<std::size_t>(w_), 0);
    if (p_.roll_path) {
      local_search();
      if (res_.roll_right_begin - res_.roll_left_end - 1 <= 2 * p_.strip_limit_margin_px) {
        smooth();
        finish_status();
        return;
      }
      global_area();
    } else {
      for (int c = 0; c < w_; ++c) {
        ws_.top[c] = 0;
        ws_.bottom[c] = static_cast<std::uint16_t>(h_ - 1);
      }
    }
    // Area bounds.
    int c0 = w_, c1 = -1, r0 = h_, r1 = -1;
    for (int c = 0; c < w_; ++c) {
      if (ws_.top[c] > ws_.bottom[c]) continue;
      c0 = std::min(c0, c);
      c1 = std::max(c1, c);
      r0 = std::min<int>(r0, ws_.top[c]);
      r1 = std::max<int>(r1, ws_.bottom[c]);
      res_.global_top[c] = ws_.top[c];
      res_.global_bottom[c] = ws_.bottom[c];
      d.pixels_read += ws_.bottom[c] - ws_.top[c] + 1;
    }
    if (c1 < c0) {
      smooth();
      finish_status();
      return;
    }
    detect_global(c0, c1, r0, r1);
    link();
    track();
    trim_gap_ends();
    drop_stray_pieces();
    fill_gaps();
    finish_status();
  }

 private:
  // ---- Step 3: local search along the roll path from both sides -----------------------------
  void local_search() {
    res_.roll_left_end = search_side(0, w_, +1);
    const int stop = res_.roll_left_end;  // never cross the left search
    const int right = search_side(w_ - 1, stop, -1);
    res_.roll_right_begin = right >= 0 ? right : w_;
    if (res_.roll_left_end == w_ - 1) res_.roll_right_begin = w_;
  }

  // Walks from column `start` towards `stop` (exclusive) in direction `dir`; returns the last
  // confirmed roll-path column (-1 if none). After a gap longer than kShortGap, new roll-path peaks
  // are tentative until kConfirm of them in a row: a wavy strip surface that crosses the roll-path
  // level for a few columns is not taken for the roll path.
  int search_side(int start, int stop, int dir) {
    constexpr int kShortGap = 3;
    constexpr int kConfirm = 16;
    const RollPath& rp = *p_.roll_path;
    auto& d = res_.diagnostics;
    int last_conf = -1, last_hit = -1, pending_from = -1, run = 0;
    double offset = 0.0;
    auto drop_pending = [&](int upto) {
      for (int g = pending_from; g != upto; g += dir) {
        if (res_.points[g].state == PointState::kMeasured) --d.columns_measured;
        res_.points[g] = StripePoint{};
      }
      pending_from = -1;
      run = 0;
    };
    for (int c = start; c != stop && c >= 0 && c < w_; c += dir) {
      const int since = last_conf >= 0 ? std::abs(c - last_conf) : std::abs(c - start) + 1;
      if (since > p_.roll_max_gap_columns + 1) break;
      const int dist = last_hit < 0 ? 1 : std::abs(c - last_hit);
      const double half = std::min<double>(p_.roll_search_max_half_px,
                                           p_.roll_search_half_px + p_.roll_search_growth * (dist - 1));
      const double expect = rp.row_at(c);
      const double pred = expect + offset;
      const int a = static_cast<int>(std::floor(pred - half));
      const int b = static_cast<int>(std::ceil(pred + half));
      const int ac = std::max(a, 0), bc = std::min(b, h_ - 1);
      if (ac <= bc) {
        res_.local_top[c] = ac;
        res_.local_bottom[c] = bc;
      }
      ++d.columns_searched;
      const Peak pk = detail::detect_in_column<T>(img_, c, a, b, cfg_, d.pixels_read);
      const bool on_roll = pk.significant && std::abs(pk.row - expect) <= p_.roll_tolerance_px;
      if (!on_roll) {
        if (pending_from >= 0) drop_pending(c);
        continue;
      }
      ++d.columns_found;
      if (pending_from < 0 && (last_hit < 0 || std::abs(c - last_hit) - 1 > kShortGap)) {
        pending_from = c;
        run = 0;
      }
      res_.points[c] = {pk.row, PointState::kMeasured, PointRegion::kRollPath};
      ++d.columns_measured;
      offset = last_hit < 0 ? pk.row - expect : 0.5 * offset + 0.5 * (pk.row - expect);
      last_hit = c;
      ++run;
      if (pending_from >= 0 && run < kConfirm) continue;
      const int from = pending_from >= 0 ? pending_from : c;
      pending_from = -1;
      // Bridge the gap between the last confirmed column and this run along the quadratic.
      if (last_conf >= 0 && std::abs(from - last_conf) > 1) bridge_roll(rp, last_conf, from, dir);
      // Short gaps inside the run (<= kShortGap) are bridged as well.
      for (int g = from; g != c; g += dir) {
        if (res_.points[g].state == PointState::kNone) {
          int nxt = g;
          while (res_.points[nxt].state == PointState::kNone) nxt += dir;
          bridge_roll(rp, g - dir, nxt, dir);
          g = nxt - dir;
        }
      }
      last_conf = c;
    }
    if (pending_from >= 0) drop_pending(last_hit + dir);
    return last_conf;
  }

  // Fills the roll-path columns strictly between `from` and `to` (both measured) along the
  // quadratic, with the offsets from it interpolated.
  void bridge_roll(const RollPath& rp, int from, int to, int dir) {
    auto& d = res_.diagnostics;
    const double off0 = res_.points[from].row - rp.row_at(from);
    const double off1 = res_.points[to].row - rp.row_at(to);
    bool filled = false;
    const double band = p_.roll_tolerance_px + 1.0;
    for (int g = from + dir; g != to; g += dir) {
      const double t = static_cast<double>(g - from) / (to - from);
      const double row = rp.row_at(g) + off0 + t * (off1 - off0);
      // A stripe slightly off the roll path (a strip lying at roll level) is measured, not
      // replaced by the quadratic.
      const Peak pk = detail::detect_in_column<T>(img_, g, static_cast<int>(std::floor(row - band)),
                                                  static_cast<int>(std::ceil(row + band)), cfg_, d.pixels_read);
      if (pk.significant && std::abs(pk.row - row) <= band) {
        res_.points[g] = {pk.row, PointState::kMeasured, PointRegion::kRollPath};
        ++d.columns_measured;
        continue;
      }
      res_.points[g] = {static_cast<float>(row), PointState::kFilled, PointRegion::kRollPath};
      ++d.columns_filled;
      filled = true;
    }
    if (filled) ++d.gaps_filled;
  }

  // ---- Step 4: the global search area -------------------------------------------------------
  void global_area() {
    const RollPath& rp = *p_.roll_path;
    const int c_begin = res_.roll_left_end + 1 + p_.strip_limit_margin_px;
    const int c_end = res_.roll_right_begin - 1 - p_.strip_limit_margin_px;
    // Laser fan: half-planes through the limits on the roll path and the focus.
    struct Line {
      bool use = false;
      double ax = 0, ay = 0, dx = 0, dy = 0, sign = 1;
    } lines[2];
    if (p_.laser_focus_px) {
      const ImagePoint f = *p_.laser_focus_px;
      const double xl = res_.roll_left_end + 0.5, xr = res_.roll_right_begin - 0.5;
      const double qx = 0.5 * (xl + xr), qy = rp.row_at(qx) - 1.0;
      if (f.y < qy) {
        const double xs[2] = {xl, xr};
        for (int k = 0; k < 2; ++k) {
          Line& l = lines[k];
          l.ax = xs[k];
          l.ay = rp.row_at(xs[k]);
          l.dx = f.x - l.ax;
          l.dy = f.y - l.ay;
          const double s = l.dx * (qy - l.ay) - l.dy * (qx - l.ax);
          l.use = std::abs(s) > 1e-9;
          l.sign = s > 0 ? 1.0 : -1.0;
        }
      }
    }
    for (int c = std::max(c_begin, 0); c <= std::min(c_end, w_ - 1); ++c) {
      const double yr = rp.row_at(c);
      double top = std::ceil(yr - p_.strip_max_height_px);
      double bot = std::floor(yr + p_.strip_below_px);
      for (const Line& l : lines) {
        if (!l.use) continue;
        // Inside: sign * (dx*(r - ay) - dy*(c - ax)) >= 0.
        const double a = l.sign * l.dx;
        const double rhs = l.sign * l.dy * (c - l.ax);
        if (std::abs(a) < 1e-12) {
          if (-rhs < 0) top = bot + 1;  // vertical line, column outside
        } else if (a > 0) {
          top = std::max(top, std::ceil(l.ay + rhs / a));
        } else {
          bot = std::min(bot, std::floor(l.ay + rhs / a));
        }
      }
      top = std::max(top, 0.0);
      bot = std::min(bot, static_cast<double>(h_ - 1));
      if (top > bot) continue;
      ws_.top[c] = static_cast<std::uint16_t>(top);
      ws_.bottom[c] = static_cast<std::uint16_t>(bot);
    }
  }

  // ---- Peak detection in the global area ---------------------------------------------------
  // Two passes over the area. The first takes each column's maximum of the row-smoothed profile
  // (a wide stripe before a thin line of equal brightness) and evaluates it; the second takes the
  // maximum away from the first peak (rows within peak_half_window_px + 1 + half a saturated top
  // left out) and evaluates it where it stands out of the first peak's background by the
  // contrast threshold. A column where a second peak competes (significant itself, or at least
  // half as bright as the first) is ambiguous: its candidates are kept for the tracking stage
  // but do not start a spline. Only columns with one candidate feed the linking.
  [[nodiscard]] bool two_candidates() const { return p_.roll_path.has_value(); }
  [[nodiscard]] bool thin(const Peak& pk) const {
    return p_.thin_line_sigma_px > 0.0 && cfg_global_.want_width &&
           pk.width_sq < p_.thin_line_sigma_px * p_.thin_line_sigma_px;
  }
  [[nodiscard]] double pixel(int r, int c) const { return static_cast<double>(img_.template ptr<T>(r)[c]); }

  template <typename M>
  void argmax_pass(int c0, int c1, int r0, int r1, bool exclude, M* maxv, std::uint16_t* arg) {
    const std::uint16_t* el = exclude ? ws_.ex_lo.data() : nullptr;
    const std::uint16_t* eh = exclude ? ws_.ex_hi.data() : nullptr;
#if defined(__SSE2__)
    if constexpr (sizeof(T) == 1) {
      area_argmax_u8(img_, c0, c1, ws_.top.data(), ws_.bottom.data(), el, eh, two_candidates(), maxv, arg);
      return;
    }
#endif
    area_argmax<T, M>(img_, c0, c1, r0, r1, ws_.top.data(), ws_.bottom.data(), el, eh, two_candidates(), maxv, arg);
  }

  void detect_global(int c0, int c1, int r0, int r1) {
    auto& d = res_.diagnostics;
    const auto W = static_cast<std::size_t>(w_);
    constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
    ws_.arg.resize(W);
    ws_.arg2.resize(W);
    ws_.bg1.assign(W, 0.0F);
    ws_.raw1.assign(W, 0.0F);
    ws_.cand1.assign(W, kNaN);
    ws_.cand2.assign(W, kNaN);
    ws_.wsq1.assign(W, 0.0F);
    ws_.ex_lo.assign(W, kEmptyTop);
    ws_.ex_hi.assign(W, 0);
    ws_.pc.clear();
    ws_.pr.clear();
    using M = std::conditional_t<sizeof(T) == 1, std::uint8_t, std::uint16_t>;
    std::vector<M>& mx = [&]() -> std::vector<M>& {
      if constexpr (sizeof(T) == 1) return ws_.max8;
      else return ws_.max16;
    }();
    std::vector<M>& mx2 = [&]() -> std::vector<M>& {
      if constexpr (sizeof(T) == 1) return ws_.max8b;
      else return ws_.max16b;
    }();
    mx.resize(W);
    mx2.resize(W);
    argmax_pass<M>(c0, c1, r0, r1, false, mx.data(), ws_.arg.data());
    const int w = p_.peak_half_window_px;
    for (int c = c0; c <= c1; ++c) {
      if (ws_.top[c] > ws_.bottom[c]) continue;
      ++d.columns_searched;
      const int a = ws_.arg[c];
      const double raw = pixel(a, c);
      const Peak pk = detail::evaluate_peak<T>(img_, c, a, raw, cfg_global_, d.pixels_read);
      ws_.raw1[c] = static_cast<float>(raw);
      ws_.bg1[c] = static_cast<float>(raw - pk.contrast);
      const int centre = pk.significant ? static_cast<int>(pk.row + 0.5F) : a + pk.half_plateau;  // row >= 0
      const int half = w + 1 + pk.half_plateau;
      if (pk.significant) ws_.cand1[c] = pk.row;
      ws_.wsq1[c] = pk.width_sq;
      if (pk.significant && thin(pk)) {
        ws_.cand1[c] = kNaN;
        ws_.raw1[c] = -1.0F;  // marks a thin first peak; its brightness says nothing of the second
      }
      ws_.ex_lo[c] = static_cast<std::uint16_t>(std::max<int>(ws_.top[c], centre - half));
      ws_.ex_hi[c] = static_cast<std::uint16_t>(std::min<int>(ws_.bottom[c], centre + half));
    }
    // Without a roll path (a photo of any scene, the whole image searched) every column is
    // textured background somewhere: one candidate per column, as the reference method.
    const bool two = two_candidates();
    if (two) argmax_pass<M>(c0, c1, r0, r1, true, mx2.data(), ws_.arg2.data());
    for (int c = c0; c <= c1; ++c) {
      if (ws_.top[c] > ws_.bottom[c]) continue;
      bool competitor = false;
      if (!two) {
        if (std::isfinite(ws_.cand1[c])) {
          ws_.pc.push_back(c);
          ws_.pr.push_back(ws_.cand1[c]);
        }
        continue;
      }
      const int a2 = ws_.arg2[c];
      const bool any = mx2[c] > 0 && a2 >= ws_.top[c] && a2 <= ws_.bottom[c] && (a2 < ws_.ex_lo[c] || a2 > ws_.ex_hi[c]);
      if (any) {
        const double raw2 = pixel(a2, c);
        // The flank of the first peak, cut by the exclusion band, is not a second peak.
        const bool flank = (a2 == ws_.ex_lo[c] - 1 && pixel(a2 + 1, c) >= raw2) ||
                           (a2 == ws_.ex_hi[c] + 1 && pixel(a2 - 1, c) >= raw2);
        if (!flank && raw2 - ws_.bg1[c] >= cfg_.min_contrast) {
          const Peak p2 = detail::evaluate_peak<T>(img_, c, a2, raw2, cfg_global_, d.pixels_read);
          if (p2.significant && thin(p2)) {
            // A thin line is no candidate and no competitor.
          } else {
            if (p2.significant) ws_.cand2[c] = p2.row;
            competitor = p2.significant || raw2 >= 0.5 * ws_.raw1[c];
            if (ws_.raw1[c] < 0.0F && p2.significant) ws_.wsq1[c] = p2.width_sq;
          }
        }
      }
      if (ws_.raw1[c] < 0.0F && std::isfinite(ws_.cand2[c])) {
        // The first peak was a thin line: the second is the one candidate.
        ws_.cand1[c] = ws_.cand2[c];
        ws_.cand2[c] = kNaN;
        competitor = false;
      }
      if (competitor) ++d.columns_ambiguous;
      if (std::isfinite(ws_.cand1[c]) && !competitor) {
        ws_.pc.push_back(c);
        ws_.pr.push_back(ws_.cand1[c]);
      }
    }
    if (two && cfg_global_.want_width && p_.wide_peak_ratio > 0.0) drop_wide_peaks();
    d.columns_found += static_cast<int>(ws_.pc.size());
  }

  // A blob or a reflection touching the stripe merges with it into one peak, wider than the
  // stripe next to it, whose centre of mass it pulls by a pixel or two. A one-candidate column
  // whose squared width exceeds wide_peak_ratio^2 times the mean of the one-candidate columns
  // kWideNear to kWideFar positions away on both sides (the wider side: where the stripe itself
  // widens, a saturated stretch, the far side is as wide) is such a merge: it is no candidate (not
  // re-detected by the gap stage either); the gap stage bridges it from the stripe on both sides.
  void drop_wide_peaks() {
    constexpr int kWideNear = 8, kWideFar = 20;
    const double ratio_sq = p_.wide_peak_ratio * p_.wide_peak_ratio;
    const int n = static_cast<int>(ws_.pc.size());
    if (n < 2 * kWideFar) return;
    ws_.wsum.assign(static_cast<std::size_t>(n + 1), 0.0);
    for (int i = 0; i < n; ++i) ws_.wsum[i + 1] = ws_.wsum[i] + ws_.wsq1[ws_.pc[i]];
    auto mean = [&](int a, int b) {  // indices [a, b], clipped; -1 if none
      a = std::max(a, 0);
      b = std::min(b, n - 1);
      if (a > b || b - a + 1 < kWideFar - kWideNear) return -1.0;
      return (ws_.wsum[b + 1] - ws_.wsum[a]) / (b - a + 1);
    };
    int k = 0;
    for (int i = 0; i < n; ++i) {
      const int c = ws_.pc[i];
      const double l = mean(i - kWideFar, i - kWideNear), r = mean(i + kWideNear, i + kWideFar);
      const double ref = l < 0 ? r : (r < 0 ? l : std::max(l, r));
      if (ref > 0 && ws_.wsq1[c] > ratio_sq * ref) {
        ws_.cand1[c] = std::numeric_limits<float>::quiet_NaN();
        ws_.trimmed[c] = 1;
        continue;
      }
      ws_.pc[k] = c;
      ws_.pr[k] = ws_.pr[i];
      ++k;
    }
    ws_.pc.resize(static_cast<std::size_t>(k));
    ws_.pr.resize(static_cast<std::size_t>(k));
  }

  // ---- Tracking: kept splines continued into ambiguous columns -------------------------------
  // From each end of each kept spline, column by column away from it: the straight line through
  // its last points (up to 24 within 40 columns) predicts the row; the one candidate within
  // link_epsilon_px of it is taken. Where both candidates are that close, or another spline's
  // column is reached, the tracking stops. It continues across up to kMaxTrackGap columns where
  // no candidate is that close (a laser gap, a weak stretch), but what it takes after more than
  // kMaxMiss of them is tentative until kConfirm columns in a row agree: a run that stops sooner
  // (a miss, two close candidates, the end of the area) is given back. A column the method cannot
  // tell is left to the gap stage (bridged if both sides agree) or invalid.
  void track_from(int c_end, int dir, int c_lo, int c_hi) {
    constexpr int kMaxMiss = 3;
    constexpr int kMaxTrackGap = 32;
    constexpr int kConfirm = 8;
    const double tol = p_.link_epsilon_px;
    int miss = 0;
    int pending = -1;  // index in ext_c of the first tentative column
    std::size_t pending_track = 0;
    bool joined = false;  // stopped at another spline's column
    for (int c = c_end + dir; c >= c_lo && c <= c_hi; c += dir) {
      if (ws_.claimed[c]) {
        joined = true;
        break;
      }
      const int n = static_cast<int>(ws_.track_c.size());
      int i0 = n - 1;
      while (i0 > 0 && n - i0 < kSlopePoints && std::abs(ws_.track_c[n - 1] - ws_.track_c[i0 - 1]) <= kSlopeColumns) --i0;
      const double m = ls_slope(ws_.track_c.data(), ws_.track_r.data(), i0, n - 1);
      const double pred = ws_.track_r[n - 1] + m * (c - ws_.track_c[n - 1]);
      const float a = ws_.cand1[c], b = ws_.cand2[c];
      const bool na = std::isfinite(a) && std::abs(a - pred) <= tol;
      const bool nb = std::isfinite(b) && std::abs(b - pred) <= tol;
      if (na && nb) break;
      if (!na && !nb) {
        if (pending >= 0 || ++miss > kMaxTrackGap) break;
        continue;
      }
      if (miss > kMaxMiss && pending < 0) {
        pending = static_cast<int>(ws_.ext_c.size());
        pending_track = ws_.track_c.size();
      }
      miss = 0;
      const float r = na ? a : b;
      ws_.claimed[c] = 1;
      ws_.track_c.push_back(c);
      ws_.track_r.push_back(r);
      ws_.ext_c.push_back(c);
      ws_.ext_r[c] = r;
      if (pending >= 0 && static_cast<int>(ws_.ext_c.size()) - pending >= kConfirm) pending = -1;
    }
    if (pending >= 0 && !joined) {
      for (std::size_t k = static_cast<std::size_t>(pending); k < ws_.ext_c.size(); ++k) {
        ws_.claimed[ws_.ext_c[k]] = 0;
        ws_.ext_r[ws_.ext_c[k]] = std::numeric_limits<float>::quiet_NaN();
      }
      ws_.ext_c.resize(static_cast<std::size_t>(pending));
      ws_.track_c.resize(pending_track);
      ws_.track_r.resize(pending_track);
    }
  }

  void track() {
    const int n = static_cast<int>(ws_.mc.size());
    if (n == 0 || !two_candidates()) return;
    int c_lo = w_, c_hi = -1;
    for (int c = 0; c < w_; ++c) {
      if (ws_.top[c] > ws_.bottom[c]) continue;
      c_lo = std::min(c_lo, c);
      c_hi = std::max(c_hi, c);
    }
    constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
    ws_.claimed.assign(static_cast<std::size_t>(w_), 0);
    ws_.ext_r.assign(static_cast<std::size_t>(w_), kNaN);  // per column: the row, kept or tracked
    ws_.es.assign(static_cast<std::size_t>(w_), 0);        // per column: a span starts there
    for (int j = 0; j < n; ++j) {
      ws_.claimed[ws_.mc[j]] = 1;
      ws_.ext_r[ws_.mc[j]] = ws_.mr[j];
      ws_.es[ws_.mc[j]] = ws_.span_start[j];
    }
    int added = 0;
    auto run = [&](int j, int dir) {
      // The history: up to kSlopePoints points of the same span from j away from dir.
      ws_.track_c.clear();
      ws_.track_r.clear();
      int k = j;
      for (int m = 0; m < kSlopePoints; ++m) {
        ws_.track_c.push_back(ws_.mc[k]);
        ws_.track_r.push_back(ws_.mr[k]);
        if (dir > 0 ? (k == 0 || ws_.span_start[k]) : (k + 1 >= n || ws_.span_start[k + 1])) break;
        k -= dir;
      }
      std::reverse(ws_.track_c.begin(), ws_.track_c.end());
      std::reverse(ws_.track_r.begin(), ws_.track_r.end());
      ws_.ext_c.clear();
      track_from(ws_.mc[j], dir, c_lo, c_hi);
      return static_cast<int>(ws_.ext_c.size());
    };
    for (int j = 0; j < n; ++j) {
      // Right ends first (then the left end of the next piece stops at what they took).
      if (j + 1 < n && ws_.mc[j + 1] == ws_.mc[j] + 1) continue;
      added += run(j, +1);
    }
    for (int j = n - 1; j >= 0; --j) {
      if (j > 0 && ws_.mc[j - 1] == ws_.mc[j] - 1) continue;
      const int got = run(j, -1);
      added += got;
      if (got > 0 && ws_.span_start[j]) {
        ws_.es[ws_.mc[j]] = 0;
        ws_.es[ws_.ext_c.back()] = 1;  // the span now starts at its leftmost tracked column
      }
    }
    res_.diagnostics.columns_tracked = added;
    ws_.mc.clear();
    ws_.mr.clear();
    ws_.span_start.clear();
    for (int c = 0; c < w_; ++c) {
      if (!std::isfinite(ws_.ext_r[c])) continue;
      ws_.mc.push_back(c);
      ws_.mr.push_back(ws_.ext_r[c]);
      ws_.span_start.push_back(ws_.es[c]);
    }
  }

  // ---- Faint ends at gaps ------------------------------------------------------------------
  // Where the stripe fades into a gap (a laser gap, a weak stretch) its last columns are faint and
  // their centre of mass is pulled by whatever else is there (haze, a spot, a reflection): the end
  // of a piece next to a gap of more than kMaxMiss columns is dropped while it lies more than
  // kEndDeviationPx from the straight line through the next kEndFit points of its piece (at most
  // kMaxTrim columns per end). The gap stage then bridges from points that are on the stripe.
  // With a roll path only (in whole-image mode the ends are where texture competes, and the
  // reference method's pieces are kept as they are).
  void trim_gap_ends() {
    constexpr int kGap = 4, kEndFit = 8, kMaxTrim = 3;
    constexpr double kEndDeviationPx = 0.5;
    const int n = static_cast<int>(ws_.mc.size());
    if (n < 2 * kEndFit || !two_candidates()) return;
    const int* mc = ws_.mc.data();
    const float* mr = ws_.mr.data();
    ws_.keep.assign(static_cast<std::size_t>(n), 1);
    // Trims from index e inwards (step +1 or -1): the points e, e+step, ... while they deviate.
    auto trim = [&](int e, int step) {
      for (int t = 0; t < kMaxTrim; ++t) {
        const int i = e + t * step;
        const int f0 = i + step, f1 = i + kEndFit * step;
        if (f1 < 0 || f1 >= n) return;
        const int lo = std::min(f0, f1), hi = std::max(f0, f1);
        if (mc[hi] - mc[lo] > 2 * kEndFit) return;  // the fit points are not one stretch
        const double pred = ls_line_at(mc, mr, lo, hi, mc[i]);
        if (std::abs(mr[i] - pred) <= kEndDeviationPx) return;
        ws_.keep[i] = 0;
        ws_.trimmed[mc[i]] = 1;
      }
    };
    for (int j = 0; j + 1 < n; ++j) {
      if (mc[j + 1] - mc[j] - 1 < kGap) continue;
      trim(j, -1);
      trim(j + 1, +1);
    }
    keep_marked_points(true);
  }

  // Keeps the points whose ws_.keep is set, in order. carry_span_starts: a dropped point that
  // began a spline passes that on to the next point kept.
  void keep_marked_points(bool carry_span_starts) {
    const int n = static_cast<int>(ws_.mc.size());
    int k = 0;
    bool start_next = false;
    for (int j = 0; j < n; ++j) {
      if (!ws_.keep[j]) {
        start_next = carry_span_starts && (start_next || ws_.span_start[j]);
        continue;
      }
      ws_.mc[k] = ws_.mc[j];
      ws_.mr[k] = ws_.mr[j];
      ws_.span_start[k] = static_cast<char>(ws_.span_start[j] || start_next);
      start_next = false;
      ++k;
    }
    ws_.mc.resize(static_cast<std::size_t>(k));
    ws_.mr.resize(static_cast<std::size_t>(k));
    ws_.span_start.resize(static_cast<std::size_t>(k));
  }

  // ---- Pieces off the stripe that its neighbours continue across -------------------------
  // Where the stripe is weak (a weak stretch, a laser gap), a stray line beside it can be the only
  // candidate of its columns and form pieces of its own, which tracking and the gap stage then
  // join to the stripe (a step of a few pixels across a short gap is within gap_tolerance()).
  // The pieces here are the runs of kept points (a new one at each spline start and at each gap
  // of more than kRunGap columns). A group G of 1 to kMaxGroup consecutive pieces between the
  // pieces L and R is dropped where
  //  - L and R continue each other across G (the gap stage's test: the Hermite bridge from L's
  //    last point to R's first meets both within gap_tolerance(), over at most max_gap_columns,
  //    or over more where the gap stage would join L to G and G to R),
  //  - G continues neither: each end of each of its pieces lies more than link_epsilon_px off
  //    that bridge, and G's outer ends also off the straight extrapolation of the neighbour next
  //    to them (its end slope),
  //  - and G has fewer points than the stripe on each side of it (L or R with up to kMaxChain
  //    pieces beyond it that continue it, the same test).
  // The gap stage then bridges L to R; it re-detects the stripe under G except where G lies
  // within the centre-of-mass window (peak_half_window_px + 1 + link_epsilon_px) of the bridge,
  // where G would pull what is found there. Where the neighbours do not continue each other, G
  // stays: a wrong link is worse than a gap, but so is removing the stripe on no evidence.
  // At the ends of the stripe, where there is no R: the first or last 1 to kMaxGroup pieces G are
  // dropped where the gap stage would join them to the stripe beside them (piece N) only across
  // a step: the extrapolations miss by more than 2 link_epsilon_px, and so does the level step
  // (the level difference across the gap less what the mean of the two slopes accounts for:
  // zero for a curve of constant curvature, the offset for a line parallel to the stripe), from
  // the least-squares lines through the kSlopePoints points of each side next to the gap but
  // the kEndFit at the gap (a faint end bends; both pieces need that many points); and G has at
  // most a quarter of the points of the stripe beyond N (kEndShare).
  void drop_stray_pieces() {
    constexpr int kRunGap = 3;
    constexpr int kMaxChain = 4;  // pieces counted beyond each neighbour
    constexpr int kMaxGroup = 4;  // pieces dropped together
    constexpr int kEndShare = 4;  // an end group: at most a quarter of the stripe beside it
    constexpr int kEndFit = 8;    // end points left out of the step's lines
    const int n = static_cast<int>(ws_.mc.size());
    if (n == 0 || !two_candidates()) return;
    const int* mc = ws_.mc.data();
    const float* mr = ws_.mr.data();
    const double eps = p_.link_epsilon_px;
    // Pieces [first, last] as index ranges into mc.
    ws_.piece_first.clear();
    ws_.piece_last.clear();
    for (int i = 0; i < n; ++i) {
      if (i == 0 || ws_.span_start[i] || mc[i] - mc[i - 1] - 1 > kRunGap) ws_.piece_first.push_back(i);
      if (i + 1 == n || ws_.span_start[i + 1] || mc[i + 1] - mc[i] - 1 > kRunGap) ws_.piece_last.push_back(i);
    }
    const int np = static_cast<int>(ws_.piece_first.size());
    if (np < 3) return;
    ws_.piece_alive.assign(static_cast<std::size_t>(np), 1);
    auto size = [&](int k) { return ws_.piece_last[k] - ws_.piece_first[k] + 1; };
    // The Hermite from the end of piece a to the start of piece b (a before b), slopes from up to
    // kSlopePoints of each within kSlopeColumns.
    auto link = [&](int a, int b) {
      const int ja = ws_.piece_last[a], jb = ws_.piece_first[b];
      int l0 = ja;
      while (l0 > ws_.piece_first[a] && ja - l0 < kSlopePoints && mc[ja] - mc[l0 - 1] <= kSlopeColumns) --l0;
      int r1 = jb;
      while (r1 < ws_.piece_last[b] && r1 - jb < kSlopePoints && mc[r1 + 1] - mc[jb] <= kSlopeColumns) ++r1;
      return Hermite{static_cast<double>(mc[ja]), mr[ja], ls_slope(mc, mr, l0, ja),
                     static_cast<double>(mc[jb]), mr[jb], ls_slope(mc, mr, jb, r1)};
    };
    auto joins = [&](int a, int b) {
      if (mc[ws_.piece_first[b]] - mc[ws_.piece_last[a]] - 1 > p_.max_gap_columns) return false;
      const Hermite h = link(a, b);
      return continues(h, gap_tolerance(h));
    };
    auto alive_step = [&](int k, int dir) {
      for (k += dir; k >= 0 && k < np; k += dir)
        if (ws_.piece_alive[k]) return k;
      return -1;
    };
    // Points of piece k and of the pieces beyond it (direction dir) that continue it.
    auto chain = [&](int k, int dir) {
      int total = size(k);
      for (int m = 0; m < kMaxChain; ++m) {
        const int nx = alive_step(k, dir);
        if (nx < 0 || !(dir > 0 ? joins(k, nx) : joins(nx, k))) break;
        total += size(nx);
        k = nx;
      }
      return total;
    };
    auto& d = res_.diagnostics;
    bool changed = true;
    while (changed) {
      changed = false;
      for (int k = alive_step(-1, +1); k >= 0 && !changed; k = alive_step(k, +1)) {
        const int l = alive_step(k, -1);
        if (l < 0) continue;
        // The group G of pieces k .. e (up to kMaxGroup of them) between l and r.
        int e = k, g_size = size(k);
        for (int m = 1; m <= kMaxGroup && !changed; ++m) {
          if (m > 1) {
            e = alive_step(e, +1);
            if (e < 0) break;
            g_size += size(e);
          }
          const int r = alive_step(e, +1);
          if (r < 0) break;
          // L and R continue each other; across more than max_gap_columns too where the gap
          // stage would join L, G and R into one stripe (L to G and G to R within it).
          const Hermite h = link(l, r);
          if (!joins(l, r) && !(continues(h, gap_tolerance(h)) && joins(l, k) && joins(e, r))) continue;
          const int i0 = ws_.piece_first[k], i1 = ws_.piece_last[e];
          // Each end of each piece of G off the bridge; G's outer ends also off the straight
          // extrapolation of the neighbour next to them (h.m0, h.m1: their end slopes).
          bool off = std::abs(mr[i0] - (h.y0 + h.m0 * (mc[i0] - h.x0))) > eps &&
                     std::abs(mr[i1] - (h.y1 + h.m1 * (mc[i1] - h.x1))) > eps;
          for (int q = k; off && q >= 0 && q <= e; q = alive_step(q, +1)) {
            const int f = ws_.piece_first[q], t = ws_.piece_last[q];
            off = std::abs(mr[f] - h(mc[f])) > eps && std::abs(mr[t] - h(mc[t])) > eps;
          }
          if (!off || g_size >= chain(l, -1) || g_size >= chain(r, +1)) continue;
          // Where G runs within the centre-of-mass window of the bridge, it would pull what the
          // gap stage re-detects there towards it: those columns are bridged, not re-detected.
          const double near = p_.peak_half_window_px + 1 + eps;
          for (int q = k; q >= 0 && q <= e; q = alive_step(q, +1)) {
            for (int i = ws_.piece_first[q]; i <= ws_.piece_last[q]; ++i)
              if (std::abs(mr[i] - h(mc[i])) <= near) ws_.trimmed[mc[i]] = 1;
            ws_.piece_alive[q] = 0;
            ++d.pieces_dropped;
          }
          changed = true;
        }
      }
    }
    // The ends: G = the first (last) pieces up to e, N = the piece after (before) them.
    auto step = [&](const Hermite& h) { return std::abs(h.y1 - h.y0 - 0.5 * (h.m0 + h.m1) * (h.x1 - h.x0)); };
    for (const int dir : {+1, -1}) {
      int e = alive_step(dir > 0 ? -1 : np, dir);
      int g_size = 0;
      for (int m = 1; m <= kMaxGroup && e >= 0; ++m) {
        g_size += size(e);
        const int nb = alive_step(e, dir);
        if (nb < 0) break;
        const int a = dir > 0 ? e : nb, b = dir > 0 ? nb : e;  // a before b
        const Hermite h = link(a, b);
        // The step from the least-squares lines through each side's kSlopePoints points next to
        // the gap but the last kEndFit (a faint end bends), where both sides have that many.
        const bool firm = size(a) >= kEndFit + kSlopePoints && size(b) >= kEndFit + kSlopePoints;
        Hermite lines = h;
        if (firm) {
          const int la1 = ws_.piece_last[a] - kEndFit, la0 = la1 - kSlopePoints + 1;
          const int lb0 = ws_.piece_first[b] + kEndFit, lb1 = lb0 + kSlopePoints - 1;
          lines.y0 = ls_line_at(mc, mr, la0, la1, h.x0);
          lines.m0 = ls_slope(mc, mr, la0, la1);
          lines.y1 = ls_line_at(mc, mr, lb0, lb1, h.x1);
          lines.m1 = ls_slope(mc, mr, lb0, lb1);
        }
        if (firm && joins(a, b) && !continues(h, 2 * eps) && step(lines) > 2 * eps && kEndShare * g_size <= chain(nb, dir)) {
          for (int q = alive_step(dir > 0 ? -1 : np, dir); q >= 0; q = alive_step(q, dir)) {
            ws_.piece_alive[q] = 0;
            ++d.pieces_dropped;
            if (q == e) break;
          }
          break;
        }
        e = nb;
      }
    }
    ws_.keep.assign(static_cast<std::size_t>(n), 1);
    for (int p = 0; p < np; ++p) {
      if (ws_.piece_alive[p]) continue;
      for (int i = ws_.piece_first[p]; i <= ws_.piece_last[p]; ++i) ws_.keep[i] = 0;
    }
    keep_marked_points(false);
  }

  // ---- Step 5: split, remove short splines and islands ---------------------------------------
  void link() {
    auto& d = res_.diagnostics;
    const int n = static_cast<int>(ws_.pc.size());
    // Runs of peaks separated by more than kRunGap columns are split apart before the spline
    // fit, so that a spline is kept only for min_spline_points nearly contiguous columns with one
    // candidate each: the ambiguous columns left out between two short pieces would otherwise let
    // one smooth spline join them (a stray line seen alone in two laser gaps) and count them as
    // one long spline. Tracking and the gap stage join the runs that continue each other.
    constexpr int kRunGap = 3;
    ws_.spans.clear();
    for (int i0 = 0; i0 < n;) {
      int i1 = i0;
      while (i1 + 1 < n && (!two_candidates() || ws_.pc[i1 + 1] - ws_.pc[i1] <= kRunGap)) ++i1;
      split_peaks(ws_.pc.data() + i0, ws_.pr.data() + i0, i1 - i0 + 1, p_.link_epsilon_px, p_.link_knot_spacing,
                  ws_.run_spans, ws_.split);
      for (PeakSpan sp : ws_.run_spans) {
        sp.first += i0;
        sp.last += i0;
        ws_.spans.push_back(sp);
      }
      i0 = i1 + 1;
    }
    const int ns = static_cast<int>(ws_.spans.size());
    d.splines_found = ns;
    ws_.keep.assign(static_cast<std::size_t>(ns), 0);
    for (int i = 0; i < ns; ++i) ws_.keep[i] = ws_.spans[i].size() >= p_.min_spline_points;
    if (p_.remove_islands) remove_islands();
    ws_.kept.clear();
    double sum_sq = 0.0;
    int count = 0;
    for (int i = 0; i < ns; ++i) {
      if (!ws_.keep[i]) continue;
      ws_.kept.push_back(i);
      sum_sq += ws_.spans[i].sum_sq_px2;
      count += ws_.spans[i].size();
    }
    d.splines_kept = static_cast<int>(ws_.kept.size());
    d.splines_removed = ns - d.splines_kept;
    d.residual_rms_px = count > 0 ? std::sqrt(sum_sq / count) : 0.0;
    ws_.mc.clear();
    ws_.mr.clear();
    ws_.span_start.clear();
    for (const int i : ws_.kept) {
      for (int k = ws_.spans[i].first; k <= ws_.spans[i].last; ++k) {
        ws_.mc.push_back(ws_.pc[k]);
        ws_.mr.push_back(ws_.pr[k]);
        ws_.span_start.push_back(k == ws_.spans[i].first ? 1 : 0);
      }
    }
  }

  void remove_islands() {
    const int ns = static_cast<int>(ws_.spans.size());
    const int* c = ws_.pc.data();
    const float* r = ws_.pr.data();
    bool changed = true;
    while (changed) {
      changed = false;
      ws_.kept.clear();
      for (int i = 0; i < ns; ++i)
        if (ws_.keep[i]) ws_.kept.push_back(i);
      for (std::size_t k = 1; k + 1 < ws_.kept.size(); ++k) {
        const PeakSpan& l = ws_.spans[ws_.kept[k - 1]];
        const PeakSpan& s = ws_.spans[ws_.kept[k]];
        const PeakSpan& rt = ws_.spans[ws_.kept[k + 1]];
        if (s.size() >= std::min(l.size(), rt.size())) continue;
        const int gap = c[rt.first] - c[l.last] - 1;
        if (gap > p_.max_gap_columns) continue;
        // Predict across the island from the neighbours' ends.
        const double ml = ls_slope(c, r, std::max(l.first, l.last - kSlopePoints), l.last);
        const double mr = ls_slope(c, r, rt.first, std::min(rt.last, rt.first + kSlopePoints));
        const Hermite hm{static_cast<double>(c[l.last]), r[l.last], ml,
                         static_cast<double>(c[rt.first]), r[rt.first], mr};
        if (!continues(hm, gap_tolerance(hm))) continue;
        const double tol = 2.0 * p_.link_epsilon_px;
        if (std::abs(r[s.first] - hm(c[s.first])) > tol && std::abs(r[s.last] - hm(c[s.last])) > tol) {
          ws_.keep[ws_.kept[k]] = 0;
          changed = true;
          break;
        }
      }
    }
  }

  // Largest mismatch of the two sides' extrapolations for which a gap is bridged (px).
  [[nodiscard]] double gap_tolerance(const Hermite& h) const {
    return std::min(p_.max_gap_mismatch_px, p_.link_epsilon_px + p_.gap_mismatch_per_column_px * (h.x1 - h.x0));
  }

  // ---- Step 5, stage 3: fill the gaps between kept points ---------------------------------
  // Re-detection first, then the smoothing (stage 4), then the splines through the smoothed rows.
  void fill_gaps() {
    auto& d = res_.diagnostics;
    const int n = static_cast<int>(ws_.mc.size());
    const int* mc = ws_.mc.data();
    const float* mr = ws_.mr.data();
    const double eps = p_.link_epsilon_px;
    for (int j = 0; j < n; ++j) {
      res_.points[mc[j]] = {mr[j], PointState::kMeasured, PointRegion::kSurface};
    }
    d.columns_measured += n;
    ws_.accepted_c.clear();
    ws_.accepted_r.clear();
    ws_.gap_fills.clear();
    for (int j = 0; j + 1 < n; ++j) {
      const int gap = mc[j + 1] - mc[j] - 1;
      if (gap == 0) {
        // Two splines side by side: a break unless they continue each other within epsilon.
        if (ws_.span_start[j + 1] && !continues(bridge(mc, mr, n, j), eps)) ws_.brk[mc[j + 1]] = 1;
        continue;
      }
      if (gap > p_.max_gap_columns) continue;
      const Hermite pred = bridge(mc, mr, n, j);
      if (!continues(pred, gap_tolerance(pred))) continue;
      // Re-detect in a narrow band around the prediction: the stripe may be under a removed
      // streak or reflection, or weak but present.
      const int acc0 = static_cast<int>(ws_.accepted_c.size());
      for (int c = mc[j] + 1; c < mc[j + 1]; ++c) {
        ws_.bridged[c] = 1;
        if (ws_.trimmed[c]) continue;  // a faint end dropped by trim_gap_ends()
        const double y = pred(c);
        int a = static_cast<int>(std::floor(y - eps));
        int b = static_cast<int>(std::ceil(y + eps));
        if (ws_.top[c] <= ws_.bottom[c]) {
          a = std::max<int>(a, ws_.top[c]);
          b = std::min<int>(b, ws_.bottom[c]);
        }
        if (a > b) continue;
        const Peak pk = detail::detect_in_column<T>(img_, c, a, b, cfg_, d.pixels_read);
        if (pk.significant && std::abs(pk.row - y) <= eps) {
          ws_.accepted_c.push_back(c);
          ws_.accepted_r.push_back(pk.row);
          res_.points[c] = {pk.row, PointState::kMeasured, PointRegion::kSurface};
          ++d.columns_measured;
        }
      }
      ws_.gap_fills.push_back({j, acc0, static_cast<int>(ws_.accepted_c.size())});
    }
    smooth();
    // A new spline through the neighbours' ends and the agreeing points (smoothed rows);
    // interpolate the rest.
    for (const auto& g : ws_.gap_fills) {
      const int j = g.j;
      auto knot = [&](int c) {
        ws_.kx.push_back(c);
        ws_.ky.push_back(res_.points[c].row);
      };
      ws_.kx.clear();
      ws_.ky.clear();
      for (int k = std::max(0, j - 8); k <= j; k += 4) {
        if (mc[j] - mc[k] > 16) continue;
        knot(mc[k]);
      }
      if (ws_.kx.empty() || ws_.kx.back() != mc[j]) knot(mc[j]);
      for (int k = g.acc0; k < g.acc1; ++k) knot(ws_.accepted_c[k]);
      for (int k = j + 1; k < n && k <= j + 9; k += 4) {
        if (mc[k] - mc[j + 1] > 16) break;
        knot(mc[k]);
      }
      // Knots must be strictly increasing (they are: columns are sorted and distinct).
      if (!ws_.spline.fit(ws_.kx, ws_.ky)) continue;
      bool any = false;
      std::size_t interval = 0;
      for (int c = mc[j] + 1; c < mc[j + 1]; ++c) {
        if (res_.points[c].state != PointState::kNone) continue;
        res_.points[c] = {static_cast<float>(ws_.spline.at_increasing(c, interval)), PointState::kFilled,
                          PointRegion::kSurface};
        ++d.columns_filled;
        any = true;
      }
      if (any || g.acc1 > g.acc0) ++d.gaps_filled;
    }
  }

  // ---- Step 5, stage 4: smoothing along the stripe ----------------------------------------
  // Savitzky-Golay coefficients (quadratic, value at the centre) for half widths 0..H.
  void sg_table(int H) {
    if (ws_.sg_half == H) return;
    const int len = 2 * H + 1;
    ws_.sg.assign(static_cast<std::size_t>((H + 1) * len), 0.0);
    for (int h = 0; h <= H; ++h) {
      double* g = ws_.sg.data() + static_cast<std::size_t>(h * len);
      if (h < 2) {
        g[0] = 1.0;  // a quadratic through 1 or 3 points is the point itself
        continue;
      }
      const double den = (2.0 * h - 1.0) * (2.0 * h + 1.0) * (2.0 * h + 3.0);
      for (int k = -h; k <= h; ++k) g[k + h] = 3.0 * (3.0 * h * h + 3.0 * h - 1.0 - 5.0 * k * k) / den;
    }
    ws_.sg_half = H;
  }

  // True if the measured columns a < b belong to one piece of stripe: same region, no break,
  // every column between them filled or in a gap to be filled.
  bool same_piece(int a, int b) const {
    const StripePoint& pa = res_.points[a];
    if (res_.points[b].region != pa.region || ws_.brk[b]) return false;
    for (int c = a + 1; c < b; ++c) {
      if (ws_.brk[c]) return false;
      if (res_.points[c].state == PointState::kNone && !ws_.bridged[c]) return false;
      if (res_.points[c].state != PointState::kNone && res_.points[c].region != pa.region) return false;
    }
    return true;
  }

  void smooth() {
    const int H = p_.smooth_half_columns;
    if (H < 2) return;
    sg_table(H);
    ws_.sc.clear();
    ws_.sy.clear();
    for (int c = 0; c < w_; ++c) {
      if (res_.points[c].state != PointState::kMeasured) continue;
      ws_.sc.push_back(c);
      ws_.sy.push_back(res_.points[c].row);
    }
    const int n = static_cast<int>(ws_.sc.size());
    ws_.sm.resize(static_cast<std::size_t>(n));
    const int* sc = ws_.sc.data();
    const double* sy = ws_.sy.data();
    double* sm = ws_.sm.data();
    const int len = 2 * H + 1;
    int i0 = 0;
    while (i0 < n) {
      int i1 = i0;
      while (i1 + 1 < n && same_piece(sc[i1], sc[i1 + 1])) ++i1;
      const int cf = sc[i0], cl = sc[i1];
      for (int i = i0; i <= i1; ++i) {
        const int c = sc[i];
        const int h = std::min({H, c - cf, cl - c});
        if (h < 2) {
          sm[i] = sy[i];
        } else if (i - h >= i0 && i + h <= i1 && sc[i - h] == c - h && sc[i + h] == c + h) {
          // Every column of the window measured: the Savitzky-Golay filter (symmetric).
          const double* g = ws_.sg.data() + static_cast<std::size_t>(h * len) + h;
          double v0 = g[0] * sy[i], v1 = 0.0;
          for (int k = 1; k < h; k += 2) {
            v0 += g[k] * (sy[i - k] + sy[i + k]);
            v1 += g[k + 1] * (sy[i - k - 1] + sy[i + k + 1]);
          }
          if (h % 2 == 1) v0 += g[h] * (sy[i - h] + sy[i + h]);
          sm[i] = v0 + v1;
        } else {
          // Some columns of the window not measured (filled or in a gap): the measured ones.
          const int lo = static_cast<int>(std::lower_bound(sc + i0, sc + i, c - h) - sc);
          const int hi = static_cast<int>(std::upper_bound(sc + i, sc + i1 + 1, c + h) - sc) - 1;
          sm[i] = local_quadratic(sc, sy, lo, hi, c, sy[i]);
        }
      }
      i0 = i1 + 1;
    }
    for (int i = 0; i < n; ++i) res_.points[sc[i]].row = static_cast<float>(sm[i]);
    refill_roll();
  }

  // Value at column c of the least-squares quadratic through points [lo, hi]; `fallback` if the
  // points do not determine one (fewer than 5, or all on one side).
  static double local_quadratic(const int* sc, const double* sy, int lo, int hi, int c, double fallback) {
    if (hi - lo + 1 < 5 || sc[lo] >= c || sc[hi] <= c) return fallback;
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0, s4 = 0, t0 = 0, t1 = 0, t2 = 0;
    for (int k = lo; k <= hi; ++k) {
      const double x = sc[k] - c, x2 = x * x, y = sy[k] - fallback;
      s0 += 1.0;
      s1 += x;
      s2 += x2;
      s3 += x2 * x;
      s4 += x2 * x2;
      t0 += y;
      t1 += y * x;
      t2 += y * x2;
    }
    // Cramer's rule for the constant term of [s0 s1 s2; s1 s2 s3; s2 s3 s4] q = [t0 t1 t2].
    const double det = s0 * (s2 * s4 - s3 * s3) - s1 * (s1 * s4 - s3 * s2) + s2 * (s1 * s3 - s2 * s2);
    if (!(std::abs(det) > 1e-9)) return fallback;
    const double num = t0 * (s2 * s4 - s3 * s3) - s1 * (t1 * s4 - s3 * t2) + s2 * (t1 * s3 - s2 * t2);
    return fallback + num / det;
  }

  // Roll-path columns filled along the quadratic, re-interpolated between the smoothed rows of
  // the measured columns around them.
  void refill_roll() {
    if (!p_.roll_path) return;
    const RollPath& rp = *p_.roll_path;
    int c = 0;
    while (c < w_) {
      const StripePoint& pt = res_.points[c];
      if (pt.state != PointState::kFilled || pt.region != PointRegion::kRollPath) {
        ++c;
        continue;
      }
      int e = c;
      while (e + 1 < w_ && res_.points[e + 1].state == PointState::kFilled &&
             res_.points[e + 1].region == PointRegion::kRollPath)
        ++e;
      const int a = c - 1, b = e + 1;
      if (a >= 0 && b < w_ && res_.points[a].state == PointState::kMeasured &&
          res_.points[b].state == PointState::kMeasured && res_.points[a].region == PointRegion::kRollPath &&
          res_.points[b].region == PointRegion::kRollPath) {
        const double off0 = res_.points[a].row - rp.row_at(a), off1 = res_.points[b].row - rp.row_at(b);
        for (int g = c; g <= e; ++g) {
          const double t = static_cast<double>(g - a) / (b - a);
          res_.points[g].row = static_cast<float>(rp.row_at(g) + off0 + t * (off1 - off0));
        }
      }
      c = e + 1;
    }
  }

  void finish_status() {
    int first = -1, last = -1;
    bool roll = false;
    for (int c = 0; c < w_; ++c) {
      const StripePoint& pt = res_.points[c];
      if (pt.state == PointState::kNone) continue;
      if (pt.region == PointRegion::kSurface) {
        if (first < 0) first = c;
        last = c;
      } else {
        roll = true;
      }
    }
    res_.surface_first_column = first;
    res_.surface_last_column = last;
    res_.status = first >= 0 ? ExtractionStatus::kOk
                             : (roll ? ExtractionStatus::kNoStrip : ExtractionStatus::kNoStripe);
  }

  const cv::Mat& img_;
  const ExtractionParams& p_;
  StripeExtractor::Workspace& ws_;
  ExtractionResult& res_;
  PeakConfig cfg_;
  PeakConfig cfg_global_;  // the global area's peaks: also their width where the thin-line test is on
  int w_, h_;
};

void reset_result(ExtractionResult& res, int w, int h) {
  res.status = ExtractionStatus::kNoStripe;
  res.message.clear();
  res.width = w;
  res.height = h;
  res.points.assign(static_cast<std::size_t>(w), StripePoint{});
  res.roll_left_end = -1;
  res.roll_right_begin = -1;
  res.surface_first_column = -1;
  res.surface_last_column = -1;
  res.local_top.assign(static_cast<std::size_t>(w), -1);
  res.local_bottom.assign(static_cast<std::size_t>(w), -1);
  res.global_top.assign(static_cast<std::size_t>(w), -1);
  res.global_bottom.assign(static_cast<std::size_t>(w), -1);
  res.diagnostics = {};
}

}  // namespace

StripeExtractor::StripeExtractor(ExtractionParams params)
    : params_(std::move(params)), ws_(std::make_unique<Workspace>()) {
  params_ok_ = params_.validate(&params_error_);
}

StripeExtractor::~StripeExtractor() = default;
StripeExtractor::StripeExtractor(StripeExtractor&&) noexcept = default;
StripeExtractor& StripeExtractor::operator=(StripeExtractor&&) noexcept = default;

bool StripeExtractor::set_params(const ExtractionParams& params, std::string* error) {
  std::string why;
  if (!params.validate(&why)) {
    if (error) *error = why;
    return false;
  }
  params_ = params;
  params_ok_ = true;
  params_error_.clear();
  return true;
}

void StripeExtractor::extract(const cv::Mat& image, ExtractionResult& result) noexcept {
  try {
    result.message.clear();
    if (!params_ok_) {
      reset_result(result, 0, 0);
      result.status = ExtractionStatus::kBadParams;
      result.message = params_error_;
      return;
    }
    if (image.empty() || image.dims != 2 || (image.type() != CV_8UC1 && image.type() != CV_16UC1)) {
      reset_result(result, 0, 0);
      result.status = ExtractionStatus::kBadImage;
      result.message = "expected a non-empty CV_8UC1 or CV_16UC1 image";
      return;
    }
    if (image.rows > kMaxRows) {
      reset_result(result, 0, 0);
      result.status = ExtractionStatus::kBadImage;
      result.message = "image has more than 32000 rows";
      return;
    }
    reset_result(result, image.cols, image.rows);
    if (image.type() == CV_8UC1) {
      Run<std::uint8_t>(image, params_, *ws_, result)();
    } else {
      Run<std::uint16_t>(image, params_, *ws_, result)();
    }
  } catch (const std::exception& e) {
    result.status = ExtractionStatus::kInternalError;
    try {
      result.message = e.what();
    } catch (...) {
    }
  } catch (...) {
    result.status = ExtractionStatus::kInternalError;
  }
}

ExtractionResult StripeExtractor::extract(const cv::Mat& image) noexcept {
  ExtractionResult result;
  extract(image, result);
  return result;
}

ExtractionResult extract_stripe(const cv::Mat& image, const ExtractionParams& params) noexcept {
  try {
    StripeExtractor ex(params);
    return ex.extract(image);
  } catch (...) {
    ExtractionResult r;
    r.status = ExtractionStatus::kInternalError;
    return r;
  }
}

RollPathFit fit_roll_path(const std::vector<cv::Mat>& frames, const ExtractionParams& params) noexcept {
  RollPathFit out;
  try {
    ExtractionParams p = params;
    p.roll_path.reset();
    StripeExtractor ex(p);
    std::vector<double> xs, ys;
    int width = 0;
    ExtractionResult r;
    for (const cv::Mat& f : frames) {
      ex.extract(f, r);
      if (r.status == ExtractionStatus::kBadImage || r.status == ExtractionStatus::kBadParams ||
          r.status == ExtractionStatus::kInternalError) {
        out.message = "frame not usable: " + r.message;
        return out;
      }
      width = std::max(width, r.width);
      for (int c = 0; c < r.width; ++c) {
        if (r.points[c].state != PointState::kMeasured) continue;
        xs.push_back(c);
        ys.push_back(r.points[c].row);
      }
    }
    if (width == 0 || static_cast<int>(xs.size()) * 3 < width) {
      out.message = "the stripe was measured in fewer than a third of the columns";
      return out;
    }
    // Least squares in a normalised abscissa u = (x - h) / h for conditioning.
    const double h = 0.5 * width;
    std::vector<char> use(xs.size(), 1);
    double q[3] = {0, 0, 0};
    for (int iter = 0; iter < 4; ++iter) {
      cv::Matx33d ata = cv::Matx33d::zeros();
      cv::Vec3d atb(0, 0, 0);
      int n = 0;
      for (std::size_t i = 0; i < xs.size(); ++i) {
        if (!use[i]) continue;
        const double u = (xs[i] - h) / h;
        const double v[3] = {1.0, u, u * u};
        for (int a = 0; a < 3; ++a) {
          atb[a] += v[a] * ys[i];
          for (int b = 0; b < 3; ++b) ata(a, b) += v[a] * v[b];
        }
        ++n;
      }
      if (n < 3) {
        out.message = "too few points left for the quadratic";
        return out;
      }
      cv::Vec3d sol;
      if (!cv::solve(ata, atb, sol, cv::DECOMP_CHOLESKY)) {
        out.message = "the quadratic fit is singular";
        return out;
      }
      q[0] = sol[0];
      q[1] = sol[1];
      q[2] = sol[2];
      double ss = 0.0, mx = 0.0;
      for (std::size_t i = 0; i < xs.size(); ++i) {
        if (!use[i]) continue;
        const double u = (xs[i] - h) / h;
        const double e = ys[i] - (q[0] + q[1] * u + q[2] * u * u);
        ss += e * e;
        mx = std::max(mx, std::abs(e));
      }
      out.rms_px = std::sqrt(ss / n);
      out.max_abs_px = mx;
      out.columns_used = n;
      const double lim = std::max(3.0 * out.rms_px, 0.5);
      bool dropped = false;
      for (std::size_t i = 0; i < xs.size(); ++i) {
        const double u = (xs[i] - h) / h;
        const double e = ys[i] - (q[0] + q[1] * u + q[2] * u * u);
        const char keep = std::abs(e) <= lim ? 1 : 0;
        if (keep != use[i]) dropped = true;
        use[i] = keep;
      }
      if (!dropped) break;
    }
    out.roll_path.a = q[2] / (h * h);
    out.roll_path.b = q[1] / h - 2.0 * q[2] / h;
    out.roll_path.c = q[0] - q[1] + q[2];
    out.ok = true;
  } catch (const std::exception& e) {
    out.ok = false;
    out.message = e.what();
  } catch (...) {
    out.ok = false;
    out.message = "unknown error";
  }
  return out;
}

}  // namespace flatsight::stripe
