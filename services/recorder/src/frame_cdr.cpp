#include "flatsight/recorder/frame_cdr.hpp"

#include <cstring>

namespace flatsight::recorder {

namespace {

constexpr std::size_t kHeader = 4;  // encapsulation: 2 bytes kind, 2 bytes options

/// Reads CDR primitives; offsets align relative to the end of the encapsulation header.
struct Cursor {
  std::span<const std::uint8_t> bytes;
  bool little;
  std::size_t at = kHeader;
  bool ok = true;

  void align(std::size_t n) {
    const std::size_t rel = at - kHeader;
    at += (n - rel % n) % n;
  }
  bool have(std::size_t n) {
    if (!ok || at > bytes.size() || bytes.size() - at < n) ok = false;
    return ok;
  }
  std::uint64_t read(std::size_t n) {
    align(n);
    if (!have(n)) return 0;
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint64_t b = bytes[at + i];
      v |= little ? b << (8 * i) : b << (8 * (n - 1 - i));
    }
    at += n;
    return v;
  }
};

void put_u32(std::uint8_t* p, std::uint32_t v, bool little) {
  for (int i = 0; i < 4; ++i) {
    p[i] = static_cast<std::uint8_t>(little ? v >> (8 * i) : v >> (8 * (3 - i)));
  }
}

}  // namespace

bool parse_frame_cdr(std::span<const std::uint8_t> cdr, FrameLayout& layout, std::string* error) {
  auto fail = [error](const std::string& why) {
    if (error != nullptr) *error = why;
    return false;
  };
  if (cdr.size() < kHeader) return fail("a Frame sample shorter than its CDR header");
  // Plain CDR: 0x0000 big endian, 0x0001 little endian (PL_CDR and XCDR2 kinds are not a @final Frame).
  if (cdr[0] != 0 || cdr[1] > 1) {
    return fail("a Frame sample with CDR encapsulation " + std::to_string(cdr[0] << 8 | cdr[1]) +
                " (expected plain CDR, 0 or 1)");
  }
  Cursor c{cdr, cdr[1] == 1};
  layout = {};
  layout.little_endian = c.little;
  layout.seq = c.read(8);
  layout.stamp_ns = static_cast<std::int64_t>(c.read(8));
  layout.width = static_cast<std::uint32_t>(c.read(4));
  layout.height = static_cast<std::uint32_t>(c.read(4));
  layout.step = static_cast<std::uint32_t>(c.read(4));
  c.read(2);  // bits_per_pixel
  c.read(4);  // pixel_format
  c.align(4);
  layout.encoding_offset = c.at;
  layout.encoding = static_cast<std::uint32_t>(c.read(4));
  c.read(8);  // exposure_us
  c.read(8);  // rate_hz
  const auto source_length = c.read(4);
  if (!c.have(source_length)) return fail("a Frame sample whose source string runs past its end");
  c.at += source_length;
  c.align(4);
  layout.pixels_length_offset = c.at;
  const auto pixels = c.read(4);
  if (!c.ok) return fail("a Frame sample cut short before its pixels");
  if (!c.have(pixels)) return fail("a Frame sample whose pixels run past its end");
  layout.pixels_offset = c.at;
  layout.pixels_size = pixels;
  c.at += pixels;
  layout.row_offset = static_cast<std::uint32_t>(c.read(4));
  if (!c.ok) return fail("a Frame sample cut short after its pixels (no row_offset)");
  // Fast DDS may pad a payload to a multiple of 4; anything more is not a Frame.
  if (cdr.size() - c.at > 3) {
    return fail("a Frame sample with " + std::to_string(cdr.size() - c.at) +
                " bytes after its row_offset");
  }
  return true;
}

void rewrite_frame_cdr(std::span<const std::uint8_t> cdr, const FrameLayout& layout,
                       std::span<const std::uint8_t> pixels, std::uint32_t encoding,
                       std::vector<std::uint8_t>& out) {
  // The fields after the pixels (row_offset) align relative to the header: 4 bytes.
  const std::size_t end_pixels = layout.pixels_offset + pixels.size();
  const std::size_t row_offset_at = kHeader + ((end_pixels - kHeader + 3) / 4) * 4;
  out.resize(row_offset_at + 4);
  std::memset(out.data() + end_pixels, 0, row_offset_at - end_pixels);
  std::memcpy(out.data(), cdr.data(), layout.pixels_length_offset);
  put_u32(out.data() + layout.encoding_offset, encoding, layout.little_endian);
  put_u32(out.data() + layout.pixels_length_offset, static_cast<std::uint32_t>(pixels.size()),
          layout.little_endian);
  if (!pixels.empty()) std::memcpy(out.data() + layout.pixels_offset, pixels.data(), pixels.size());
  put_u32(out.data() + row_offset_at, layout.row_offset, layout.little_endian);
}

}  // namespace flatsight::recorder
