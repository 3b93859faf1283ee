#include "mcap_format.hpp"

#include <isa-l/crc.h>

#include <cstdio>

#include "flatsight/recording/mcap_status.hpp"

namespace flatsight::recording {

const char* to_string(McapError error) {
  switch (error) {
    case McapError::none: return "ok";
    case McapError::io: return "io";
    case McapError::empty: return "empty";
    case McapError::not_mcap: return "not_mcap";
    case McapError::unsupported_version: return "unsupported_version";
    case McapError::truncated: return "truncated";
    case McapError::malformed: return "malformed";
    case McapError::crc_mismatch: return "crc_mismatch";
    case McapError::unsupported: return "unsupported";
    case McapError::invalid_argument: return "invalid_argument";
  }
  return "unknown";
}

namespace mcap {

const char* op_name(std::uint8_t op) {
  switch (op) {
    case kHeader: return "Header";
    case kFooter: return "Footer";
    case kSchema: return "Schema";
    case kChannel: return "Channel";
    case kMessage: return "Message";
    case kChunk: return "Chunk";
    case kMessageIndex: return "MessageIndex";
    case kChunkIndex: return "ChunkIndex";
    case kAttachment: return "Attachment";
    case kAttachmentIndex: return "AttachmentIndex";
    case kStatistics: return "Statistics";
    case kMetadata: return "Metadata";
    case kMetadataIndex: return "MetadataIndex";
    case kSummaryOffset: return "SummaryOffset";
    case kDataEnd: return "DataEnd";
    default: return "unknown";
  }
}

std::uint32_t crc32_update(std::uint32_t crc, std::span<const std::uint8_t> bytes) {
  // The CRC32 of zlib's crc32() (the one the MCAP specification names), computed by ISA-L with
  // carry-less multiplication: about 24 GB/s here against zlib's 1.3, on every byte written and
  // read twice (chunk and data section). The unit tests check it against zlib's crc32_z.
  return ::crc32_gzip_refl(crc, bytes.data(), bytes.size());
}

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

std::string hex8(std::uint8_t v) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%02x", static_cast<unsigned>(v));
  return buf;
}

}  // namespace mcap
}  // namespace flatsight::recording
