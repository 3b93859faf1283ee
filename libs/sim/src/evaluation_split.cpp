#include "flatsight/sim/evaluation_split.hpp"

namespace flatsight::sim {

const EvaluationSplit& stray_evaluation_split() {
  static const EvaluationSplit split = [] {
    EvaluationSplit s;
    s.tuning_families = {"stray_lines", "stray_specular", "stray_blobs", "stray_combined"};
    s.heldout_families = {"heldout_stray_slanted", "heldout_stray_all"};
    s.reference_families = {"clean", "adverse_all"};
    s.tuning_seeds = {1, 2, 3, 4, 5, 6};
    s.heldout_seeds = {9001, 9002, 9003, 9004, 9005, 9006};
    return s;
  }();
  return split;
}

}  // namespace flatsight::sim
