// Per-column peak detection (reference paper 4.2, peak detection), shared by the method and the
// roll-path fit. Internal header.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <type_traits>

#include <opencv2/core/mat.hpp>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "flatsight/stripe/params.hpp"

namespace flatsight::stripe::detail {

/// Thresholds of peak detection in grey levels of the frame being processed.
struct PeakConfig {
  int half_window = 4;
  int outer = 12;
  int refine_iterations = 2;
  double min_contrast = 12.0;  // grey levels
  double k_sigma = 4.0;
  double side_fraction = 0.5;
  // Also measure the RMS width of each peak (Peak::width_sq), for the thin-line test.
  bool want_width = false;

  // 8-bit columns with SSE2 when the rows [arg - reach, arg + reach] fit in 48 bytes and the
  // centre-of-mass span in 16 (peak_half_window_px <= 4, background_outer_px <= 23): byte masks
  // of the two background sides and 16-bit weights of the first window, relative to arg - reach.
  bool fast8 = false;
  alignas(16) std::uint8_t mask_a[48] = {};
  alignas(16) std::uint8_t mask_b[48] = {};
  alignas(16) std::int16_t win_one[16] = {};
  alignas(16) std::int16_t win_k[16] = {};
  alignas(16) std::int16_t win_k2[16] = {};

  static PeakConfig from(const ExtractionParams& p, double white) {
    PeakConfig c;
    c.half_window = p.peak_half_window_px;
    c.outer = p.background_outer_px;
    c.refine_iterations = p.refine_iterations;
    c.min_contrast = p.min_contrast * white;
    c.k_sigma = p.min_contrast_sigma;
    c.side_fraction = p.side_contrast_fraction;
    const int w = c.half_window, reach = std::max(c.outer, w + 3);
    c.fast8 = 2 * reach + 1 <= 48 && 2 * w + 7 <= 16;
    if (c.fast8) {
      for (int k = reach - c.outer; k <= reach - w - 1; ++k) c.mask_a[k] = 0xFF;
      for (int k = reach + w + 1; k <= reach + c.outer; ++k) c.mask_b[k] = 0xFF;
      for (int k = 3; k <= 2 * w + 3; ++k) {
        c.win_one[k] = 1;
        c.win_k[k] = static_cast<std::int16_t>(k);
        c.win_k2[k] = static_cast<std::int16_t>(k * k);
      }
    }
    return c;
  }
};

#if defined(__SSE2__)
inline std::int32_t hsum_epi32(__m128i v) {
  v = _mm_add_epi32(v, _mm_shuffle_epi32(v, _MM_SHUFFLE(1, 0, 3, 2)));
  v = _mm_add_epi32(v, _mm_shuffle_epi32(v, _MM_SHUFFLE(2, 3, 0, 1)));
  return _mm_cvtsi128_si32(v);
}
#endif

/// The noise of the background for the k-sigma test: the variance of the quieter side (about
/// its own mean). A second peak (a stray line, a reflection) on one side of the stripe raises that
/// side's variance; it says nothing about the sensor noise, which the other side still measures.
template <typename A>
inline double quieter_side_variance(A sq_a, A sum_a, int n_a, A sq_b, A sum_b, int n_b) {
  auto var = [](A sq, A sum, int n) {
    if (n <= 0) return -1.0;
    const double m = static_cast<double>(sum) / n;
    return std::max(0.0, static_cast<double>(sq) / n - m * m);
  };
  const double va = var(sq_a, sum_a, n_a), vb = var(sq_b, sum_b, n_b);
  if (va < 0.0) return std::max(vb, 0.0);
  if (vb < 0.0) return va;
  return std::min(va, vb);
}

struct Peak {
  float row = 0.0F;
  float contrast = 0.0F;  // peak - background, grey levels
  bool significant = false;
  int half_plateau = 0;   // half the length of a saturated (flat) top, rows
  float width_sq = 0.0F;  // squared RMS width of (I - background)+ about the row in its window (cfg.want_width)
};

/// The centre of mass from the clipped values v[k] of rows arg - w - 3 + k (k < 2w + 7) and the
/// sums m0, m1 of v and k * v over the first window (k = 3 .. 2w + 3): re-centred windows of the
/// same length 2w+1 with fractional end pixels, `cfg.refine_iterations` times. Sets out.row and
/// out.significant unless the centre is pulled more than w from arg.
template <typename V, typename A>
[[gnu::always_inline]] inline Peak centre_of_mass(const V* v, int w, A m0, A m1, int arg, const PeakConfig& cfg, Peak out) {
  const int span = 2 * w + 7;
  double den = static_cast<double>(m0);
  if (den <= 0.0) return out;
  double y = static_cast<double>(m1) / den;  // in window coordinates (row = arg - w - 3 + y)
  for (int it = 0; it < cfg.refine_iterations; ++it) {
    if (y < w + 1.0 || y > span - w - 2.0) break;  // would leave the rows read
    const double lo = y - w - 0.5, hi = y + w + 0.5;
    const int k0 = static_cast<int>(lo + 0.5), k1 = static_cast<int>(hi + 0.5);  // lo > 0
    const double f0 = (k0 + 0.5) - lo, f1 = hi - (k1 - 0.5);
    const double v0 = static_cast<double>(v[k0]), v1 = static_cast<double>(v[k1]);
    A s0 = 0, s1 = 0;  // the whole pixels k0 < k < k1
    for (int k = k0 + 1; k < k1; ++k) {
      s0 += v[k];
      s1 += static_cast<A>(v[k]) * k;
    }
    const double num = f0 * v0 * k0 + f1 * v1 * k1 + static_cast<double>(s1);
    den = f0 * v0 + f1 * v1 + static_cast<double>(s0);
    if (den <= 0.0) break;
    const double y_new = num / den;
    const bool done = std::abs(y_new - y) < 1e-3;
    y = y_new;
    if (done) break;
  }
  const double row = arg - w - 3 + y;
  if (std::abs(row - arg) > w) return out;  // centre of mass pulled away: not a clean peak
  out.row = static_cast<float>(row);
  out.significant = true;
  return out;
}

/// The squared RMS width of a peak whose maximum is at row `arg`: the second moment of
/// (I - floor)+ over the rows arg - w .. arg + w about its own centre, `col[k]` holding row
/// first + k (rows outside [lo, hi] left out). The floor is the lower of the two background
/// sides' means: a second stripe or a stray line that raises one side does not clip the flanks.
template <typename V>
inline float peak_width_sq(const V* col, int first, int lo, int hi, int arg, int w, double floor) {
  double s0 = 0.0, s1 = 0.0, s2 = 0.0;
  for (int r = std::max(lo, arg - w); r <= std::min(hi, arg + w); ++r) {
    const double v = static_cast<double>(col[r - first]) - floor;
    if (v <= 0.0) continue;
    const double d = r - arg;
    s0 += v;
    s1 += v * d;
    s2 += v * d * d;
  }
  if (!(s0 > 0.0)) return 0.0F;
  const double mean = s1 / s0;
  return static_cast<float>(std::max(0.0, s2 / s0 - mean * mean));
}

#if defined(__SSE2__)
/// evaluate_peak() for an 8-bit column whose rows [arg - reach, arg + reach] are all inside the
/// image (cfg.fast8): the same sums and tests, done on the bytes with SSE2.
inline Peak evaluate_peak_u8(const std::uint8_t* base, std::size_t step, int arg, int reach,
                             double peak_value, const PeakConfig& cfg, long long& pixels_read) {
  Peak out;
  const int w = cfg.half_window;
  alignas(16) std::uint8_t g[48] = {};
  {
    const std::uint8_t* p = base + static_cast<std::size_t>(arg - reach) * step;
    for (int k = 0; k <= 2 * reach; ++k, p += step) g[k] = *p;
  }
  const __m128i z = _mm_setzero_si128();
  __m128i sa = z, sb = z, sqa = z, sqb = z;
  for (int i = 0; i < 48; i += 16) {
    const __m128i v = _mm_load_si128(reinterpret_cast<const __m128i*>(g + i));
    const __m128i a = _mm_and_si128(v, _mm_load_si128(reinterpret_cast<const __m128i*>(cfg.mask_a + i)));
    const __m128i b = _mm_and_si128(v, _mm_load_si128(reinterpret_cast<const __m128i*>(cfg.mask_b + i)));
    sa = _mm_add_epi64(sa, _mm_sad_epu8(a, z));
    sb = _mm_add_epi64(sb, _mm_sad_epu8(b, z));
    const __m128i alo = _mm_unpacklo_epi8(a, z), ahi = _mm_unpackhi_epi8(a, z);
    const __m128i blo = _mm_unpacklo_epi8(b, z), bhi = _mm_unpackhi_epi8(b, z);
    sqa = _mm_add_epi32(sqa, _mm_add_epi32(_mm_madd_epi16(alo, alo), _mm_madd_epi16(ahi, ahi)));
    sqb = _mm_add_epi32(sqb, _mm_add_epi32(_mm_madd_epi16(blo, blo), _mm_madd_epi16(bhi, bhi)));
  }
  const std::int32_t sum_a = _mm_cvtsi128_si32(sa) + _mm_cvtsi128_si32(_mm_unpackhi_epi64(sa, sa));
  const std::int32_t sum_b = _mm_cvtsi128_si32(sb) + _mm_cvtsi128_si32(_mm_unpackhi_epi64(sb, sb));
  const int n_a = cfg.outer - w, n_b = cfg.outer - w, n = n_a + n_b;
  pixels_read += n;
  const std::int32_t sum = sum_a + sum_b;
  const double bg = static_cast<double>(sum) / n;
  const double contrast = peak_value - bg;
  out.contrast = static_cast<float>(contrast);
  if (contrast < cfg.min_contrast || contrast <= 0.0) return out;
  if (cfg.k_sigma > 0.0) {
    const double var = quieter_side_variance(hsum_epi32(sqa), sum_a, n_a, hsum_epi32(sqb), sum_b, n_b);
    if (contrast * contrast < cfg.k_sigma * cfg.k_sigma * var) return out;
  }
  if (cfg.side_fraction > 0.0) {
    const double need = cfg.side_fraction * cfg.min_contrast;
    if (peak_value - static_cast<double>(sum_a) / n_a < need) return out;
    if (peak_value - static_cast<double>(sum_b) / n_b < need) return out;
  }
  // v = n * (I - background), clipped at 0, for the span [arg - w - 3, arg + w + 3]: 16-bit lanes
  // (n * 255 < 32768 here), then the first window's sums by multiply-add.
  const __m128i span = _mm_loadu_si128(reinterpret_cast<const __m128i*>(g + (reach - w - 3)));
  const __m128i vn = _mm_set1_epi16(static_cast<short>(n)), vs = _mm_set1_epi16(static_cast<short>(sum));
  const __m128i vlo = _mm_max_epi16(_mm_sub_epi16(_mm_mullo_epi16(_mm_unpacklo_epi8(span, z), vn), vs), z);
  const __m128i vhi = _mm_max_epi16(_mm_sub_epi16(_mm_mullo_epi16(_mm_unpackhi_epi8(span, z), vn), vs), z);
  auto load16 = [](const std::int16_t* q) { return _mm_load_si128(reinterpret_cast<const __m128i*>(q)); };
  const std::int32_t m0 = hsum_epi32(_mm_add_epi32(_mm_madd_epi16(vlo, load16(cfg.win_one)),
                                                   _mm_madd_epi16(vhi, load16(cfg.win_one + 8))));
  const std::int32_t m1 = hsum_epi32(_mm_add_epi32(_mm_madd_epi16(vlo, load16(cfg.win_k)),
                                                   _mm_madd_epi16(vhi, load16(cfg.win_k + 8))));
  alignas(16) std::int16_t v[16];
  _mm_store_si128(reinterpret_cast<__m128i*>(v), vlo);
  _mm_store_si128(reinterpret_cast<__m128i*>(v + 8), vhi);
  pixels_read += 2 * w + 1;
  out = centre_of_mass(v, w, m0, m1, arg, cfg, out);
  if (cfg.want_width && out.significant) {
    // peak_width_sq() on n * (I - floor)+ of the first window (rows arg - w .. arg + w, the
    // weights 1, k, k^2 of its lanes; n * 255 and 11^2 fit in 16 bits), by multiply-adds.
    const __m128i fl = _mm_set1_epi16(static_cast<short>(2 * std::min(sum_a, sum_b)));  // n = 2 n_a
    const __m128i ulo = _mm_max_epi16(_mm_sub_epi16(_mm_mullo_epi16(_mm_unpacklo_epi8(span, z), vn), fl), z);
    const __m128i uhi = _mm_max_epi16(_mm_sub_epi16(_mm_mullo_epi16(_mm_unpackhi_epi8(span, z), vn), fl), z);
    const __m128i a0 = _mm_add_epi32(_mm_madd_epi16(ulo, load16(cfg.win_one)), _mm_madd_epi16(uhi, load16(cfg.win_one + 8)));
    const __m128i a1 = _mm_add_epi32(_mm_madd_epi16(ulo, load16(cfg.win_k)), _mm_madd_epi16(uhi, load16(cfg.win_k + 8)));
    const __m128i a2 = _mm_add_epi32(_mm_madd_epi16(ulo, load16(cfg.win_k2)), _mm_madd_epi16(uhi, load16(cfg.win_k2 + 8)));
    // Horizontal sums of the three at once.
    const __m128i t0 = _mm_add_epi32(_mm_unpacklo_epi32(a0, a1), _mm_unpackhi_epi32(a0, a1));  // a0 a1 a0 a1
    const __m128i t1 = _mm_add_epi32(_mm_unpacklo_epi32(a2, z), _mm_unpackhi_epi32(a2, z));    // a2 0 a2 0
    const __m128i t = _mm_add_epi32(_mm_unpacklo_epi64(t0, t1), _mm_unpackhi_epi64(t0, t1));   // s0 s1 s2 0
    alignas(16) std::int32_t m[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(m), t);
    if (m[0] > 0) {
      const float inv = 1.0F / static_cast<float>(m[0]);
      const float mean = static_cast<float>(m[1]) * inv;
      out.width_sq = std::max(0.0F, static_cast<float>(m[2]) * inv - mean * mean);
    }
  }
  return out;
}
#endif

/// Evaluates the peak of column `col` whose maximum `peak_value` is at row `arg`: background,
/// significance, refined centre of mass. Reads rows [arg - outer, arg + outer] (clipped), each
/// once, into a local buffer: the column is strided in memory, so every row is a cache line.
template <typename T>
Peak evaluate_peak(const cv::Mat& img, int col, int arg, double peak_value, const PeakConfig& cfg,
                   long long& pixels_read) {
  Peak out;
  const int rows = img.rows;
  const std::size_t step = img.step[0] / sizeof(T);
  const T* base = img.ptr<T>(0) + col;
  auto px = [&](int r) { return base[static_cast<std::size_t>(r) * step]; };
  // A saturated (flat) top: centre on the middle of the plateau, not its first row.
  {
    int end = arg;
    while (end + 1 < rows && end - arg < 2 * cfg.outer && px(end + 1) >= peak_value) ++end;
    out.half_plateau = (end - arg + 1) / 2;
    arg = (arg + end) / 2;
  }
  const int w = cfg.half_window;
  // Rows [arg - reach, arg + reach] hold the background rows and every row a refined window can
  // touch (a refined window stays within w + 1 of arg, see below). Rows outside the image are 0,
  // below any background, so they weigh nothing in the centre of mass.
#if defined(__SSE2__)
  if constexpr (sizeof(T) == 1) {
    const int reach8 = std::max(cfg.outer, w + 3);
    if (cfg.fast8 && arg - reach8 >= 0 && arg + reach8 < rows) {
      // The plateau found above is the caller's too (the second pass leaves it out).
      Peak fast = evaluate_peak_u8(base, step, arg, reach8, peak_value, cfg, pixels_read);
      fast.half_plateau = out.half_plateau;
      return fast;
    }
  }
#endif
  constexpr int kMaxReach = 256 + 3;
  const int reach = std::max(cfg.outer, w + 3);
  const int first = arg - reach;
  std::int32_t buf[2 * kMaxReach + 1];
  const int lo_in = std::max(0, first), hi_in = std::min(rows - 1, arg + reach);
  if (lo_in > first || hi_in < arg + reach) std::fill(buf, buf + 2 * reach + 1, 0);
  // One pass down the column: background rows summed as they are copied (integer sums; 32 bits
  // hold them for 8-bit pixels).
  using Acc = std::conditional_t<sizeof(T) == 1, std::int32_t, std::int64_t>;
  Acc sum_a = 0, sum_b = 0, sq_a = 0, sq_b = 0;
  const int a0 = std::max(0, arg - cfg.outer), a1 = arg - w - 1;
  const int b0 = arg + w + 1, b1 = std::min(rows - 1, arg + cfg.outer);
  {
    const T* p = base + static_cast<std::size_t>(lo_in) * step;
    std::int32_t* q = buf + (lo_in - first);
    int r = lo_in;
    for (; r < a0; ++r, p += step) *q++ = static_cast<std::int32_t>(*p);
    for (; r <= a1; ++r, p += step) {
      const Acc v = *p;
      *q++ = static_cast<std::int32_t>(v);
      sum_a += v;
      sq_a += v * v;
    }
    for (; r < b0 && r <= hi_in; ++r, p += step) *q++ = static_cast<std::int32_t>(*p);
    for (; r <= b1; ++r, p += step) {
      const Acc v = *p;
      *q++ = static_cast<std::int32_t>(v);
      sum_b += v;
      sq_b += v * v;
    }
    for (; r <= hi_in; ++r, p += step) *q++ = static_cast<std::int32_t>(*p);
  }
  const int n_a = std::max(0, a1 - a0 + 1);
  const int n_b = std::max(0, b1 - b0 + 1);
  pixels_read += n_a + n_b;
  const int n = n_a + n_b;
  if (n == 0) return out;
  const Acc sum = sum_a + sum_b;
  const double bg = static_cast<double>(sum) / n;
  const double contrast = peak_value - bg;
  out.contrast = static_cast<float>(contrast);
  if (contrast < cfg.min_contrast || contrast <= 0.0) return out;
  if (cfg.k_sigma > 0.0) {
    const double var = quieter_side_variance(sq_a, sum_a, n_a, sq_b, sum_b, n_b);
    if (contrast * contrast < cfg.k_sigma * cfg.k_sigma * var) return out;
  }
  if (cfg.side_fraction > 0.0) {
    const double need = cfg.side_fraction * cfg.min_contrast;
    if (n_a > 0 && peak_value - static_cast<double>(sum_a) / n_a < need) return out;
    if (n_b > 0 && peak_value - static_cast<double>(sum_b) / n_b < need) return out;
  }

  // Centre of mass of (I - background)+ in the window, then re-centred windows of the same
  // length 2w+1 with fractional end pixels. The values are kept as n * (I - background), exact
  // integers (n cancels in the ratio).
  constexpr int kMaxSpan = 2 * 32 + 7;
  const int lo_row = arg - w - 3;
  const int span = 2 * w + 7;
  Acc v[kMaxSpan];
  const std::int32_t* src = buf + (lo_row - first);
  for (int k = 0; k < span; ++k) {
    const Acc x = static_cast<Acc>(src[k]) * n - sum;
    v[k] = x > 0 ? x : 0;
  }
  pixels_read += 2 * w + 1;
  Acc m0 = 0, m1 = 0;
  for (int k = 3; k <= 2 * w + 3; ++k) {  // rows arg - w .. arg + w
    m0 += v[k];
    m1 += v[k] * k;
  }
  out = centre_of_mass(v, w, m0, m1, arg, cfg, out);
  if (cfg.want_width && out.significant) {
    double floor = bg;
    if (n_a > 0 && n_b > 0) floor = std::min(static_cast<double>(sum_a) / n_a, static_cast<double>(sum_b) / n_b);
    out.width_sq = peak_width_sq(buf, first, lo_in, hi_in, arg, w, floor);
  }
  return out;
}

/// Maximum of column `col` over rows [r0, r1] (clipped), then evaluate_peak().
template <typename T>
Peak detect_in_column(const cv::Mat& img, int col, int r0, int r1, const PeakConfig& cfg,
                      long long& pixels_read) {
  r0 = std::max(r0, 0);
  r1 = std::min(r1, img.rows - 1);
  if (r0 > r1) return {};
  const std::size_t step = img.step[0] / sizeof(T);
  const T* p = img.ptr<T>(0) + col;
  T best = p[static_cast<std::size_t>(r0) * step];
  int arg = r0;
  for (int r = r0 + 1; r <= r1; ++r) {
    const T v = p[static_cast<std::size_t>(r) * step];
    if (v > best) {
      best = v;
      arg = r;
    }
  }
  pixels_read += r1 - r0 + 1;
  return evaluate_peak<T>(img, col, arg, static_cast<double>(best), cfg, pixels_read);
}

}  // namespace flatsight::stripe::detail
