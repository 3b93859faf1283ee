#pragma once
/// A strip-emulator scenario rendered straight into a recording, written as the recorder writes
/// one (docs/recording.md): channels flatsight/frames and flatsight/speed (omgidl schemas, CDR
/// samples), frames as zlib streams, the metadata records. How a user gets a recording without a
/// mill (`flatsight simulate --record FILE`), and the tests' recordings.

#include <cstdint>
#include <string>

#include "flatsight/recording/mcap_writer.hpp"
#include "flatsight/sim/scenario.hpp"

namespace flatsight::tools {

struct EmulatedRecordingOptions {
  int frames = 0;                 ///< <= 0: the scenario's camera.frames
  std::uint64_t seed = 0;
  /// Frames stored RAW (no compression) instead of zlib: one in every `raw_every` (0: none), as
  /// the recorder does when compression falls behind.
  int raw_every = 0;
  std::uint64_t chunk_size_bytes = 4u << 20;
  std::string name = "emulated";  ///< flatsight.recording name
  std::string scenario_file;      ///< for the metadata
};

/// What was written.
struct EmulatedRecordingResult {
  std::uint64_t frames = 0, speed_samples = 0, bytes = 0;
};

/// Adds the schema (omgidl, the IDL text of idl/) and the channel (cdr) of a flatsight topic, as
/// the recorder does. Returns the channel id, or 0 (see writer.status()).
std::uint16_t add_topic_channel(recording::McapWriter& writer, const char* topic);

/// Renders and writes `path`. Throws std::runtime_error naming the file on failure.
EmulatedRecordingResult write_emulated_recording(const sim::Scenario& scenario, const std::string& path,
                                                 const EmulatedRecordingOptions& options);

}  // namespace flatsight::tools
