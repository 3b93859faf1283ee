#include "flatsight/recording/frame_codec.hpp"

#include <isa-l/igzip_lib.h>

#include <algorithm>
#include <array>
#include <limits>
#include <memory>

namespace flatsight::recording {

std::size_t zlib_bound(std::size_t raw_size) {
  // Stored blocks cost 5 bytes per 64 KiB; the header and trailer 6: this bound always suffices.
  return raw_size + raw_size / 8 + 1024;
}

std::size_t encode_zlib(std::span<const std::uint8_t> raw, std::span<std::uint8_t> out, int level) {
  static constexpr std::array<std::uint32_t, 4> kLevelBufferSizes = {
      ISAL_DEF_LVL0_DEFAULT, ISAL_DEF_LVL1_DEFAULT, ISAL_DEF_LVL2_DEFAULT, ISAL_DEF_LVL3_DEFAULT};
  if (level < 0 || level > 3 || raw.size() > std::numeric_limits<std::uint32_t>::max() / 2 ||
      out.size() < zlib_bound(raw.size())) {
    return 0;
  }
  thread_local std::vector<std::uint8_t> level_buffer;
  level_buffer.resize(kLevelBufferSizes[static_cast<std::size_t>(level)]);
  isal_zstream z;
  isal_deflate_stateless_init(&z);
  z.level = static_cast<std::uint32_t>(level);
  z.level_buf = level_buffer.data();
  z.level_buf_size = static_cast<std::uint32_t>(level_buffer.size());
  z.gzip_flag = IGZIP_ZLIB;
  z.end_of_stream = 1;
  z.flush = NO_FLUSH;
  z.next_in = const_cast<std::uint8_t*>(raw.data());
  z.avail_in = static_cast<std::uint32_t>(raw.size());
  z.next_out = out.data();
  z.avail_out = static_cast<std::uint32_t>(std::min<std::size_t>(out.size(), std::numeric_limits<std::uint32_t>::max()));
  if (isal_deflate_stateless(&z) != COMP_OK) return 0;
  return z.total_out;
}

bool encode_zlib(std::span<const std::uint8_t> raw, std::vector<std::uint8_t>& out, int level) {
  out.clear();
  if (level < 0 || level > 3 || raw.size() > std::numeric_limits<std::uint32_t>::max() / 2) return false;
  out.resize(zlib_bound(raw.size()));
  const std::size_t n = encode_zlib(raw, std::span<std::uint8_t>(out), level);
  if (n == 0) {
    out.clear();
    return false;
  }
  out.resize(n);
  return true;
}

bool decode_zlib(std::span<const std::uint8_t> encoded, std::size_t expected_size,
                 std::vector<std::uint8_t>& out, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error != nullptr) *error = why;
    return false;
  };
  if (encoded.size() > 0xFFFFFFF0u || expected_size >= 0xFFFFFFF0u) {
    return fail("zlib stream or frame too large");
  }
  // ISA-L's inflate: the same streams as zlib's (RFC 1950, adler32 checked), in about half the
  // time (docs/recording.md, "Speed at rate max"). Its state is large: one per thread.
  thread_local std::unique_ptr<inflate_state> state = std::make_unique<inflate_state>();
  inflate_state& z = *state;
  isal_inflate_init(&z);
  z.crc_flag = ISAL_ZLIB;
  z.next_in = const_cast<std::uint8_t*>(encoded.data());
  z.avail_in = static_cast<std::uint32_t>(encoded.size());
  // One byte more than expected: a stream that gives more is then told apart from one that fits.
  // (It also gives inflate somewhere to write when an empty frame is expected.)
  out.resize(expected_size + 1);
  z.next_out = out.data();
  z.avail_out = static_cast<std::uint32_t>(out.size());
  const int rc = isal_inflate(&z);
  const std::size_t produced = z.total_out;
  const bool finished = z.block_state == ISAL_BLOCK_FINISH;
  // Input bytes not used: those never read, and whole bytes ISA-L read ahead into its bit buffer.
  const std::uint64_t left =
      z.avail_in + (z.read_in_length > 0 ? static_cast<std::uint32_t>(z.read_in_length) / 8u : 0u);
  out.resize(expected_size);
  if (rc == ISAL_DECOMP_OK && finished && produced == expected_size && left == 0) return true;
  if (rc == ISAL_INCORRECT_CHECKSUM) return fail("zlib stream damaged: adler32 check failed");
  if (rc < 0) return fail("zlib stream damaged (inflate error " + std::to_string(rc) + ")");
  if (produced > expected_size) {
    return fail("zlib stream gives more than the expected " + std::to_string(expected_size) +
                " bytes");
  }
  if (!finished) return fail("zlib stream ends early (truncated)");
  if (left != 0) return fail("bytes after the end of the zlib stream");
  return fail("zlib stream gives " + std::to_string(produced) + " bytes, expected " +
              std::to_string(expected_size));
}

}  // namespace flatsight::recording
