#pragma once
/// The configuration of flatsight-recorder (deploy/config/recorder.yaml documents each key).

#include <string>
#include <vector>

#include "flatsight/recorder/recorder.hpp"

namespace flatsight::recorder {

struct RecorderConfig {
  std::string file;          ///< the file read, "(defaults)" without one
  RecorderOptions recorder;  ///< known_topics, software_version and host are the shell's to fill
  std::size_t dds_queue_frames = 32;   ///< the DDS reader's queue of frames (drop oldest, counted): the frames writer's history
  std::size_t dds_queue_samples = 256;  ///< the DDS reader's queue of every other topic
  /// SCHED_FIFO priority of the DDS thread that takes the frames (0: normal scheduling).
  int receive_rt_priority = 1;
  /// START_PLAYBACK at rate max: frames delivered without their strip profile (on
  /// flatsight/strip_profiles, the extraction's answer) before the next waits; 0: no flow control.
  int playback_flow_window = 2;
  double playback_credit_timeout_s = 2.0;  ///< the longest wait for such a credit
  /// START_PLAYBACK: true (`playback.frames: stored`) publishes frames stored ZLIB as stored,
  /// without inflating them (PlaybackOptions::inflate false; the extraction inflates them);
  /// false (`raw`, the default) publishes them RAW, as the camera gave them.
  bool playback_frames_stored = false;
  int status_period_ms = 1000;          ///< status published at least this often
  int health_period_ms = 1000;
};

/// Reads and checks `path` (empty: the defaults). `topics` are the names a recording may hold.
/// Relative paths in the file are taken from its directory. False with one line per problem in
/// `errors`, each naming the file and the key.
bool load_config(const std::string& path, const std::vector<std::string>& topics, RecorderConfig& out,
                 std::vector<std::string>* errors);

}  // namespace flatsight::recorder
