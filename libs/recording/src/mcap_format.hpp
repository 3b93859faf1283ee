#pragma once
// Internal: MCAP opcodes, little-endian encoding and decoding, CRC32. Written from the spec at
// https://mcap.dev/spec (major version 0).

#include <array>
#include <cstdint>
#include <cstring>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace flatsight::recording::mcap {

inline constexpr std::array<std::uint8_t, 8> kMagic = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
inline constexpr std::size_t kRecordPrefix = 9;  // opcode (1) + content length (8)

enum Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

const char* op_name(std::uint8_t op);

// CRC32 (zlib's, the one the spec names) continued from `crc` over `bytes`.
std::uint32_t crc32_update(std::uint32_t crc, std::span<const std::uint8_t> bytes);

// Appends little-endian fields to a byte vector.
class Encoder {
 public:
  explicit Encoder(std::vector<std::uint8_t>& out) : out_(out) {}
  void u8(std::uint8_t v) { out_.push_back(v); }
  void u16(std::uint16_t v) { le(v, 2); }
  void u32(std::uint32_t v) { le(v, 4); }
  void u64(std::uint64_t v) { le(v, 8); }
  void bytes(std::span<const std::uint8_t> b) { out_.insert(out_.end(), b.begin(), b.end()); }
  void str(std::string_view s) {
    u32(static_cast<std::uint32_t>(s.size()));
    out_.insert(out_.end(), s.begin(), s.end());
  }
  void string_map(const std::map<std::string, std::string>& m) {
    std::uint64_t n = 0;
    for (const auto& [k, v] : m) n += 8 + k.size() + v.size();
    u32(static_cast<std::uint32_t>(n));
    for (const auto& [k, v] : m) {
      str(k);
      str(v);
    }
  }
  // Starts a record: its opcode, then 8 bytes kept for its length, which end_record() writes once
  // the content is known.
  std::size_t begin_record(std::uint8_t op) {
    u8(op);
    const std::size_t at = out_.size();
    u64(0);
    return at;
  }
  void end_record(std::size_t at) {
    const std::uint64_t len = out_.size() - at - 8;
    for (int i = 0; i < 8; ++i) out_[at + i] = static_cast<std::uint8_t>(len >> (8 * i));
  }
  std::size_t size() const { return out_.size(); }

 private:
  void le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) out_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  std::vector<std::uint8_t>& out_;
};

// Reads little-endian fields from a span; every read is bounds-checked, and a failed read
// leaves ok() false (and returns zeros) so a caller checks once after a group of fields.
class Decoder {
 public:
  explicit Decoder(std::span<const std::uint8_t> in) : in_(in) {}
  bool ok() const { return ok_; }
  std::size_t pos() const { return pos_; }
  std::size_t remaining() const { return in_.size() - pos_; }
  std::uint8_t u8() { return static_cast<std::uint8_t>(le(1)); }
  std::uint16_t u16() { return static_cast<std::uint16_t>(le(2)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(le(4)); }
  std::uint64_t u64() { return le(8); }
  std::span<const std::uint8_t> take(std::uint64_t n) {
    if (!ok_ || n > remaining()) {
      ok_ = false;
      return {};
    }
    auto s = in_.subspan(pos_, static_cast<std::size_t>(n));
    pos_ += static_cast<std::size_t>(n);
    return s;
  }
  std::string str() {
    const auto b = take(u32());
    return std::string(b.begin(), b.end());
  }
  std::vector<std::uint8_t> bytes32() {
    const auto b = take(u32());
    return std::vector<std::uint8_t>(b.begin(), b.end());
  }
  std::map<std::string, std::string> string_map() {
    std::map<std::string, std::string> m;
    Decoder d(take(u32()));
    while (ok_ && d.ok() && d.remaining() > 0) {
      std::string k = d.str();
      std::string v = d.str();
      if (d.ok()) m[std::move(k)] = std::move(v);
    }
    if (!d.ok()) ok_ = false;
    return m;
  }

 private:
  std::uint64_t le(int n) {
    if (!ok_ || remaining() < static_cast<std::size_t>(n)) {
      ok_ = false;
      return 0;
    }
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(in_[pos_ + i]) << (8 * i);
    pos_ += static_cast<std::size_t>(n);
    return v;
  }
  std::span<const std::uint8_t> in_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

std::string hex32(std::uint32_t v);  // "0x0000abcd"
std::string hex8(std::uint8_t v);    // "0x0f"

}  // namespace flatsight::recording::mcap
