// Pass of analyse_shape: the Legendre coefficients of the profile (least squares over the valid
// fibres, normal equations; at most kMaxDegree + 1 unknowns).

#include "passes.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace flatsight::flatness {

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

namespace shape {

namespace {

using Normal = std::array<std::array<double, kMaxDegree + 1>, kMaxDegree + 1>;
using Rhs = std::array<double, kMaxDegree + 1>;

/// P_k(u_j) for k <= kMaxDegree (row k: values[k * n + j]) and their products over all fibres;
/// they depend only on N, so they are kept per thread.
struct LegendreBasis {
  std::size_t n = 0;
  std::vector<double> values;
  Normal gram{};
};

const LegendreBasis& legendre_basis(std::size_t n) {
  thread_local LegendreBasis basis;
  if (basis.n == n) return basis;
  basis.values.assign(static_cast<std::size_t>(kMaxDegree + 1) * n, 0.0);
  for (std::size_t j = 0; j < n; ++j) {
    const double u = normalised_width(j, n);
    for (int k = 0; k <= kMaxDegree; ++k) basis.values[static_cast<std::size_t>(k) * n + j] = legendre(k, u);
  }
  for (std::size_t r = 0; r <= kMaxDegree; ++r)
    for (std::size_t c = 0; c <= kMaxDegree; ++c) {
      double acc = 0.0;
      for (std::size_t j = 0; j < n; ++j) acc += basis.values[r * n + j] * basis.values[c * n + j];
      basis.gram[r][c] = acc;
    }
  basis.n = n;
  return basis;
}

/// Solves the small symmetric system a x = b in place (Gaussian elimination, partial pivoting).
/// Returns false if singular.
bool solve(Normal& a, Rhs& b, int m) {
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

/// The normal matrix of the first m polynomials over the valid fibres: with all or most fibres
/// valid, the all-fibre products less those of the invalid fibres; otherwise summed directly.
void normal_matrix(const ShapeState& st, const LegendreBasis& basis, std::size_t m, Normal& a) {
  const std::size_t n = st.n;
  auto leg = [&](std::size_t k, std::size_t j) { return basis.values[k * n + j]; };
  const std::size_t invalid = n - static_cast<std::size_t>(st.used);
  if (invalid * 4 <= n) {
    a = basis.gram;
    for (std::size_t j = 0; j < n && invalid > 0; ++j) {
      if (st.mask[j] != 0) continue;
      for (std::size_t r = 0; r < m; ++r)
        for (std::size_t c = 0; c < m; ++c) a[r][c] -= leg(r, j) * leg(c, j);
    }
    return;
  }
  for (std::size_t j = 0; j < n; ++j) {
    if (st.mask[j] == 0) continue;
    for (std::size_t r = 0; r < m; ++r) {
      const double pr = leg(r, j);
      for (std::size_t c = r; c < m; ++c) a[r][c] += pr * leg(c, j);
    }
  }
  for (std::size_t r = 0; r < m; ++r)
    for (std::size_t c = 0; c < r; ++c) a[r][c] = a[c][r];
}

}  // namespace

void legendre_fit(ShapeState& st) {
  const std::size_t n = st.n;
  const LegendreBasis& basis = legendre_basis(n);
  const std::size_t m = static_cast<std::size_t>(std::min(st.degree + 1, st.used));
  Normal a{};
  Rhs b{};
  // The data with invalid fibres as 0, so that the sums over the valid fibres run without a test.
  st.masked.resize(n);
  for (std::size_t j = 0; j < n; ++j) st.masked[j] = st.mask[j] != 0 ? st.iunits[j] : 0.0;
  for (std::size_t r = 0; r < m; ++r) b[r] = dot(&basis.values[r * n], st.masked.data(), n);
  normal_matrix(st, basis, m, a);
  if (!solve(a, b, static_cast<int>(m))) return;
  for (std::size_t k = 1; k < m; ++k) st.out.coefficients[k - 1] = b[k];
  double ss = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    if (st.mask[j] == 0) continue;
    double fit = 0.0;
    for (std::size_t k = 0; k < m; ++k) fit += b[k] * basis.values[k * n + j];
    const double e = st.iunits[j] - fit;
    ss += e * e;
  }
  st.out.residual_iu = std::sqrt(ss / st.used);
}

}  // namespace shape
}  // namespace flatsight::flatness
