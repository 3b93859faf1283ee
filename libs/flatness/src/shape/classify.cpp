// Pass of analyse_shape: the defect class, from the smoothed range and the basic shapes'
// amplitudes (see ShapeParams).

#include "passes.hpp"

#include <utility>

namespace flatsight::flatness::shape {

void classify(ShapeState& st, double smoothed_range_iu) {
  ShapeResult& out = st.out;
  const ShapeParams& params = st.params;
  const std::array<double, kShapeCount>& amp = out.shape_iu;
  if (smoothed_range_iu < params.flat_range_iu) {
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
  // One shape present names the class; two or more, or a profile the shapes explain too little
  // of, are herringbone/mixed.
  out.defect = kinds == 1 && out.defect_score >= params.min_explained ? only : DefectClass::kHerringboneMixed;
}

}  // namespace flatsight::flatness::shape
