#pragma once
/// The split of the stray-light scenarios and seeds into a tuning set and a held-out set.
///
/// The extraction may be tuned on the tuning families at the tuning seeds only. Its figures are
/// reported on the held-out set: every family (tuning and held-out) rendered at the held-out
/// seeds. The held-out families are kinds of stray light that tuning never sees at any seed
/// (dashed and slanted segments; every kind together with every older adverse condition). The
/// same split is written down in docs/extraction.md.
#include <cstdint>
#include <string>
#include <vector>

namespace flatsight::sim {

struct EvaluationSplit {
  std::vector<std::string> tuning_families;    ///< scenario names (deploy/scenarios/<name>.yaml)
  std::vector<std::string> heldout_families;   ///< never rendered while tuning
  std::vector<std::string> reference_families; ///< older scenarios evaluated alongside (no regression)
  std::vector<std::uint64_t> tuning_seeds;
  std::vector<std::uint64_t> heldout_seeds;
  /// Frame times of each (family, seed): first_time_s + k * time_step_s while the strip is present.
  double first_time_s = 1.0;
  double time_step_s = 0.61;
};

/// The split used by the stray-light evaluation (bench_stripe_stray) and its tests.
const EvaluationSplit& stray_evaluation_split();

}  // namespace flatsight::sim
