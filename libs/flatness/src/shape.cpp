#include "flatsight/flatness/shape.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <utility>

namespace flatsight::flatness {

namespace {

bool fail(std::string* error, const char* what) {
  if (error != nullptr) *error = what;
  return false;
}

constexpr int kMaxDegree = 7;

// The atoms of the basic shapes (see shape.hpp), in the order shape_atom numbers them.
enum class Form { kTiltRight, kTiltLeft, kRamp, kRounded, kPeaked };
struct Atom {
  std::size_t shape;
  Form form;
  double width;  // ramp: onset; rounded, peaked: half-width
};
constexpr double kQuarterCentre = 0.5;
constexpr std::array<Atom, 20> kAtomTable = {{
    {kShapeTilt, Form::kTiltRight, 0.0},    {kShapeTilt, Form::kTiltLeft, 0.0},
    {kShapeEdgeLeft, Form::kRamp, 0.8},     {kShapeEdgeLeft, Form::kRamp, 0.6},
    {kShapeEdgeLeft, Form::kRamp, 0.4},     {kShapeEdgeLeft, Form::kRamp, 0.0},
    {kShapeEdgeRight, Form::kRamp, 0.8},    {kShapeEdgeRight, Form::kRamp, 0.6},
    {kShapeEdgeRight, Form::kRamp, 0.4},    {kShapeEdgeRight, Form::kRamp, 0.0},
    {kShapeCentre, Form::kRounded, 0.4},    {kShapeCentre, Form::kRounded, 0.7},
    {kShapeCentre, Form::kRounded, 1.0},    {kShapeCentre, Form::kPeaked, 0.4},
    {kShapeCentre, Form::kPeaked, 0.7},     {kShapeCentre, Form::kPeaked, 1.0},
    {kShapeQuarter, Form::kRounded, 0.25},  {kShapeQuarter, Form::kRounded, 0.45},
    {kShapeQuarter, Form::kPeaked, 0.25},   {kShapeQuarter, Form::kPeaked, 0.45},
}};
constexpr std::size_t kShapeAtoms = kAtomTable.size();
// Two constant atoms after the shapes' own: +1 (the uniform shape when the elongations are
// given, else with -1 the free offset of a profile relative to a reference fibre).
constexpr std::size_t kUp = kShapeAtoms, kDown = kShapeAtoms + 1, kAtoms = kShapeAtoms + 2;
// An atom enters the fit only if it is this correlated with what is left, relative to the
// profile's variation (a weighted lasso; see analyse_shape).
constexpr double kEntry = 0.03;

double ramp(double x, double onset) {
  const double t = (x - onset) / (1.0 - onset);
  return t > 0.0 ? t * t : 0.0;
}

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

// Sum of a[i] b[i], i < len, in four interleaved partial sums (the compiler may not reorder a
// floating-point sum by itself; four independent chains keep the multiply-add units busy).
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

using AtomMatrix = std::array<std::array<double, kAtoms>, kAtoms>;
using AtomVector = std::array<double, kAtoms>;

// Solves g[p][p] z = f[p] for the atoms listed in `p` (the passive set) by Cholesky; false if
// the subsystem is not positive definite (atoms dependent over the valid fibres).
bool solve_passive(const AtomMatrix& g, const AtomVector& f, const std::array<std::size_t, kAtoms>& p,
                   std::size_t np, AtomVector& z) {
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

// Non-negative least squares from the normal equations: minimises |A x - d|^2 - 2 (f - A^T d)^T x
// subject to x >= 0 given g = A^T A and f (A^T d, less a penalty per atom), over the atoms
// `allowed` (Lawson and Hanson's active-set method, on the 20 x 20 system instead of the N-row one).
void nnls(const AtomMatrix& g, const AtomVector& f, const std::array<bool, kAtoms>& allowed, AtomVector& x) {
  x.fill(0.0);
  std::array<bool, kAtoms> passive{};
  std::array<bool, kAtoms> refused{};  // atoms not allowed, or whose entry made the system singular
  for (std::size_t i = 0; i < kAtoms; ++i) refused[i] = !allowed[i];
  double fmax = 0.0;
  for (double v : f) fmax = std::max(fmax, std::fabs(v));
  const double tol = 1e-10 * fmax;
  AtomVector z{};
  std::array<std::size_t, kAtoms> p{};
  for (std::size_t outer = 0; outer < 3 * kAtoms; ++outer) {
    // Gradient of the objective (halved, negated) at x: w = f - g x.
    std::size_t best = kAtoms;
    double wbest = tol;
    for (std::size_t i = 0; i < kAtoms; ++i) {
      if (passive[i] || refused[i]) continue;
      double w = f[i];
      for (std::size_t k = 0; k < kAtoms; ++k) w -= g[i][k] * x[k];
      if (w > wbest) {
        wbest = w;
        best = i;
      }
    }
    if (best == kAtoms) return;
    passive[best] = true;
    for (std::size_t inner = 0; inner < 3 * kAtoms; ++inner) {
      std::size_t np = 0;
      for (std::size_t i = 0; i < kAtoms; ++i)
        if (passive[i]) p[np++] = i;
      if (!solve_passive(g, f, p, np, z)) {
        passive[best] = false;
        refused[best] = true;
        break;
      }
      bool feasible = true;
      double alpha = 1.0;
      for (std::size_t r = 0; r < np; ++r) {
        const std::size_t i = p[r];
        if (z[i] <= 0.0) {
          feasible = false;
          const double step = x[i] / (x[i] - z[i]);
          alpha = std::min(alpha, step);
        }
      }
      if (feasible) {
        x = z;
        break;
      }
      for (std::size_t r = 0; r < np; ++r) {
        const std::size_t i = p[r];
        x[i] += alpha * (z[i] - x[i]);
        if (x[i] <= 1e-12 * std::max(1.0, std::fabs(z[i]))) {
          x[i] = 0.0;
          passive[i] = false;
        }
      }
    }
  }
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
  if (!(mixed_share > 0.0 && mixed_share <= 1.0)) return fail(error, "shape.mixed_share: expected (0, 1]");
  if (!(min_explained >= 0.0 && min_explained < 1.0))
    return fail(error, "shape.min_explained: expected [0, 1)");
  if (!(min_valid_fraction > 0.0 && min_valid_fraction <= 1.0))
    return fail(error, "shape.min_valid_fraction: expected (0, 1]");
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

std::size_t shape_widths(std::size_t shape) {
  std::size_t count = 0;
  for (const Atom& a : kAtomTable) count += a.shape == shape ? 1 : 0;
  return count;
}

double shape_atom(std::size_t shape, std::size_t width, double u) {
  for (const Atom& a : kAtomTable) {
    if (a.shape != shape) continue;
    if (width == 0) return atom_value(a, u);
    --width;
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
  out.shape_iu.fill(0.0);
  out.shape_share.fill(0.0);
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

  // Atoms and Legendre rows depend only on N: cache them per thread, with their products over all
  // fibres (the fits over the valid fibres start from these).
  struct Basis {
    std::size_t n = 0;
    // Atom k's values over its support [begin[k], end[k]) (the fibres where it is not 0), from
    // atoms[offset[k]]: about half of kAtoms x n, which keeps the basis in the first-level cache
    // beside the integration's own data.
    std::vector<double> atoms;
    std::array<std::size_t, kAtoms> offset{};
    std::vector<double> legendre;  // (kMaxDegree + 1) x n
    std::array<std::array<double, kMaxDegree + 1>, kMaxDegree + 1> gram{};
    AtomMatrix atom_gram{};        // all fibres
    std::array<std::size_t, kAtoms> begin{}, end{};  // fibres where an atom is not 0
  };
  thread_local Basis basis;
  if (basis.n != n) {
    std::vector<double> full(kAtoms * n, 0.0);  // kAtoms x n
    basis.legendre.assign(static_cast<std::size_t>(kMaxDegree + 1) * n, 0.0);
    for (std::size_t j = 0; j < n; ++j) {
      const double u = (2.0 * static_cast<double>(j) + 1.0) / static_cast<double>(n) - 1.0;
      for (std::size_t a = 0; a < kShapeAtoms; ++a) full[a * n + j] = atom_value(kAtomTable[a], u);
      full[kUp * n + j] = 1.0;
      full[kDown * n + j] = -1.0;
      for (int k = 0; k <= kMaxDegree; ++k) basis.legendre[static_cast<std::size_t>(k) * n + j] = legendre(k, u);
    }
    for (std::size_t r = 0; r <= kMaxDegree; ++r)
      for (std::size_t c = 0; c <= kMaxDegree; ++c) {
        double acc = 0.0;
        for (std::size_t j = 0; j < n; ++j) acc += basis.legendre[r * n + j] * basis.legendre[c * n + j];
        basis.gram[r][c] = acc;
      }
    basis.atoms.clear();
    for (std::size_t a = 0; a < kAtoms; ++a) {
      std::size_t b0 = n, b1 = 0;
      for (std::size_t j = 0; j < n; ++j)
        if (full[a * n + j] != 0.0) {
          b0 = std::min(b0, j);
          b1 = j + 1;
        }
      basis.begin[a] = std::min(b0, b1);
      basis.end[a] = b1;
      basis.offset[a] = basis.atoms.size();
      basis.atoms.insert(basis.atoms.end(), full.begin() + static_cast<std::ptrdiff_t>(a * n + basis.begin[a]),
                         full.begin() + static_cast<std::ptrdiff_t>(a * n + basis.end[a]));
      for (std::size_t b = 0; b <= a; ++b) {
        double acc = 0.0;
        for (std::size_t j = 0; j < n; ++j) acc += full[a * n + j] * full[b * n + j];
        basis.atom_gram[a][b] = basis.atom_gram[b][a] = acc;
      }
    }
    basis.n = n;
  }
  auto leg = [&](std::size_t k, std::size_t j) { return basis.legendre[k * n + j]; };
  // Atom k at fibre j, for j in [begin[k], end[k]).
  auto atom_at = [&](std::size_t k, std::size_t j) { return basis.atoms[basis.offset[k] + (j - basis.begin[k])]; };

  // Mean, range and zones over the valid fibres.
  double lo = 0.0, hi = 0.0;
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
    ++used;
    const std::size_t z = std::min<std::size_t>(j * static_cast<std::size_t>(zones) / n,
                                                static_cast<std::size_t>(zones) - 1);
    zsum[z] += v;
    ++zcount[z];
  }
  out.fibres_used = used;
  for (std::size_t z = 0; z < static_cast<std::size_t>(zones); ++z)
    out.zone_iunits[z] = zcount[z] > 0 ? zsum[z] / zcount[z] : 0.0;
  if (used == 0 || static_cast<double>(used) < params.min_valid_fraction * static_cast<double>(n)) return;
  out.range_iu = hi - lo;

  // Least-squares Legendre fit (normal equations; at most 8 unknowns).
  const std::size_t m = static_cast<std::size_t>(std::min(degree + 1, used));
  std::array<std::array<double, kMaxDegree + 1>, kMaxDegree + 1> a{};
  std::array<double, kMaxDegree + 1> b{};
  // The data with invalid fibres as 0, so that the sums over the valid fibres run without a test.
  thread_local std::vector<double> masked;
  masked.resize(n);
  for (std::size_t j = 0; j < n; ++j) masked[j] = mask[j] != 0 ? iunits[j] : 0.0;
  const std::size_t invalid = n - static_cast<std::size_t>(used);
  for (std::size_t r = 0; r < m; ++r) b[r] = dot(&basis.legendre[r * n], masked.data(), n);
  if (invalid * 4 <= n) {
    // All or most fibres valid: the all-fibre products less those of the invalid fibres.
    a = basis.gram;
    for (std::size_t j = 0; j < n && invalid > 0; ++j) {
      if (mask[j] != 0) continue;
      for (std::size_t r = 0; r < m; ++r)
        for (std::size_t c = 0; c < m; ++c) a[r][c] -= leg(r, j) * leg(c, j);
    }
  } else {
    for (std::size_t j = 0; j < n; ++j) {
      if (mask[j] == 0) continue;
      for (std::size_t r = 0; r < m; ++r) {
        const double pr = leg(r, j);
        for (std::size_t c = r; c < m; ++c) a[r][c] += pr * leg(c, j);
      }
    }
    for (std::size_t r = 0; r < m; ++r)
      for (std::size_t c = 0; c < r; ++c) a[r][c] = a[c][r];
  }
  if (solve(a, b, static_cast<int>(m))) {
    for (std::size_t k = 1; k < m; ++k) out.coefficients[k - 1] = b[k];
    double ss = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
      if (mask[j] == 0) continue;
      double fit = 0.0;
      for (std::size_t k = 0; k < m; ++k) fit += b[k] * leg(k, j);
      const double e = iunits[j] - fit;
      ss += e * e;
    }
    out.residual_iu = std::sqrt(ss / used);
  }

  // Range after a moving average over a few fibres (2 r + 1, r = N / 80: 5 of 200), so that
  // fibre-to-fibre noise alone does not make a flat strip look defective.
  const std::size_t rad = n / 80;
  double slo = 0.0, shi = 0.0;
  bool sfirst = true;
  double wsum = 0.0;  // sum and count of the valid fibres in the window [j - rad, j + rad]
  int wcount = 0;
  for (std::size_t k = 0; k < std::min(n, rad); ++k)
    if (mask[k] != 0) {
      wsum += iunits[k];
      ++wcount;
    }
  for (std::size_t j = 0; j < n; ++j) {
    if (j + rad < n && mask[j + rad] != 0) {
      wsum += iunits[j + rad];
      ++wcount;
    }
    if (j > rad && mask[j - rad - 1] != 0) {
      wsum -= iunits[j - rad - 1];
      --wcount;
    }
    if (mask[j] == 0) continue;
    const double sm = wsum / wcount;
    if (sfirst) {
      slo = shi = sm;
      sfirst = false;
    } else {
      slo = std::min(slo, sm);
      shi = std::max(shi, sm);
    }
  }

  // Non-negative decomposition into the basic shapes' atoms. With the elongations the data are
  // the elongations themselves and the uniform shape is the non-negative constant atom; without,
  // the relative profile with a free offset (+1 and -1 atoms). A weighted lasso chooses the
  // atoms: atom k enters only while its correlation with the residual exceeds kEntry times
  // |A_k| |d - mean(d)|, so that shapes covering the width together (centre + quarters + edges
  // ~ a constant) do not stand in for the offset or the uniform shape, and an atom that explains
  // less than about kEntry^2 of the profile's variation stays out. The amplitudes are then refit
  // without the penalty on the atoms chosen (no shrinkage).
  bool use_elongation = elongation.size() == n;
  if (use_elongation)
    for (std::size_t j = 0; j < n && use_elongation; ++j)
      if (mask[j] != 0 && !std::isfinite(elongation[j])) use_elongation = false;
  if (use_elongation)
    for (std::size_t j = 0; j < n; ++j) masked[j] = mask[j] != 0 ? elongation[j] : 0.0;
  const double* d = masked.data();  // the data, 0 at invalid fibres
  double dsum = 0.0, dss = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    dsum += d[j];
    dss += d[j] * d[j];
  }
  const double dvar = std::max(0.0, dss - dsum * dsum / used);  // sum (d - mean d)^2
  AtomMatrix g{};
  AtomVector f{};
  // Over each atom's support only (most are 0 on most of the width); the constant atoms'
  // products are the data's sum.
  for (std::size_t k = 0; k < kShapeAtoms; ++k)
    f[k] = dot(&basis.atoms[basis.offset[k]], d + basis.begin[k], basis.end[k] - basis.begin[k]);
  f[kUp] = dsum;
  f[kDown] = -dsum;
  if (invalid * 4 <= n) {
    // All or most fibres valid: the all-fibre products less those of the invalid fibres.
    g = basis.atom_gram;
    AtomVector col{};
    for (std::size_t j = 0; j < n && invalid > 0; ++j) {
      if (mask[j] != 0) continue;
      for (std::size_t k = 0; k < kAtoms; ++k)
        col[k] = j >= basis.begin[k] && j < basis.end[k] ? atom_at(k, j) : 0.0;
      for (std::size_t k = 0; k < kAtoms; ++k) {
        if (col[k] == 0.0) continue;
        for (std::size_t l = 0; l < kAtoms; ++l) g[k][l] -= col[k] * col[l];
      }
    }
  } else {
    for (std::size_t k = 0; k < kAtoms; ++k)
      for (std::size_t l = 0; l <= k; ++l) {
        double gl = 0.0;
        const std::size_t j1 = std::min(basis.end[k], basis.end[l]);
        for (std::size_t j = std::max(basis.begin[k], basis.begin[l]); j < j1; ++j)
          if (mask[j] != 0) gl += atom_at(k, j) * atom_at(l, j);
        g[k][l] = g[l][k] = gl;
      }
  }
  std::array<bool, kAtoms> allowed{};
  allowed.fill(true);
  allowed[kDown] = !use_elongation;
  AtomVector fp = f, x{};
  const double dnorm = std::sqrt(dvar);
  for (std::size_t k = 0; k < kAtoms; ++k) {
    const bool free_offset = !use_elongation && (k == kUp || k == kDown);
    if (!free_offset) fp[k] -= kEntry * std::sqrt(g[k][k]) * dnorm;
  }
  nnls(g, fp, allowed, x);
  // Refit on the chosen atoms without the penalty: usually every coefficient stays positive and
  // one solve does it; otherwise the constrained fit over those atoms.
  std::array<std::size_t, kAtoms> chosen{};
  std::size_t nchosen = 0;
  for (std::size_t k = 0; k < kAtoms; ++k) {
    allowed[k] = allowed[k] && (x[k] > 0.0 || (!use_elongation && (k == kUp || k == kDown)));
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
  std::array<double, kShapeCount> amp{};
  for (std::size_t k = 0; k < kShapeAtoms; ++k) amp[kAtomTable[k].shape] += x[k];
  if (use_elongation) amp[kShapeUniform] = x[kUp];
  double xgx = 0.0, xf = 0.0;
  for (std::size_t k = 0; k < kAtoms; ++k) {
    xf += x[k] * f[k];
    for (std::size_t l = 0; l < kAtoms; ++l) xgx += x[k] * g[k][l] * x[l];
  }
  const double residual_ss = std::max(0.0, dss - 2.0 * xf + xgx);

  out.shape_iu = amp;
  out.defect_score = dvar > 0.0 ? std::clamp(1.0 - residual_ss / dvar, 0.0, 1.0) : 0.0;
  // The share each shape carries: its amplitude relative to the largest shape's.
  const double largest = *std::max_element(amp.begin(), amp.end());
  for (std::size_t k = 0; k < kShapeCount; ++k) out.shape_share[k] = largest > 0.0 ? amp[k] / largest : 0.0;

  if (shi - slo < params.flat_range_iu) {
    // The relative profile is flat: flat, unless every fibre is long alike.
    if (amp[kShapeUniform] >= params.flat_range_iu) {
      out.defect = DefectClass::kHerringboneMixed;
    } else {
      out.defect = DefectClass::kFlat;
      out.defect_score = 0.0;
      out.shape_iu.fill(0.0);
      out.shape_share.fill(0.0);
    }
    return;
  }
  auto is_present = [&](std::size_t s) { return amp[s] > 0.0 && out.shape_share[s] >= params.mixed_share; };
  // The shapes present and the class each names alone; wavy edges left and right are one shape.
  const bool left = is_present(kShapeEdgeLeft), right = is_present(kShapeEdgeRight);
  const DefectClass edges = left && right ? DefectClass::kWavyEdgesBoth
                            : left        ? DefectClass::kWavyEdgeLeft
                                          : DefectClass::kWavyEdgeRight;
  const std::array<std::pair<bool, DefectClass>, 5> shapes = {{{is_present(kShapeUniform), DefectClass::kHerringboneMixed},
                                                               {is_present(kShapeTilt), DefectClass::kTilt},
                                                               {left || right, edges},
                                                               {is_present(kShapeCentre), DefectClass::kCentreBuckle},
                                                               {is_present(kShapeQuarter), DefectClass::kQuarterBuckle}}};
  int kinds = 0;
  DefectClass only = DefectClass::kHerringboneMixed;
  for (const auto& [present, named] : shapes)
    if (present) {
      ++kinds;
      only = named;
    }
  out.defect = kinds == 1 && out.defect_score >= params.min_explained ? only : DefectClass::kHerringboneMixed;
}

}  // namespace flatsight::flatness
