#pragma once
/// Status of an MCAP file operation: what went wrong, where, in one line.

#include <cstdint>
#include <string>

namespace flatsight::recording {

/// What kind of failure a Status reports.
enum class McapError {
  none,                 ///< success
  io,                   ///< the file could not be opened, read, written or synced
  empty,                ///< the file has no bytes at all
  not_mcap,             ///< the file does not start with the MCAP magic
  unsupported_version,  ///< MCAP magic with a major version other than 0
  truncated,            ///< the file ends before its Footer (e.g. the writer crashed)
  malformed,            ///< a record is inconsistent (bad length, unknown channel, wrong order ...)
  crc_mismatch,         ///< a stored CRC32 differs from the one computed over the bytes
  unsupported,          ///< valid MCAP this library does not read (compressed chunks)
  invalid_argument,     ///< a caller error (unknown channel id, writer not open ...)
};

/// Result of an operation. `message` is one line: "<file>: offset <n>: <what>" for file errors.
struct McapStatus {
  McapError error = McapError::none;
  std::uint64_t offset = 0;  ///< byte offset in the file where the problem was found
  std::string message;       ///< empty on success
  bool ok() const { return error == McapError::none; }
};

/// Name of an error kind ("truncated", "crc_mismatch" ...), for logs and JSON.
const char* to_string(McapError error);

}  // namespace flatsight::recording
