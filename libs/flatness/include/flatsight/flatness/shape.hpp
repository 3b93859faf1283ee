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
/// Defect class: the profile minus its mean, d_j, is compared with one pattern per class by the
/// correlation coefficient over the valid fibres (so the class does not depend on the reference
/// fibre nor on the magnitude); the best pattern wins if its correlation reaches
/// `min_correlation`, otherwise the profile is "herringbone/mixed". Patterns, with
/// r(x) = max(0, (x - e) / (1 - e))^2 and e = `edge_onset`:
///   tilt            +-u (either sign)
///   wavy edge left  r(-u)            wavy edge right r(u)          both edges  r(|u|)
///   centre buckle   max(0, 1 - (u / c)^2), c = `centre_halfwidth`
///   quarter buckle  exp(-((|u| - 0.5) / q)^2), q = `quarter_width`
///   herringbone     the negative of the quarter pattern (centre and edges long together)
/// A profile whose range (max - min), after a moving average over 2 r + 1 fibres (r = N / 80, so
/// 5 fibres of 200: fibre-to-fibre noise alone must not look like a defect), is below
/// `flat_range_iu` is "flat" whatever its shape.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "flatsight/flatness/profile.hpp"

namespace flatsight::flatness {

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
  /// Lowest correlation with a pattern that names the class; below it: herringbone/mixed. (0, 1].
  double min_correlation = 0.8;
  /// Where the edge patterns start rising, in normalised width. (0, 1).
  double edge_onset = 0.5;
  /// Half-width of the centre-buckle pattern, normalised width. (0, 1].
  double centre_halfwidth = 0.6;
  /// Width of the quarter-buckle bumps, normalised width. (0, 1].
  double quarter_width = 0.2;
  /// Fewest valid fibres, as a fraction of N, for any shape result (else class kUnknown). (0, 1].
  double min_valid_fraction = 0.5;
  /// Every fibre long: when the elongations (I-units against a flat fibre) are given and their
  /// 10th percentile is at least this fraction of their 90th (itself at least `flat_range_iu`),
  /// the strip waves all across -- a herringbone, or centre and edges long together -- whatever
  /// the small differences between fibres look like: kHerringboneMixed. (0, 1].
  double all_long_ratio = 0.5;

  bool validate(std::string* error) const;
};

/// Result of `analyse_shape`.
struct ShapeResult {
  DefectClass defect = DefectClass::kUnknown;
  double defect_score = 0.0;              ///< correlation with the winning pattern
  std::vector<double> coefficients;       ///< c_1..c_degree, I-units (see above)
  std::vector<double> zone_iunits;        ///< `zone_count` values; 0 for a zone without valid fibres
  double residual_iu = 0.0;               ///< RMS of profile minus fit over valid fibres
  double range_iu = 0.0;                  ///< max - min over valid fibres
  int fibres_used = 0;
};

/// Analyses one profile. `iunits` and `valid` have N elements; `elongation` is empty or has N
/// elements (each fibre's I-units against a flat fibre, for the all-long test of
/// `ShapeParams::all_long_ratio`). Never throws; allocation only to size `out`'s vectors (reuse
/// `out` to avoid it). O(N * degree^2).
void analyse_shape(std::span<const double> iunits, std::span<const std::uint8_t> valid,
                   const ShapeParams& params, ShapeResult& out,
                   std::span<const double> elongation = {});

/// The class pattern used by `analyse_shape` at normalised width u (tests and docs use it).
/// kFlat and kUnknown give 0.
double defect_pattern(DefectClass defect, double u, const ShapeParams& params);

/// Legendre polynomial P_k(u) by the three-term recurrence.
double legendre(int k, double u);

}  // namespace flatsight::flatness
