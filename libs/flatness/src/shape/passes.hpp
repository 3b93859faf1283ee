#pragma once

// The passes of analyse_shape, in the order it runs them (docs/flatness.md has the table), over
// one explicit state: zones.cpp (valid fibres, zones and range), legendre.cpp (the coefficients),
// zones.cpp again (the smoothed range), decomposition.cpp (the basic shapes' amplitudes),
// classify.cpp (the defect class).

#include "flatsight/flatness/shape.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace flatsight::flatness::shape {

constexpr int kMaxDegree = 7;

/// The atoms of the basic shapes (see shape.hpp), in the order shape_atom numbers them.
enum class Form { kTiltRight, kTiltLeft, kRamp, kRounded, kPeaked };
struct Atom {
  std::size_t shape;
  Form form;
  double width;  ///< ramp: onset; rounded, peaked: half-width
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
/// Two constant atoms after the shapes' own: +1 (the uniform shape when the elongations are
/// given, else with -1 the free offset of a profile relative to a reference fibre).
constexpr std::size_t kUp = kShapeAtoms, kDown = kShapeAtoms + 1, kAtoms = kShapeAtoms + 2;

/// The normalised width of fibre j of n, u_j = (2 j + 1) / n - 1 (-1 is the left edge).
inline double normalised_width(std::size_t j, std::size_t n) {
  return (2.0 * static_cast<double>(j) + 1.0) / static_cast<double>(n) - 1.0;
}

/// Atom `a` at normalised width u.
double atom_value(const Atom& a, double u);

/// Sum of a[i] b[i], i < len, in four interleaved partial sums (the compiler may not reorder a
/// floating-point sum by itself; four independent chains keep the multiply-add units busy).
double dot(const double* a, const double* b, std::size_t len);

/// One profile's analysis in progress.
struct ShapeState {
  std::span<const double> iunits;
  std::span<const double> elongation;  ///< empty, or one per fibre
  const ShapeParams& params;
  ShapeResult& out;
  std::size_t n = 0;                   ///< fibres
  int degree = 0;                      ///< Legendre degree, clamped to 1..kMaxDegree
  int zones = 0;                       ///< zones, clamped to 1..64
  std::vector<std::uint8_t>& mask;     ///< 1: a valid fibre with a finite value
  std::vector<double>& masked;         ///< the data fitted, 0 at invalid fibres
  int used = 0;                        ///< valid fibres (mask 1)
};

// zones.cpp
/// st.mask from the validity and the values (a value that is not a number counts as invalid).
void valid_fibres(ShapeState& st, std::span<const std::uint8_t> valid);
/// out.fibres_used, zone_iunits and range_iu over the valid fibres (st.used). False when they are
/// fewer than min_valid_fraction * N: nothing more to analyse.
bool zones_and_range(ShapeState& st);
/// The range after a moving average over 2 r + 1 fibres (r = N / 80: 5 of 200), so that
/// fibre-to-fibre noise alone does not make a flat strip look defective.
double smoothed_range(const ShapeState& st);

// legendre.cpp
/// out.coefficients and residual_iu: the least-squares Legendre fit of the valid I-units.
/// Leaves st.masked holding the I-units, 0 at invalid fibres.
void legendre_fit(ShapeState& st);

// decomposition.cpp
/// out.shape_iu, shape_share and defect_score: the non-negative decomposition of the profile into
/// the basic shapes' atoms (a weighted lasso chooses them, then a refit without the penalty).
void decompose(ShapeState& st);

// classify.cpp
/// out.defect (and, for a flat profile, shape_iu, shape_share and defect_score zeroed), from the
/// smoothed range and the decomposition.
void classify(ShapeState& st, double smoothed_range_iu);

}  // namespace flatsight::flatness::shape
