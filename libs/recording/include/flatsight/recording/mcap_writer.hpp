#pragma once
/// McapWriter: writes an MCAP file (https://mcap.dev/spec, major version 0) record by record.
///
/// Layout of what it writes:
///   magic, Header(profile, library),
///   data section: Schema and Channel records as they are added, Metadata records as they are
///   added, and Chunks (compression "", CRC32 of the uncompressed records) of Message records,
///   each Chunk followed by one MessageIndex record per channel in it (by channel id);
///   DataEnd(CRC32 of every byte from the start of the file up to DataEnd);
///   summary section: Schema, Channel, Statistics, ChunkIndex and MetadataIndex groups, then
///   one SummaryOffset per group; Footer(summary CRC32) and the closing magic.
///
/// Crash safety: a chunk reaches the file only when it is complete (buffered in memory until it
/// reaches `chunk_size_bytes` or the file is closed). If the process or the machine dies before
/// close(), the file has no DataEnd, summary or Footer, and everything after the last complete
/// chunk is lost: the messages of the chunk being filled (up to `chunk_size_bytes`), and with
/// FsyncPolicy::none also whatever the operating system had not yet written out (after a power
/// loss, possibly several chunks). With FsyncPolicy::every_chunk each chunk and its message
/// indexes are on disk when write() returns from the call that completed the chunk. The file
/// remains readable up to its last complete chunk (McapReader reports it as truncated) and
/// recover() rewrites it whole.
///
/// Not thread-safe: one writer per thread. File errors (write, fsync) are sticky: after the first
/// one every call returns it, and the file is left as it is (readable as a truncated file). Caller
/// errors (unknown channel, id already used) are returned and change nothing.

#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "flatsight/recording/mcap_status.hpp"

namespace flatsight::recording {

/// When the writer asks the operating system to put the file's bytes on disk (fsync).
enum class FsyncPolicy {
  none,         ///< never (the page cache decides); fastest
  every_chunk,  ///< after every chunk and its message indexes, and at close()
};

/// Options of McapWriter.
struct McapWriterOptions {
  std::string profile = "flatsight";  ///< Header profile
  std::string library;                ///< Header library; empty: "flatsight <version>"
  /// A chunk is written once its uncompressed records reach this size (bytes). A message larger
  /// than this makes a chunk of its own. Bigger chunks: fewer records, more lost in a crash.
  std::uint64_t chunk_size_bytes = 4u << 20;
  /// false: messages are written loose in the data section, without Chunks, MessageIndex or
  /// ChunkIndex records (every message reaches the file at once; indexed readers cannot seek).
  bool use_chunks = true;
  FsyncPolicy fsync = FsyncPolicy::none;
  /// Behind the writer, ask the kernel to start writing the file's pages out and to drop those
  /// written more than 16 MiB ago from the page cache (sync_file_range, posix_fadvise DONTNEED):
  /// a recording is not read back soon, and a page cache filling with it made each write() here
  /// two to five times as costly in CPU. Nothing is lost by it: what a crash loses is as above.
  bool drop_behind = true;
  /// Write the file with direct I/O (O_DIRECT) where the file system allows it (else through the
  /// page cache, as without it). It saves the copy into the page cache (writing 1.3 MB messages
  /// here: 0.26 ms of CPU each against 0.33 with drop_behind), but every chunk's write then waits
  /// for the disk: a writer at 400 frames/s of RAW 1280 x 1024 frames fell behind and its queue
  /// overflowed in 2 of 3 runs with it, in none of 4 without. Off by default. The file holds the
  /// same bytes after every call either way (the last partial 4 KiB block is written through the
  /// page cache), so what a crash loses is as above; drop_behind does nothing while it is on.
  bool direct_io = false;

  /// True when the options can be used; otherwise *error says which one is wrong.
  bool validate(std::string* error) const;
};

/// Writes one MCAP file. See the file comment for the layout and what a crash loses.
class McapWriter {
 public:
  McapWriter();
  ~McapWriter();  ///< closes the file if still open (errors are then lost: call close())
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// Creates (truncates) `path` and writes the magic and the Header.
  McapStatus open(const std::string& path, const McapWriterOptions& options = {});

  /// Adds a schema (e.g. name "flatsight::idl::Frame", encoding "omgidl", data the IDL text).
  /// Returns its id (1, 2, ...), or 0 on failure (see status()).
  std::uint16_t add_schema(std::string_view name, std::string_view encoding,
                           std::span<const std::uint8_t> data);

  /// Adds a channel on `schema_id` (0: no schema) with its topic and message encoding (e.g.
  /// "cdr"). Returns its id (1, 2, ...), or 0 on failure: unknown schema, or 65535 channels.
  std::uint16_t add_channel(std::uint16_t schema_id, std::string_view topic,
                            std::string_view message_encoding,
                            const std::map<std::string, std::string>& metadata = {});

  /// As add_schema and add_channel, with the id chosen by the caller (to copy a file with its
  /// ids, as recover() does). Fails on id 0 for a schema, or an id already used.
  McapStatus add_schema_with_id(std::uint16_t id, std::string_view name, std::string_view encoding,
                                std::span<const std::uint8_t> data);
  McapStatus add_channel_with_id(std::uint16_t id, std::uint16_t schema_id, std::string_view topic,
                                 std::string_view message_encoding,
                                 const std::map<std::string, std::string>& metadata = {});

  /// Writes one message on `channel_id`. Times are nanoseconds (log time: when recorded;
  /// publish time: when sent). The bytes are copied; a chunk may be written to the file.
  McapStatus write(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time_ns,
                   std::uint64_t publish_time_ns, std::span<const std::uint8_t> data);

  /// Writes a Metadata record (name and string pairs) into the data section at once.
  McapStatus add_metadata(std::string_view name, const std::map<std::string, std::string>& entries);

  /// Writes the open chunk, DataEnd, the summary, the Footer and the magic, and closes the file.
  /// Closing a writer that is not open returns success.
  McapStatus close();

  /// The first error met, or success.
  const McapStatus& status() const;
  /// Bytes written to the file so far (the open chunk not included).
  std::uint64_t bytes_written() const;
  bool is_open() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace flatsight::recording
