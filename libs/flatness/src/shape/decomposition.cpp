// Pass of analyse_shape: the profile decomposed into the basic shapes a flatness engineer names.
// With the elongations the data are the elongations themselves and the uniform shape is the
// non-negative constant atom; without, the relative profile with a free offset (+1 and -1 atoms).
// A weighted lasso chooses the atoms: atom k enters only while its correlation with the residual
// exceeds kEntry times |A_k| |d - mean(d)|, so that shapes covering the width together (centre +
// quarters + edges ~ a constant) do not stand in for the offset or the uniform shape, and an atom
// that explains less than about kEntry^2 of the profile's variation stays out. The amplitudes are
// then refit without the penalty on the atoms chosen (no shrinkage).

#include "passes.hpp"

#include <algorithm>
#include <cmath>

namespace flatsight::flatness {

namespace shape {

namespace {

// An atom enters the fit only if it is this correlated with what is left, relative to the
// profile's variation (the weighted lasso above).
constexpr double kEntry = 0.03;

using AtomMatrix = std::array<std::array<double, kAtoms>, kAtoms>;
using AtomVector = std::array<double, kAtoms>;
using AtomList = std::array<std::size_t, kAtoms>;

double ramp(double x, double onset) {
  const double t = (x - onset) / (1.0 - onset);
  return t > 0.0 ? t * t : 0.0;
}

}  // namespace

double atom_value(const Atom& a, double u) {
  const double x = a.shape == kShapeQuarter ? std::fabs(u) - kQuarterCentre : u;
  switch (a.form) {
    case Form::kTiltRight: return 0.5 * (1.0 + u);
    case Form::kTiltLeft: return 0.5 * (1.0 - u);
    case Form::kRamp: return ramp(a.shape == kShapeEdgeLeft ? -u : u, a.width);
    case Form::kRounded: {
      const double t = x / a.width;
      return std::max(0.0, 1.0 - t * t);
    }
    case Form::kPeaked: {
      const double t = 1.0 - std::fabs(x) / a.width;
      return t > 0.0 ? t * t : 0.0;
    }
  }
  return 0.0;
}

double dot(const double* a, const double* b, std::size_t len) {
  double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
  std::size_t i = 0;
  for (; i + 4 <= len; i += 4) {
    s0 += a[i] * b[i];
    s1 += a[i + 1] * b[i + 1];
    s2 += a[i + 2] * b[i + 2];
    s3 += a[i + 3] * b[i + 3];
  }
  for (; i < len; ++i) s0 += a[i] * b[i];
  return (s0 + s1) + (s2 + s3);
}

namespace {

/// The atoms over N fibres and their products over all fibres (the fits over the valid fibres
/// start from these); they depend only on N, so they are kept per thread. Atom k's values over
/// its support [begin[k], end[k]) (the fibres where it is not 0), from values[offset[k]]: about
/// half of kAtoms x n, which keeps the basis in the first-level cache beside the integration's
/// own data.
struct AtomBasis {
  std::size_t n = 0;
  std::vector<double> values;
  AtomList offset{}, begin{}, end{};
  AtomMatrix gram{};
  /// Atom k at fibre j, for j in [begin[k], end[k]).
  double at(std::size_t k, std::size_t j) const { return values[offset[k] + (j - begin[k])]; }
};

const AtomBasis& atom_basis(std::size_t n) {
  thread_local AtomBasis basis;
  if (basis.n == n) return basis;
  std::vector<double> full(kAtoms * n, 0.0);  // kAtoms x n
  for (std::size_t j = 0; j < n; ++j) {
    const double u = normalised_width(j, n);
    for (std::size_t a = 0; a < kShapeAtoms; ++a) full[a * n + j] = atom_value(kAtomTable[a], u);
    full[kUp * n + j] = 1.0;
    full[kDown * n + j] = -1.0;
  }
  basis.values.clear();
  for (std::size_t a = 0; a < kAtoms; ++a) {
    std::size_t b0 = n, b1 = 0;
    for (std::size_t j = 0; j < n; ++j)
      if (full[a * n + j] != 0.0) {
        b0 = std::min(b0, j);
        b1 = j + 1;
      }
    basis.begin[a] = std::min(b0, b1);
    basis.end[a] = b1;
    basis.offset[a] = basis.values.size();
    basis.values.insert(basis.values.end(), full.begin() + static_cast<std::ptrdiff_t>(a * n + basis.begin[a]),
                        full.begin() + static_cast<std::ptrdiff_t>(a * n + basis.end[a]));
    for (std::size_t b = 0; b <= a; ++b) {
      double acc = 0.0;
      for (std::size_t j = 0; j < n; ++j) acc += full[a * n + j] * full[b * n + j];
      basis.gram[a][b] = basis.gram[b][a] = acc;
    }
  }
  basis.n = n;
  return basis;
}

/// Solves g[p][p] z = f[p] for the atoms listed in `p` (the passive set) by Cholesky; false if
/// the subsystem is not positive definite (atoms dependent over the valid fibres).
bool solve_passive(const AtomMatrix& g, const AtomVector& f, const AtomList& p, std::size_t np,
                   AtomVector& z) {
  std::array<std::array<double, kAtoms>, kAtoms> l{};
  std::array<double, kAtoms> y{};
  for (std::size_t r = 0; r < np; ++r) {
    for (std::size_t c = 0; c <= r; ++c) {
      double s = g[p[r]][p[c]];
      for (std::size_t k = 0; k < c; ++k) s -= l[r][k] * l[c][k];
      if (r == c) {
        if (!(s > 1e-12 * std::max(1.0, g[p[r]][p[r]]))) return false;
        l[r][r] = std::sqrt(s);
      } else {
        l[r][c] = s / l[c][c];
      }
    }
  }
  for (std::size_t r = 0; r < np; ++r) {
    double s = f[p[r]];
    for (std::size_t k = 0; k < r; ++k) s -= l[r][k] * y[k];
    y[r] = s / l[r][r];
  }
  z.fill(0.0);
  for (std::size_t r = np; r-- > 0;) {
    double s = y[r];
    for (std::size_t k = r + 1; k < np; ++k) s -= l[k][r] * z[p[k]];
    z[p[r]] = s / l[r][r];
  }
  return true;
}

/// The atom, neither passive nor refused, with the largest gradient w = f - g x above `tol`;
/// kAtoms if none.
std::size_t steepest_atom(const AtomMatrix& g, const AtomVector& f, const AtomVector& x,
                          const std::array<bool, kAtoms>& skip, double tol) {
  std::size_t best = kAtoms;
  double wbest = tol;
  for (std::size_t i = 0; i < kAtoms; ++i) {
    if (skip[i]) continue;
    double w = f[i];
    for (std::size_t k = 0; k < kAtoms; ++k) w -= g[i][k] * x[k];
    if (w > wbest) {
      wbest = w;
      best = i;
    }
  }
  return best;
}

/// One inner step of nnls: the passive set's unconstrained solution z; if it is feasible, x = z
/// and true. Otherwise x moves towards z as far as it stays feasible, and the atoms that reach 0
/// leave the passive set. `singular` is set when the passive system cannot be solved.
bool nnls_step(const AtomMatrix& g, const AtomVector& f, std::array<bool, kAtoms>& passive,
               AtomVector& x, bool& singular) {
  AtomVector z{};
  AtomList p{};
  std::size_t np = 0;
  for (std::size_t i = 0; i < kAtoms; ++i)
    if (passive[i]) p[np++] = i;
  singular = !solve_passive(g, f, p, np, z);
  if (singular) return false;
  bool feasible = true;
  double alpha = 1.0;
  for (std::size_t r = 0; r < np; ++r) {
    const std::size_t i = p[r];
    if (z[i] <= 0.0) {
      feasible = false;
      alpha = std::min(alpha, x[i] / (x[i] - z[i]));
    }
  }
  if (feasible) {
    x = z;
    return true;
  }
  for (std::size_t r = 0; r < np; ++r) {
    const std::size_t i = p[r];
    x[i] += alpha * (z[i] - x[i]);
    if (x[i] <= 1e-12 * std::max(1.0, std::fabs(z[i]))) {
      x[i] = 0.0;
      passive[i] = false;
    }
  }
  return false;
}

/// Non-negative least squares from the normal equations: minimises |A x - d|^2 - 2 (f - A^T d)^T x
/// subject to x >= 0 given g = A^T A and f (A^T d, less a penalty per atom), over the atoms
/// `allowed` (Lawson and Hanson's active-set method, on the kAtoms x kAtoms system instead of the
/// N-row one).
void nnls(const AtomMatrix& g, const AtomVector& f, const std::array<bool, kAtoms>& allowed, AtomVector& x) {
  x.fill(0.0);
  std::array<bool, kAtoms> passive{};
  std::array<bool, kAtoms> skip{};  // passive, not allowed, or whose entry made the system singular
  for (std::size_t i = 0; i < kAtoms; ++i) skip[i] = !allowed[i];
  double fmax = 0.0;
  for (double v : f) fmax = std::max(fmax, std::fabs(v));
  const double tol = 1e-10 * fmax;
  for (std::size_t outer = 0; outer < 3 * kAtoms; ++outer) {
    std::array<bool, kAtoms> excluded = skip;
    for (std::size_t i = 0; i < kAtoms; ++i) excluded[i] = excluded[i] || passive[i];
    const std::size_t best = steepest_atom(g, f, x, excluded, tol);
    if (best == kAtoms) return;
    passive[best] = true;
    for (std::size_t inner = 0; inner < 3 * kAtoms; ++inner) {
      bool singular = false;
      if (nnls_step(g, f, passive, x, singular)) break;
      if (singular) {
        passive[best] = false;
        skip[best] = true;
        break;
      }
    }
  }
}

/// The data of the decomposition (st.masked, 0 at invalid fibres): the elongations when they
/// are given and finite at every valid fibre, else the I-units (as legendre_fit left them).
struct Data {
  bool elongation = false;  ///< the data are the elongations (the uniform shape is fitted)
  double sum = 0.0, ss = 0.0;
  double var = 0.0;  ///< sum (d - mean d)^2 over the valid fibres
};

Data decomposition_data(ShapeState& st) {
  const std::size_t n = st.n;
  Data data;
  data.elongation = st.elongation.size() == n;
  for (std::size_t j = 0; j < n && data.elongation; ++j)
    if (st.mask[j] != 0 && !std::isfinite(st.elongation[j])) data.elongation = false;
  if (data.elongation)
    for (std::size_t j = 0; j < n; ++j) st.masked[j] = st.mask[j] != 0 ? st.elongation[j] : 0.0;
  const double* d = st.masked.data();
  for (std::size_t j = 0; j < n; ++j) {
    data.sum += d[j];
    data.ss += d[j] * d[j];
  }
  data.var = std::max(0.0, data.ss - data.sum * data.sum / st.used);
  return data;
}

/// The normal equations of the atoms over the valid fibres: g = A^T A, f = A^T d. Over each
/// atom's support only (most are 0 on most of the width); the constant atoms' products are the
/// data's sum. With all or most fibres valid g is the all-fibre products less those of the invalid
/// fibres.
void atom_products(const ShapeState& st, const AtomBasis& basis, const Data& data, AtomMatrix& g,
                   AtomVector& f) {
  const std::size_t n = st.n;
  const double* d = st.masked.data();
  for (std::size_t k = 0; k < kShapeAtoms; ++k)
    f[k] = dot(&basis.values[basis.offset[k]], d + basis.begin[k], basis.end[k] - basis.begin[k]);
  f[kUp] = data.sum;
  f[kDown] = -data.sum;
  const std::size_t invalid = n - static_cast<std::size_t>(st.used);
  if (invalid * 4 <= n) {
    g = basis.gram;
    AtomVector col{};
    for (std::size_t j = 0; j < n && invalid > 0; ++j) {
      if (st.mask[j] != 0) continue;
      for (std::size_t k = 0; k < kAtoms; ++k)
        col[k] = j >= basis.begin[k] && j < basis.end[k] ? basis.at(k, j) : 0.0;
      for (std::size_t k = 0; k < kAtoms; ++k) {
        if (col[k] == 0.0) continue;
        for (std::size_t l = 0; l < kAtoms; ++l) g[k][l] -= col[k] * col[l];
      }
    }
    return;
  }
  for (std::size_t k = 0; k < kAtoms; ++k)
    for (std::size_t l = 0; l <= k; ++l) {
      double gl = 0.0;
      const std::size_t j1 = std::min(basis.end[k], basis.end[l]);
      for (std::size_t j = std::max(basis.begin[k], basis.begin[l]); j < j1; ++j)
        if (st.mask[j] != 0) gl += basis.at(k, j) * basis.at(l, j);
      g[k][l] = g[l][k] = gl;
    }
}

/// The atoms' coefficients x: the weighted lasso (nnls with each atom's entry penalty, the free
/// offset unpenalised), then the refit on the chosen atoms without the penalty -- usually every
/// coefficient stays positive and one solve does it; otherwise the constrained fit over them.
void lasso_then_refit(const AtomMatrix& g, const AtomVector& f, const Data& data, AtomVector& x) {
  std::array<bool, kAtoms> allowed{};
  allowed.fill(true);
  allowed[kDown] = !data.elongation;
  AtomVector fp = f;
  const double dnorm = std::sqrt(data.var);
  for (std::size_t k = 0; k < kAtoms; ++k) {
    const bool free_offset = !data.elongation && (k == kUp || k == kDown);
    if (!free_offset) fp[k] -= kEntry * std::sqrt(g[k][k]) * dnorm;
  }
  nnls(g, fp, allowed, x);
  AtomList chosen{};
  std::size_t nchosen = 0;
  for (std::size_t k = 0; k < kAtoms; ++k) {
    allowed[k] = allowed[k] && (x[k] > 0.0 || (!data.elongation && (k == kUp || k == kDown)));
    if (x[k] > 0.0) chosen[nchosen++] = k;
  }
  AtomVector z{};
  bool positive = nchosen > 0 && solve_passive(g, f, chosen, nchosen, z);
  for (std::size_t r = 0; r < nchosen && positive; ++r) positive = z[chosen[r]] > 0.0;
  if (positive) {
    x = z;
  } else {
    nnls(g, f, allowed, x);
  }
}

}  // namespace

void decompose(ShapeState& st) {
  const Data data = decomposition_data(st);
  AtomMatrix g{};
  AtomVector f{}, x{};
  atom_products(st, atom_basis(st.n), data, g, f);
  lasso_then_refit(g, f, data, x);
  // A shape's amplitude is the sum of its atoms' coefficients: the I-units it adds at its peak.
  std::array<double, kShapeCount> amp{};
  for (std::size_t k = 0; k < kShapeAtoms; ++k) amp[kAtomTable[k].shape] += x[k];
  if (data.elongation) amp[kShapeUniform] = x[kUp];
  double xgx = 0.0, xf = 0.0;
  for (std::size_t k = 0; k < kAtoms; ++k) {
    xf += x[k] * f[k];
    for (std::size_t l = 0; l < kAtoms; ++l) xgx += x[k] * g[k][l] * x[l];
  }
  const double residual_ss = std::max(0.0, data.ss - 2.0 * xf + xgx);
  ShapeResult& out = st.out;
  out.shape_iu = amp;
  out.defect_score = data.var > 0.0 ? std::clamp(1.0 - residual_ss / data.var, 0.0, 1.0) : 0.0;
  // The share each shape carries: its amplitude relative to the largest shape's.
  const double largest = *std::max_element(amp.begin(), amp.end());
  for (std::size_t k = 0; k < kShapeCount; ++k) out.shape_share[k] = largest > 0.0 ? amp[k] / largest : 0.0;
}

}  // namespace shape

std::size_t shape_widths(std::size_t shape) {
  std::size_t count = 0;
  for (const shape::Atom& a : shape::kAtomTable) count += a.shape == shape ? 1 : 0;
  return count;
}

double shape_atom(std::size_t shape, std::size_t width, double u) {
  for (const shape::Atom& a : shape::kAtomTable) {
    if (a.shape != shape) continue;
    if (width == 0) return shape::atom_value(a, u);
    --width;
  }
  return 0.0;
}

}  // namespace flatsight::flatness
