#pragma once
// The replay of a recording through the chain, shared by `flatsight replay` and
// `flatsight integrate --recording`.

#include <cstdint>
#include <string>
#include <vector>

namespace flatsight::tools {

struct ReplayOptions {
  std::string recording;
  std::string extraction_config, integration_config, calibration;
  std::string out;
  /// Not empty: the extraction stage's strip profiles, with the speed and strip data, recorded
  /// into this MCAP file (to tune the integration alone: `flatsight integrate --recording`).
  std::string strip_profiles_out;
  bool json = false;
  bool verbose = false;         ///< a line per flatness profile on stdout
  bool progress = true;         ///< a progress bar on stderr when it is a terminal
  bool integrate_only = false;  ///< the recording's strip profiles, even when it has frames
};

struct ReplayStrip {
  std::string id;
  double length_m = 0.0;
  std::uint32_t intervals = 0;
  double max_iunits = 0.0;
  std::string map;  ///< the PNG written, or empty
};

struct ReplaySummary {
  std::uint64_t frames = 0;  ///< frames (or strip profiles) read
  std::uint64_t frames_unusable = 0, bad_messages = 0, speed_samples = 0, profiles = 0;
  std::uint64_t strip_ids_refused = 0;
  std::vector<ReplayStrip> strips;
  double seconds = 0.0;
};

/// Runs the replay; prints what it used and a summary on stderr. Returns the exit status (0 done,
/// 1 failed while replaying, 2 bad input).
int run_replay(const ReplayOptions& options);

}  // namespace flatsight::tools
