#pragma once
/// Shape of a flatness profile: orthogonal-polynomial coefficients, zone values and defect class.
///
/// Normalised width: fibre j of N sits at u_j = (2 j + 1) / N - 1, in (-1, 1), -1 the left edge.
///
/// Coefficients: the valid I-units values are fitted in the least-squares sense by
/// sum_k c_k P_k(u), P_k the Legendre polynomials (orthogonal on [-1, 1], P_k(1) = 1), k = 0..degree.
/// c_0 is the mean; c_1 (tilt), c_2 (bending: > 0 edges long, < 0 centre long), c_3 (cubic,
/// asymmetric), c_4 (quarter: > 0 centre and edges long, < 0 quarters long) ... are the terms a
/// flatness controller acts on; each is the I-units its term adds at the right edge (u = 1).
///
/// Defect class: the profile is decomposed into the basic shapes a flatness engineer names, and
/// the class is the shape that carries it -- or herringbone/mixed when two or more distinct
/// shapes each carry a substantial part.
///
/// Basic shapes (`kShape*`) and their atoms, each 0 where it does not reach and 1 at its peak,
/// with r(x, e) = max(0, (x - e) / (1 - e))^2, p(x, w) = max(0, 1 - (x / w)^2) (rounded) and
/// q(x, w) = max(0, 1 - |x| / w)^2 (peaked):
///   tilt             (1 + u) / 2, (1 - u) / 2             (right / left fibres long)
///   wavy edge left   r(-u, e), e = 0.8, 0.6, 0.4, 0 (the last: bending, edges long from the centre)
///   wavy edge right  r(u, e),  e = 0.8, 0.6, 0.4, 0
///   centre buckle    p(u, w), w = 0.4, 0.7, 1.0; q(u, w), w = 0.4, 0.7, 1.0
///   quarter buckle   p(|u| - 0.5, w), w = 0.25, 0.45; q(|u| - 0.5, w), w = 0.25, 0.45
///   uniform          1 (every fibre long alike: a herringbone's waves; only with elongations)
/// Several widths and two profiles per shape so that a narrow, a broad, a rounded and a pointed
/// buckle are each described by their own shape, not by a mixture of others.
///
/// Fit: with the elongations (I-units of each fibre against a flat fibre) the data are the
/// elongations and the uniform atom is one of the non-negative atoms; without them, the I-units
/// relative to the reference with a free offset (no uniform shape). The valid fibres are fitted
/// in the least-squares sense by a NON-NEGATIVE combination of the atoms: a defect only ever
/// adds length to its fibres, and the sign is what tells a quarter buckle (quarters long) from
/// centre and edges long together, which differ only in sign once the offset is free. The atoms
/// are chosen by a weighted lasso (atom k enters only while its correlation with the residual is
/// above 0.03 |A_k| |d - mean(d)|: it must explain more than about 0.1 % of the profile's
/// variation), so that shapes which together cover the width -- centre + quarters + edges, about
/// a constant -- do not stand in for the offset or the uniform shape; the chosen atoms are then
/// refit without the penalty. A shape's amplitude (`ShapeResult::shape_iu`) is the sum of its
/// atoms' coefficients: the I-units it adds at its peak.
///
/// Class: a profile with fewer than `min_valid_fraction * N` valid fibres is kUnknown. A profile
/// whose range, after a moving average over 2 r + 1 fibres (r = N / 80: 5 of 200, so that
/// fibre-to-fibre noise alone does not look like a defect), is below `flat_range_iu` is kFlat --
/// unless its uniform amplitude reaches `flat_range_iu`: every fibre long alike, herringbone/mixed.
/// Otherwise a shape is present when its amplitude is at least `mixed_share` times the largest
/// shape's; wavy edges left and right present together are one shape, wavy edges both. One shape
/// present: its class (the uniform one: herringbone/mixed); two or more: herringbone/mixed; and
/// herringbone/mixed too if the shapes explain less than `min_explained` of the profile's
/// variance (no basic shape describes it).

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "flatsight/flatness/profile.hpp"

namespace flatsight::flatness {

/// Basic shapes of the decomposition: indices into `ShapeResult::shape_iu`.
inline constexpr std::size_t kShapeUniform = 0;    ///< every fibre long alike (herringbone)
inline constexpr std::size_t kShapeTilt = 1;       ///< one edge long, the other short (bad leveling)
inline constexpr std::size_t kShapeEdgeLeft = 2;   ///< wavy edge left
inline constexpr std::size_t kShapeEdgeRight = 3;  ///< wavy edge right
inline constexpr std::size_t kShapeCentre = 4;     ///< centre buckle
inline constexpr std::size_t kShapeQuarter = 5;    ///< quarter buckles
inline constexpr std::size_t kShapeCount = 6;

/// Parameters of the shape analysis.
struct ShapeParams {
  /// Highest Legendre degree fitted (the coefficients reported are k = 1..degree). 1..7.
  int polynomial_degree = 4;
  /// Number of zones across the width for `zone_iunits` (actuator zones). 1..64 (IDL MAX_ZONES).
  int zone_count = 5;
  /// Below this range of I-units (max - min of the smoothed valid fibres) the profile is flat. The paper's
  /// smallest defect range is 0-10 I-units and its error dispersion there is +-0.7 I-units:
  /// 3 I-units is well above the measurement noise and below anything a mill corrects. >= 0.
  double flat_range_iu = 3.0;
  /// A basic shape is present (counts toward the class) when its amplitude is at least this
  /// fraction of the largest shape's; two or more distinct shapes present: herringbone/mixed.
  /// 0.15 sits between what the fit leaves of other shapes in a single defect and the weakest
  /// second defect it must see. On the emulator's single-defect scenarios the other shapes stay
  /// below 0.03 of the defect (0.08 at 5 I-units with image noise); a centre buckle of 25 I beside
  /// wavy edges of 35 I shows, in a 2 m interval whose partial waves catch little of its 1.3 m
  /// waves, at 0.23 to 0.41 of the edges. So a wavy edge with a tilt of a tenth of its I-units is
  /// still a wavy edge (the tilt is the leveling's side matter), while a tilt of 40 % beside a
  /// quarter buckle makes it mixed. (0, 1].
  double mixed_share = 0.15;
  /// Lowest fraction of the profile's variance (valid fibres, about the mean) the basic shapes
  /// must explain to name one class; below it no basic shape describes the profile:
  /// herringbone/mixed. 0.5: a single defect of 3.5 I-units range under the paper's 0.7 I-units
  /// noise is still about 2/3 explained, a profile like sin(5 pi u) is not. [0, 1).
  double min_explained = 0.5;
  /// Fewest valid fibres, as a fraction of N, for any shape result (else class kUnknown). (0, 1].
  double min_valid_fraction = 0.5;

  /// True if every field is in its range; otherwise false and `*error` (if not null) names the
  /// field ("shape.<field>: expected ...").
  bool validate(std::string* error) const;
};

/// Result of `analyse_shape`.
struct ShapeResult {
  DefectClass defect = DefectClass::kUnknown;
  /// Fraction of the profile's variance (valid fibres, about the mean) the basic shapes explain,
  /// [0, 1]; 0 for kFlat and kUnknown.
  double defect_score = 0.0;
  /// Amplitude of each basic shape (index `kShape*`), I-units at its peak; all 0 for kFlat and
  /// kUnknown.
  std::array<double, kShapeCount> shape_iu{};
  /// Each shape's amplitude relative to the largest one's (1 for the largest), the figure
  /// `ShapeParams::mixed_share` is compared with; all 0 for kFlat and kUnknown.
  std::array<double, kShapeCount> shape_share{};
  std::vector<double> coefficients;       ///< c_1..c_degree, I-units (see above)
  std::vector<double> zone_iunits;        ///< `zone_count` values; 0 for a zone without valid fibres
  double residual_iu = 0.0;               ///< RMS of profile minus fit over valid fibres
  double range_iu = 0.0;                  ///< max - min over valid fibres
  int fibres_used = 0;
};

/// Analyses one profile. `iunits` and `valid` have N elements; `elongation` is empty or has N
/// elements (each fibre's I-units against a flat fibre, for the uniform shape). Never throws;
/// allocation only to size `out`'s vectors (reuse `out` to avoid it). O(N * (degree^2 + 22)).
void analyse_shape(std::span<const double> iunits, std::span<const std::uint8_t> valid,
                   const ShapeParams& params, ShapeResult& out,
                   std::span<const double> elongation = {});

/// Atom `width` (0..shape_widths(shape) - 1, in the order listed above: tilt 0 right fibres long,
/// 1 left; edges onset 0.8, 0.6, 0.4; centre and quarter the rounded widths, then the peaked
/// ones) of basic shape `shape` (a `kShape*` index other than kShapeUniform) at normalised width
/// u, as `analyse_shape` fits it. 0 for an index out of range.
double shape_atom(std::size_t shape, std::size_t width, double u);

/// Number of atoms (widths) of a basic shape; 0 for kShapeUniform or an index out of range.
std::size_t shape_widths(std::size_t shape);

/// Legendre polynomial P_k(u) by the three-term recurrence.
double legendre(int k, double u);

}  // namespace flatsight::flatness
