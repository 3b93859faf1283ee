#pragma once
/// The integration's configuration (deploy/config/integration.yaml, every key in
/// docs/configuration.md) and its strip files, shared by flatsight-integration and
/// `flatsight integrate`, so that a replay of recorded strip profiles runs with the very
/// parameters, and writes the very files, of the live service.

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "flatsight/flatness/integration.hpp"
#include "flatsight/pipeline/strip_integrator.hpp"

namespace flatsight::pipeline {

struct IntegrationSettings {
  StripIntegratorParams params;
  std::string calibration;    ///< the extraction's calibration.yaml: its laser plane's angle
  std::string out_dir;        ///< each strip's profiles.csv and map.png go to <out_dir>/<strip>/
  double map_width_mm = 0.0;  ///< 0: the strip's measured width
};

/// Reads `path` (empty: every default) into `settings`. False with one line per problem in
/// `errors`, each naming the file and the key.
bool load_integration_settings(const std::string& path, IntegrationSettings& settings,
                               std::vector<std::string>* errors);

/// Sets `settings.params.integration.laser_tan` from `settings.calibration` (none given: 0, a
/// vertical plane, with a warning in `message`). False with the reason in `message`.
bool apply_laser_plane(IntegrationSettings& settings, std::string* message);

/// The log lines of the service (and of `flatsight integrate`), without a newline:
/// "profile strip=S interval=N A-B m defect=D max=M I quality=ok|unusable[ flags=F]" and
/// "strip S tail out: L m, N intervals, mean |I| X, max M I".
std::string describe_profile(const flatness::FlatnessProfile& p);
std::string describe_tail(const StripEventData& e);

/// The largest n of the directories "<prefix>-<n>" under `dir` (0 when there is none or `dir`
/// cannot be read): the strips a previous run of the integration numbered itself.
std::uint64_t highest_strip_number(const std::string& dir, const std::string& prefix);

/// Each strip's files under a directory: <dir>/<strip>/profiles.csv (one row per fibre per
/// interval, flushed with every profile) and, at the tail, <dir>/<strip>/map.png. The profiles of
/// a strip joined under way (kHeadMissed: the integration restarted in its middle) whose
/// profiles.csv exists are appended to it, so that a restart does not erase what was measured
/// of the strip before it.
class StripFiles {
 public:
  /// `dir` empty: nothing is written.
  explicit StripFiles(std::string dir) : dir_(std::move(dir)) {}
  /// False with the reason in `error` when the directory or the file cannot be written.
  bool profile(const flatness::FlatnessProfile& p, std::string* error);
  /// Draws the strip's map; `width_mm` 0: the event's mean width (else 1500). Writes the PNG's
  /// path to `path`. False with the reason in `error`; true and nothing written for an empty map.
  bool tail(const StripEventData& e, double width_mm, std::string* path, std::string* error);

 private:
  std::string dir_;
  std::string strip_;
  std::ofstream csv_;
};

}  // namespace flatsight::pipeline
