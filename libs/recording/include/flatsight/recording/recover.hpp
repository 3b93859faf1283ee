#pragma once
/// recover(): rewrites a truncated or damaged MCAP file whole.

#include <cstdint>
#include <string>

#include "flatsight/recording/mcap_status.hpp"
#include "flatsight/recording/mcap_writer.hpp"

namespace flatsight::recording {

/// What recover() kept and where the input was damaged.
struct RecoverResult {
  /// Success when `out` was written whole; fails when `in` is not MCAP (or not even its Header
  /// is readable) or `out` cannot be written.
  McapStatus status;
  /// What McapReader found in `in`: success if it was whole, else the first damage (its offset
  /// is where the damage begins).
  McapStatus damage;
  std::uint64_t messages_kept = 0;
  std::uint64_t chunks_kept = 0;   ///< valid chunks of `in` whose messages were kept
  std::uint64_t schemas_kept = 0;
  std::uint64_t channels_kept = 0;
  std::uint64_t metadata_kept = 0;
};

/// Reads `in` up to its first damage (McapReader) and writes `out` anew with McapWriter and
/// `options`: a Header with the input's profile, every schema, channel and metadata record seen
/// before the damage, every message of every valid chunk and loose message before it (same
/// channel ids, sequences, times and bytes; chunks cut afresh by `options.chunk_size_bytes`),
/// and a fresh summary and Footer. `in` and `out` must be different files.
RecoverResult recover(const std::string& in, const std::string& out,
                      const McapWriterOptions& options = {});

}  // namespace flatsight::recording
