#include "flatsight/flatness/shape.hpp"

#include "shape/passes.hpp"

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

}  // namespace

bool ShapeParams::validate(std::string* error) const {
  if (polynomial_degree < 1 || polynomial_degree > shape::kMaxDegree)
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

// The passes in order (shape/passes.hpp; docs/flatness.md has the table).
void analyse_shape(std::span<const double> iunits, std::span<const std::uint8_t> valid,
                   const ShapeParams& params, ShapeResult& out, std::span<const double> elongation) {
  const std::size_t n = std::min(iunits.size(), valid.size());
  const int degree = std::clamp(params.polynomial_degree, 1, shape::kMaxDegree);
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
  thread_local std::vector<std::uint8_t> mask;
  thread_local std::vector<double> masked;
  shape::ShapeState st{iunits.first(n), elongation, params, out, n, degree, zones, mask, masked};
  shape::valid_fibres(st, valid);                              // zones.cpp
  if (!shape::zones_and_range(st)) return;                     // zones.cpp
  shape::legendre_fit(st);                                     // legendre.cpp
  const double smoothed = shape::smoothed_range(st);           // zones.cpp
  shape::decompose(st);                                        // decomposition.cpp
  shape::classify(st, smoothed);                               // classify.cpp
}

}  // namespace flatsight::flatness
