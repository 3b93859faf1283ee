// libFuzzer target: a frame as it arrives from the network, decoded as the services decode it.
// The bytes are a Frame sample's CDR (what any DDS peer may publish on flatsight/frames):
// deserialised with Fast DDS's type support and decoded by the extraction service's decode_frame
// (RAW or zlib pixels, sizes, formats, saturation), and read by the recorder's own CDR parser,
// whose rewrite must give back the same bytes (but the padding) when nothing changes.
// Promises checked: nothing crashes, throws or reads out of bounds (ASan/UBSan); a decoded image
// has the frame's declared size; parse + rewrite is the identity up to the padding.
#include <algorithm>
#include <cstdint>
#include <utility>
#include <cstdlib>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include <flatsight/idl/FramePubSubTypes.h>

#include "flatsight/dds/cdr.hpp"
#include "flatsight/recorder/frame_cdr.hpp"
#include "mapping.hpp"  // services/extraction/src

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> bytes(data, size);
  try {
    flatsight::recorder::FrameLayout layout;
    std::string why;
    if (flatsight::recorder::parse_frame_cdr(bytes, layout, &why)) {
      if (layout.pixels_offset + layout.pixels_size > size) std::abort();
      std::vector<std::uint8_t> out;
      flatsight::recorder::rewrite_frame_cdr(bytes, layout, bytes.subspan(layout.pixels_offset, layout.pixels_size),
                                             layout.encoding, out);
      // Every byte up to the pixels' end is copied; row_offset follows at its aligned place (the
      // padding before it written as zeros, up to 3 bytes of padding after it not copied).
      const std::size_t end = layout.pixels_offset + layout.pixels_size;
      if (out.size() < end + 4 || out.size() > end + 7 || out.size() > size || size - out.size() > 3 ||
          !std::equal(out.begin(), out.begin() + static_cast<long>(end), data)) {
        std::abort();
      }
      flatsight::recorder::FrameLayout again;
      if (!flatsight::recorder::parse_frame_cdr(out, again, &why) || again.row_offset != layout.row_offset) std::abort();
    } else if (why.empty()) {
      std::abort();
    }
    flatsight::idl::Frame frame;
    if (!flatsight::dds::from_cdr<flatsight::idl::FramePubSubType>(bytes, frame)) return 0;
    std::vector<std::uint8_t> storage;
    cv::Mat image;
    // The service expects its calibration's size; the fuzzer's frames are small ones of that size.
    for (const auto& [w, h] : {std::pair{16, 8}, std::pair{static_cast<int>(frame.width()), static_cast<int>(frame.height())}}) {
      if (w <= 0 || h <= 0 || w > 4096 || h > 4096) continue;
      const auto defect = flatsight::extraction::decode_frame(frame, w, h, storage, image);
      if (defect == flatsight::extraction::FrameDefect::kNone || defect == flatsight::extraction::FrameDefect::kSaturated) {
        if (image.cols != w || image.rows != h) std::abort();
      }
    }
  } catch (...) {
    std::abort();
  }
  return 0;
}
