#include "flatsight/flatness/shape.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

namespace flatsight::flatness {

namespace {

bool fail(std::string* error, const char* what) {
  if (error != nullptr) *error = what;
  return false;
}

constexpr int kMaxDegree = 7;

// Classes that have a pattern, in the order they are tried (ties go to the earlier one).
constexpr std::array<DefectClass, 7> kPatterned = {
    DefectClass::kTilt,          DefectClass::kWavyEdgeLeft,  DefectClass::kWavyEdgeRight,
    DefectClass::kWavyEdgesBoth, DefectClass::kCentreBuckle,  DefectClass::kQuarterBuckle,
    DefectClass::kHerringboneMixed};

double ramp(double x, double onset) {
  const double t = (x - onset) / (1.0 - onset);
  return t > 0.0 ? t * t : 0.0;
}

// Solves the small symmetric system a x = b in place (Gaussian elimination, partial pivoting).
// Returns false if singular.
bool solve(std::array<std::array<double, kMaxDegree + 1>, kMaxDegree + 1>& a,
           std::array<double, kMaxDegree + 1>& b, int m) {
  for (int c = 0; c < m; ++c) {
    int p = c;
    for (int r = c + 1; r < m; ++r)
      if (std::fabs(a[r][c]) > std::fabs(a[p][c])) p = r;
    if (!(std::fabs(a[p][c]) > 1e-12)) return false;
    std::swap(a[p], a[c]);
    std::swap(b[p], b[c]);
    for (int r = c + 1; r < m; ++r) {
      const double f = a[r][c] / a[c][c];
      for (int k = c; k < m; ++k) a[r][k] -= f * a[c][k];
      b[r] -= f * b[c];
    }
  }
  for (int c = m - 1; c >= 0; --c) {
    double s = b[c];
    for (int k = c + 1; k < m; ++k) s -= a[c][k] * b[k];
    b[c] = s / a[c][c];
  }
  return true;
}

}  // namespace

bool ShapeParams::validate(std::string* error) const {
  if (polynomial_degree < 1 || polynomial_degree > kMaxDegree)
    return fail(error, "shape.polynomial_degree: expected 1..7");
  if (zone_count < 1 || zone_count > 64) return fail(error, "shape.zone_count: expected 1..64");
  if (!(flat_range_iu >= 0.0) || !std::isfinite(flat_range_iu))
    return fail(error, "shape.flat_range_iu: expected a finite value >= 0");
  if (!(min_correlation > 0.0 && min_correlation <= 1.0))
    return fail(error, "shape.min_correlation: expected (0, 1]");
  if (!(edge_onset > 0.0 && edge_onset < 1.0)) return fail(error, "shape.edge_onset: expected (0, 1)");
  if (!(centre_halfwidth > 0.0 && centre_halfwidth <= 1.0))
    return fail(error, "shape.centre_halfwidth: expected (0, 1]");
  if (!(quarter_width > 0.0 && quarter_width <= 1.0))
    return fail(error, "shape.quarter_width: expected (0, 1]");
  if (!(min_valid_fraction > 0.0 && min_valid_fraction <= 1.0))
    return fail(error, "shape.min_valid_fraction: expected (0, 1]");
  if (!(all_long_ratio > 0.0 && all_long_ratio <= 1.0))
    return fail(error, "shape.all_long_ratio: expected (0, 1]");
  return true;
}

double legendre(int k, double u) {
  if (k <= 0) return 1.0;
  double p0 = 1.0, p1 = u;
  for (int n = 1; n < k; ++n) {
    const double p2 = ((2.0 * n + 1.0) * u * p1 - n * p0) / (n + 1.0);
    p0 = p1;
    p1 = p2;
  }
  return p1;
}

double defect_pattern(DefectClass defect, double u, const ShapeParams& params) {
  switch (defect) {
    case DefectClass::kTilt: return u;
    case DefectClass::kWavyEdgeLeft: return ramp(-u, params.edge_onset);
    case DefectClass::kWavyEdgeRight: return ramp(u, params.edge_onset);
    case DefectClass::kWavyEdgesBoth: return ramp(std::fabs(u), params.edge_onset);
    case DefectClass::kCentreBuckle: {
      const double t = u / params.centre_halfwidth;
      return std::max(0.0, 1.0 - t * t);
    }
    case DefectClass::kQuarterBuckle: {
      const double t = (std::fabs(u) - 0.5) / params.quarter_width;
      return std::exp(-t * t);
    }
    case DefectClass::kHerringboneMixed: {
      const double t = (std::fabs(u) - 0.5) / params.quarter_width;
      return -std::exp(-t * t);
    }
    case DefectClass::kFlat:
    case DefectClass::kUnknown: break;
  }
  return 0.0;
}

void analyse_shape(std::span<const double> iunits, std::span<const std::uint8_t> valid,
                   const ShapeParams& params, ShapeResult& out, std::span<const double> elongation) {
  const std::size_t n = std::min(iunits.size(), valid.size());
  const int degree = std::clamp(params.polynomial_degree, 1, kMaxDegree);
  const int zones = std::clamp(params.zone_count, 1, 64);
  out.defect = DefectClass::kUnknown;
  out.defect_score = 0.0;
  out.coefficients.assign(static_cast<std::size_t>(degree), 0.0);
  out.zone_iunits.assign(static_cast<std::size_t>(zones), 0.0);
  out.residual_iu = 0.0;
  out.range_iu = 0.0;
  out.fibres_used = 0;
  if (n == 0) return;
  // A value that is not a number counts as an invalid fibre (nothing non-finite comes out).
  thread_local std::vector<std::uint8_t> mask;
  mask.resize(n);
  for (std::size_t j = 0; j < n; ++j) mask[j] = (valid[j] != 0 && std::isfinite(iunits[j])) ? 1 : 0;

  // Patterns depend only on N and the pattern parameters: cache them per thread.
  thread_local std::vector<double> pattern;  // kPatterned.size() x n, then u and Legendre rows
  thread_local std::size_t cached_n = 0;
  thread_local double cached_key[4] = {0, 0, 0, 0};
  thread_local std::array<std::array<double, kMaxDegree + 1>, kMaxDegree + 1> full_gram{};
  thread_local std::array<double, kPatterned.size()> full_tmean{}, full_stt{};
  const double key[4] = {params.edge_onset, params.centre_halfwidth, params.quarter_width,
                         static_cast<double>(degree)};
  const std::size_t np = kPatterned.size();
  const std::size_t rows = np + 1 + static_cast<std::size_t>(kMaxDegree) + 1;
  if (cached_n != n || !std::equal(key, key + 4, cached_key)) {
    pattern.assign(rows * n, 0.0);
    for (std::size_t j = 0; j < n; ++j) {
      const double u = (2.0 * static_cast<double>(j) + 1.0) / static_cast<double>(n) - 1.0;
      for (std::size_t c = 0; c < np; ++c) pattern[c * n + j] = defect_pattern(kPatterned[c], u, params);
      pattern[np * n + j] = u;
      for (int k = 0; k <= kMaxDegree; ++k)
        pattern[(np + 1 + static_cast<std::size_t>(k)) * n + j] = legendre(k, u);
    }
    // With every fibre valid (the usual case) the normal matrix and the pattern statistics do not
    // depend on the profile: compute them once.
    for (int r = 0; r <= kMaxDegree; ++r)
      for (int c = 0; c <= kMaxDegree; ++c) {
        double acc = 0.0;
        for (std::size_t j = 0; j < n; ++j)
          acc += pattern[(np + 1 + static_cast<std::size_t>(r)) * n + j] * pattern[(np + 1 + static_cast<std::size_t>(c)) * n + j];
        full_gram[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)] = acc;
      }
    for (std::size_t c = 0; c < np; ++c) {
      double st = 0.0;
      for (std::size_t j = 0; j < n; ++j) st += pattern[c * n + j];
      const double tm = st / static_cast<double>(n);
      double stt = 0.0;
      for (std::size_t j = 0; j < n; ++j) stt += (pattern[c * n + j] - tm) * (pattern[c * n + j] - tm);
      full_tmean[c] = tm;
      full_stt[c] = stt;
    }
    cached_n = n;
    std::copy(key, key + 4, cached_key);
  }
  auto leg = [&](int k, std::size_t j) { return pattern[(np + 1 + static_cast<std::size_t>(k)) * n + j]; };

  // Mean, range and zones over the valid fibres.
  double sum = 0.0, lo = 0.0, hi = 0.0;
  int used = 0;
  std::array<double, 64> zsum{};
  std::array<int, 64> zcount{};
  for (std::size_t j = 0; j < n; ++j) {
    if (mask[j] == 0) continue;
    const double v = iunits[j];
    if (used == 0) {
      lo = hi = v;
    } else {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    sum += v;
    ++used;
    const std::size_t z = std::min<std::size_t>(j * static_cast<std::size_t>(zones) / n,
                                                static_cast<std::size_t>(zones) - 1);
    zsum[z] += v;
    ++zcount[z];
  }
  out.fibres_used = used;
  for (int z = 0; z < zones; ++z)
    out.zone_iunits[static_cast<std::size_t>(z)] = zcount[static_cast<std::size_t>(z)] > 0
        ? zsum[static_cast<std::size_t>(z)] / zcount[static_cast<std::size_t>(z)] : 0.0;
  if (used == 0 || static_cast<double>(used) < params.min_valid_fraction * static_cast<double>(n)) return;
  const double mean = sum / used;
  out.range_iu = hi - lo;

  // Least-squares Legendre fit (normal equations; at most 8 unknowns).
  const int m = std::min(degree + 1, used);
  std::array<std::array<double, kMaxDegree + 1>, kMaxDegree + 1> a{};
  std::array<double, kMaxDegree + 1> b{};
  const bool all_valid = static_cast<std::size_t>(used) == n;
  if (all_valid) {
    a = full_gram;
    for (int r = 0; r < m; ++r) {
      const double* pr = &pattern[(np + 1 + static_cast<std::size_t>(r)) * n];
      double acc = 0.0;
      for (std::size_t j = 0; j < n; ++j) acc += pr[j] * iunits[j];
      b[static_cast<std::size_t>(r)] = acc;
    }
  } else {
    for (std::size_t j = 0; j < n; ++j) {
      if (mask[j] == 0) continue;
      const double v = iunits[j];
      for (int r = 0; r < m; ++r) {
        const double pr = leg(r, j);
        b[static_cast<std::size_t>(r)] += pr * v;
        for (int c = r; c < m; ++c) a[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)] += pr * leg(c, j);
      }
    }
    for (int r = 0; r < m; ++r)
      for (int c = 0; c < r; ++c)
        a[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)] = a[static_cast<std::size_t>(c)][static_cast<std::size_t>(r)];
  }
  if (solve(a, b, m)) {
    for (int k = 1; k < m; ++k) out.coefficients[static_cast<std::size_t>(k - 1)] = b[static_cast<std::size_t>(k)];
    double ss = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
      if (mask[j] == 0) continue;
      double fit = 0.0;
      for (int k = 0; k < m; ++k) fit += b[static_cast<std::size_t>(k)] * leg(k, j);
      const double e = iunits[j] - fit;
      ss += e * e;
    }
    out.residual_iu = std::sqrt(ss / used);
  }

  // Flat or not is decided on the profile smoothed over a few fibres (2 r + 1, r = N / 80: 5 of
  // 200), so that fibre-to-fibre noise alone does not make a flat strip look defective.
  const std::size_t rad = n / 80;
  double slo = 0.0, shi = 0.0;
  bool sfirst = true;
  for (std::size_t j = 0; j < n; ++j) {
    if (mask[j] == 0) continue;
    double acc = 0.0;
    int cnt = 0;
    const std::size_t j0 = j >= rad ? j - rad : 0;
    const std::size_t j1 = std::min(n - 1, j + rad);
    for (std::size_t k = j0; k <= j1; ++k) {
      if (mask[k] == 0) continue;
      acc += iunits[k];
      ++cnt;
    }
    const double sm = acc / cnt;
    if (sfirst) {
      slo = shi = sm;
      sfirst = false;
    } else {
      slo = std::min(slo, sm);
      shi = std::max(shi, sm);
    }
  }
  // Every fibre long (a herringbone, or centre and edges together).
  if (elongation.size() == n) {
    thread_local std::vector<double> el;
    el.clear();
    for (std::size_t j = 0; j < n; ++j)
      if (mask[j] != 0 && std::isfinite(elongation[j])) el.push_back(elongation[j]);
    if (!el.empty()) {
      const auto at10 = el.begin() + static_cast<std::ptrdiff_t>(el.size() / 10);
      const auto at90 = el.begin() + static_cast<std::ptrdiff_t>((el.size() * 9) / 10);
      std::nth_element(el.begin(), at90, el.end());
      const double p90 = *at90;
      std::nth_element(el.begin(), at10, at90);
      const double p10 = *at10;
      if (p90 >= params.flat_range_iu && p10 >= params.all_long_ratio * p90) {
        out.defect = DefectClass::kHerringboneMixed;
        out.defect_score = p10 / p90;
        return;
      }
    }
  }
  if (shi - slo < params.flat_range_iu) {
    out.defect = DefectClass::kFlat;
    out.defect_score = 0.0;
    return;
  }

  // Correlation with each pattern over the valid fibres.
  double best = -2.0;
  DefectClass best_class = DefectClass::kHerringboneMixed;
  double best_signed = 0.0;
  double sdd = 0.0;
  for (std::size_t j = 0; j < n; ++j)
    if (mask[j] != 0) sdd += (iunits[j] - mean) * (iunits[j] - mean);
  for (std::size_t c = 0; c < np; ++c) {
    const double* t = &pattern[c * n];
    double sdt = 0.0, stt = 0.0;
    if (all_valid) {
      // sum (d_j - mean)(t_j - tmean) = sum (d_j - mean) t_j: the d residuals sum to zero.
      for (std::size_t j = 0; j < n; ++j) sdt += (iunits[j] - mean) * t[j];
      stt = full_stt[c];
    } else {
      double st = 0.0;
      for (std::size_t j = 0; j < n; ++j)
        if (mask[j] != 0) st += t[j];
      const double tmean = st / used;
      for (std::size_t j = 0; j < n; ++j) {
        if (mask[j] == 0) continue;
        const double dt = t[j] - tmean;
        sdt += (iunits[j] - mean) * dt;
        stt += dt * dt;
      }
    }
    const double den = std::sqrt(sdd * stt);
    const double r = den > 0.0 ? sdt / den : 0.0;
    const double score = kPatterned[c] == DefectClass::kTilt ? std::fabs(r) : r;
    if (score > best) {
      best = score;
      best_class = kPatterned[c];
      best_signed = r;
    }
  }
  out.defect_score = best_signed;
  out.defect = best >= params.min_correlation ? best_class : DefectClass::kHerringboneMixed;
}

}  // namespace flatsight::flatness
