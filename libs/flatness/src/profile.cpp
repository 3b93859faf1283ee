#include "flatsight/flatness/profile.hpp"

namespace flatsight::flatness {

const char* to_string(DefectClass defect) {
  switch (defect) {
    case DefectClass::kFlat: return "flat";
    case DefectClass::kTilt: return "tilt";
    case DefectClass::kWavyEdgeLeft: return "wavy_edge_left";
    case DefectClass::kWavyEdgeRight: return "wavy_edge_right";
    case DefectClass::kWavyEdgesBoth: return "wavy_edges_both";
    case DefectClass::kCentreBuckle: return "centre_buckle";
    case DefectClass::kQuarterBuckle: return "quarter_buckle";
    case DefectClass::kHerringboneMixed: return "herringbone_mixed";
    case DefectClass::kUnknown: break;
  }
  return "unknown";
}

const char* to_string(ReferenceFibre reference) {
  switch (reference) {
    case ReferenceFibre::kShortest: return "shortest";
    case ReferenceFibre::kCentre: return "centre";
    case ReferenceFibre::kMean: break;
  }
  return "mean";
}

bool parse_reference(std::string_view text, ReferenceFibre* out) {
  if (text == "shortest") {
    *out = ReferenceFibre::kShortest;
  } else if (text == "centre" || text == "center") {
    *out = ReferenceFibre::kCentre;
  } else if (text == "mean") {
    *out = ReferenceFibre::kMean;
  } else {
    return false;
  }
  return true;
}

}  // namespace flatsight::flatness
