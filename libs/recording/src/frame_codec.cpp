#include "flatsight/recording/frame_codec.hpp"

#include <isa-l/igzip_lib.h>
#include <zlib.h>

#include <array>
#include <limits>

namespace flatsight::recording {

bool encode_zlib(std::span<const std::uint8_t> raw, std::vector<std::uint8_t>& out, int level) {
  static constexpr std::array<std::uint32_t, 4> kLevelBufferSizes = {
      ISAL_DEF_LVL0_DEFAULT, ISAL_DEF_LVL1_DEFAULT, ISAL_DEF_LVL2_DEFAULT, ISAL_DEF_LVL3_DEFAULT};
  out.clear();
  if (level < 0 || level > 3 || raw.size() > std::numeric_limits<std::uint32_t>::max() / 2) {
    return false;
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
  // Stored blocks cost 5 bytes per 64 KiB; the header and trailer 6: this bound always suffices.
  out.resize(raw.size() + raw.size() / 8 + 1024);
  z.next_in = const_cast<std::uint8_t*>(raw.data());
  z.avail_in = static_cast<std::uint32_t>(raw.size());
  z.next_out = out.data();
  z.avail_out = static_cast<std::uint32_t>(out.size());
  if (isal_deflate_stateless(&z) != COMP_OK) {
    out.clear();
    return false;
  }
  out.resize(z.total_out);
  return true;
}

bool decode_zlib(std::span<const std::uint8_t> encoded, std::size_t expected_size,
                 std::vector<std::uint8_t>& out, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error != nullptr) *error = why;
    return false;
  };
  if (encoded.size() > std::numeric_limits<uInt>::max() ||
      expected_size >= std::numeric_limits<uInt>::max()) {
    return fail("zlib stream or frame too large");
  }
  z_stream z{};
  if (inflateInit(&z) != Z_OK) return fail("zlib inflateInit failed");
  z.next_in = const_cast<Bytef*>(encoded.data());
  z.avail_in = static_cast<uInt>(encoded.size());
  // One byte more than expected: a stream that gives more is then told apart from one that fits.
  // (It also gives inflate somewhere to write when an empty frame is expected.)
  out.resize(expected_size + 1);
  z.next_out = out.data();
  z.avail_out = static_cast<uInt>(out.size());
  const int rc = inflate(&z, Z_FINISH);
  const std::size_t produced = z.total_out;
  const bool trailing = z.avail_in != 0;
  const char* msg = z.msg;
  inflateEnd(&z);
  out.resize(expected_size);
  if (rc == Z_STREAM_END && produced == expected_size && !trailing) return true;
  if (rc == Z_STREAM_END && trailing) return fail("bytes after the end of the zlib stream");
  if (rc == Z_STREAM_END && produced < expected_size) {
    return fail("zlib stream gives " + std::to_string(produced) + " bytes, expected " +
                std::to_string(expected_size));
  }
  if (produced > expected_size) {
    return fail("zlib stream gives more than the expected " + std::to_string(expected_size) +
                " bytes");
  }
  if (rc == Z_BUF_ERROR) return fail("zlib stream ends early (truncated)");
  return fail(std::string("zlib stream damaged: ") + (msg != nullptr ? msg : "inflate error"));
}

}  // namespace flatsight::recording
