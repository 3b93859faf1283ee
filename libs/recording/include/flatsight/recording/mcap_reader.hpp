#pragma once
/// McapReader: opens an MCAP file, validates all of it, and reads its schemas, channels,
/// metadata and messages (in file order). Reads chunks with compression "" only.
///
/// open() reads the whole file once, sequentially, and checks: the magic at both ends and the
/// major version (0); that every record's length lies within the file and its fields within the
/// record; that the Header comes first; that every message's channel and every channel's schema
/// was defined before it, and every id defined again is defined identically (a Schema with the
/// reserved id 0 is ignored, as the spec asks); every Chunk's CRC32 (when nonzero) and size; the data section CRC in
/// DataEnd (when nonzero); the summary CRC in the Footer (when nonzero); the Footer's offsets;
/// and that the Statistics (if any) agree with the messages and chunks found.
///
/// On damage, open() returns the first problem found, and the reader keeps what came before it:
/// every schema, channel and metadata record and every message of every complete, valid chunk
/// (and loose message) before the damage. A file cut short (a writer that crashed) thus reads up
/// to its last complete chunk, with McapError::truncated. Nothing throws out of this class.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "flatsight/recording/mcap_status.hpp"

namespace flatsight::recording {

/// A Schema record.
struct McapSchema {
  std::uint16_t id = 0;
  std::string name;
  std::string encoding;
  std::vector<std::uint8_t> data;
};

/// A Channel record.
struct McapChannel {
  std::uint16_t id = 0;
  std::uint16_t schema_id = 0;  ///< 0: no schema
  std::string topic;
  std::string message_encoding;
  std::map<std::string, std::string> metadata;
};

/// A Metadata record.
struct McapMetadata {
  std::string name;
  std::map<std::string, std::string> entries;
};

/// One message as read; `data` is valid only during the callback.
struct McapMessageView {
  std::uint16_t channel_id = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time_ns = 0;
  std::uint64_t publish_time_ns = 0;
  std::span<const std::uint8_t> data;
  std::uint64_t record_offset = 0;  ///< loose: in the file; in a chunk: in its records
  std::uint64_t chunk_offset = 0;   ///< file offset of the Chunk record; 0 for a loose message
};

/// A valid chunk found in the data section.
struct McapChunkInfo {
  std::uint64_t offset = 0;          ///< of the Chunk record (opcode)
  std::uint64_t length = 0;          ///< of the whole record, opcode and length included
  std::uint64_t message_count = 0;
  std::uint64_t message_start_time_ns = 0;
  std::uint64_t message_end_time_ns = 0;
};

/// Counts over the valid part of the file, computed by the reader (not taken from Statistics).
struct McapCounts {
  std::uint64_t message_count = 0;
  std::uint64_t chunk_count = 0;
  std::uint64_t message_start_time_ns = 0;  ///< smallest log time; 0 without messages
  std::uint64_t message_end_time_ns = 0;    ///< largest log time; 0 without messages
  std::map<std::uint16_t, std::uint64_t> channel_message_counts;
};

/// The Statistics record of the summary, as stored.
struct McapStatistics {
  std::uint64_t message_count = 0;
  std::uint16_t schema_count = 0;
  std::uint32_t channel_count = 0;
  std::uint32_t attachment_count = 0;
  std::uint32_t metadata_count = 0;
  std::uint32_t chunk_count = 0;
  std::uint64_t message_start_time_ns = 0;
  std::uint64_t message_end_time_ns = 0;
  std::map<std::uint16_t, std::uint64_t> channel_message_counts;
};

/// Reads and validates one MCAP file. See the file comment.
class McapReader {
 public:
  McapReader();
  ~McapReader();
  McapReader(const McapReader&) = delete;
  McapReader& operator=(const McapReader&) = delete;

  /// Opens and validates `path`. Success: the whole file is valid. Otherwise the first problem,
  /// and the reader still serves everything valid before it.
  McapStatus open(const std::string& path);
  /// The status open() returned.
  const McapStatus& status() const;

  /// True once the Header was read (the file is MCAP and readable at least that far).
  bool has_header() const;
  const std::string& profile() const;
  const std::string& library() const;
  /// True when the file ends with a valid Footer (it was closed properly).
  bool complete() const;

  const std::map<std::uint16_t, McapSchema>& schemas() const;
  const std::map<std::uint16_t, McapChannel>& channels() const;
  const std::vector<McapMetadata>& metadata() const;
  const std::vector<McapChunkInfo>& chunks() const;
  const McapCounts& counts() const;
  /// The summary's Statistics record, if the file has one.
  const std::optional<McapStatistics>& statistics() const;

  /// Calls `on_message` for every valid message, in file order, reading the file again chunk by
  /// chunk (memory: one chunk). Returns an I/O or CRC error if the file changed since open().
  McapStatus for_each_message(const std::function<void(const McapMessageView&)>& on_message) const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace flatsight::recording
