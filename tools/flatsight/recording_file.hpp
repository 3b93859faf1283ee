#pragma once
/// What `flatsight recording info` and `check` say about a recording: the MCAP file read whole by
/// McapReader (every CRC), each channel's messages counted, and the frames' pixels examined (the
/// recorder's conventions: docs/recording.md). Shared by the command line and the reader's fuzzer.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flatsight/recording/mcap_reader.hpp"

namespace flatsight::tools {

/// One channel of a recording, as found in its valid part.
struct ChannelSummary {
  std::uint16_t id = 0;
  std::string topic;
  std::string schema_name;      ///< empty: no schema
  std::string schema_encoding;  ///< "omgidl" in flatsight recordings
  std::string message_encoding; ///< "cdr" in flatsight recordings
  std::uint64_t messages = 0;
  std::uint64_t bytes = 0;      ///< message data bytes
  std::uint64_t first_publish_ns = 0;  ///< the samples' stamp_ns (publish time)
  std::uint64_t last_publish_ns = 0;
};

/// The frames of a recording (channel `flatsight/frames`).
struct FrameSummary {
  std::uint64_t frames = 0;
  std::uint64_t raw = 0;           ///< stored RAW (compression fell behind, or the source's own)
  std::uint64_t zlib = 0;          ///< stored as a zlib stream
  std::uint64_t raw_bytes = 0;     ///< decoded pixel bytes (height x step) of every frame
  std::uint64_t stored_bytes = 0;  ///< pixel bytes as stored
  std::uint64_t undecodable = 0;   ///< not a Frame sample, or pixels that do not give the image
  std::uint32_t width = 0, height = 0, bits_per_pixel = 0;  ///< of the first frame
  /// raw_bytes / stored_bytes; 0 without frames.
  double compression_ratio() const {
    return stored_bytes == 0 ? 0.0 : static_cast<double>(raw_bytes) / static_cast<double>(stored_bytes);
  }
};

/// A problem found inside a valid message (a frame that does not decode).
struct MessageProblem {
  std::uint64_t offset = 0;  ///< file offset of the Message record
  std::string what;          ///< "<file>: offset <n>: frame seq S: ..."
};

/// Everything info and check report.
struct RecordingSummary {
  std::string path;
  recording::McapStatus status;  ///< the reader's (first damage), or a re-read failure
  bool has_header = false;
  bool complete = false;         ///< ends with a valid Footer
  std::string profile, library;
  std::uint64_t file_bytes = 0;
  std::uint64_t messages = 0, chunks = 0;
  std::uint64_t start_log_ns = 0, end_log_ns = 0;  ///< receive times, CLOCK_REALTIME ns
  std::vector<ChannelSummary> channels;
  FrameSummary frames;
  double frame_rate_hz = 0.0;  ///< from the frames' stamps: (n - 1) / (last - first)
  std::vector<recording::McapMetadata> metadata;
  std::vector<std::string> strips;  ///< from flatsight.strip metadata and strip head events
  std::vector<MessageProblem> problems;  ///< the first kMaxProblems of them
  std::uint64_t problem_count = 0;
  static constexpr std::size_t kMaxProblems = 20;

  /// True when the file is whole and every frame decodes.
  bool ok() const { return status.ok() && problem_count == 0; }
  double duration_s() const {
    return end_log_ns > start_log_ns ? static_cast<double>(end_log_ns - start_log_ns) * 1e-9 : 0.0;
  }
};

/// Opens `path` with McapReader and reads every valid message. With `decode_frames`, each zlib
/// frame is inflated and checked against its declared size (what check does; info trusts the
/// sizes). Never throws; a damaged file gives what came before the damage, with `status`.
RecordingSummary summarize_recording(const std::string& path, bool decode_frames);

/// The summary as JSON (the schema of `flatsight recording info --json`, docs/recording.md).
nlohmann::json to_json(const RecordingSummary& s);

/// File offset of a message record from what McapReader::for_each_message gives (in a chunk:
/// the chunk's offset, its fixed fields for compression "" and the record's place in it).
std::uint64_t message_file_offset(const recording::McapMessageView& m);

}  // namespace flatsight::tools
