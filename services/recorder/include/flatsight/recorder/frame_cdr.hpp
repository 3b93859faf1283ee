#pragma once
/// The CDR bytes of a `flatsight::idl::Frame` sample (idl/Frame.idl, @final, plain CDR with its
/// 4-byte encapsulation header), read and rewritten without the DDS type support: the recorder's
/// compression workers replace the pixels by their zlib stream and the encoding by ZLIB, and leave
/// every other byte as it was. The layout follows the order of the fields in Frame.idl; the test
/// service_recorder_frame_cdr checks it against Fast DDS's own serialisation.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace flatsight::recorder {

/// What the recorder needs of a serialised Frame.
struct FrameLayout {
  bool little_endian = true;
  std::uint64_t seq = 0;
  std::int64_t stamp_ns = 0;
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::uint32_t step = 0;
  std::uint32_t encoding = 0;            ///< 0 RAW, 1 ZLIB (FrameEncoding)
  std::size_t encoding_offset = 0;       ///< byte offset of the encoding field in the bytes
  std::size_t pixels_length_offset = 0;  ///< byte offset of the pixels' length (uint32)
  std::size_t pixels_offset = 0;         ///< first pixel byte
  std::size_t pixels_size = 0;           ///< number of pixel bytes
  std::uint32_t row_offset = 0;          ///< the frame's first sensor row (after the pixels)
};

inline constexpr std::uint32_t kFrameEncodingRaw = 0;
inline constexpr std::uint32_t kFrameEncodingZlib = 1;

/// Reads the layout of the serialised Frame `cdr`. False with the reason in *error when the bytes
/// are not a Frame in plain CDR (unknown encapsulation, too short, lengths beyond the end, bytes
/// after the pixels).
bool parse_frame_cdr(std::span<const std::uint8_t> cdr, FrameLayout& layout, std::string* error);

/// Builds into `out` the Frame of `cdr` (laid out as `layout`) with `pixels` in place of its pixels
/// and `encoding` in place of its encoding; every other field is copied (row_offset, after the
/// pixels, is written again at its aligned place after the new pixels).
void rewrite_frame_cdr(std::span<const std::uint8_t> cdr, const FrameLayout& layout,
                       std::span<const std::uint8_t> pixels, std::uint32_t encoding,
                       std::vector<std::uint8_t>& out);

}  // namespace flatsight::recorder
