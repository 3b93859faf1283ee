#include "mapping.hpp"

#include <cstring>

#include <opencv2/core.hpp>

#include "flatsight/recording/frame_codec.hpp"

namespace flatsight::extraction {

namespace {
// Pixels at or above `white` in every 8th row. It runs on every frame ahead of the extraction:
// blocks of a fixed length, which the compiler vectorises at -O2 (a loop of unknown length it
// leaves scalar, about 80 us per 1280x1024 frame).
template <typename Pixel>
std::size_t count_saturated(const cv::Mat& image, unsigned white) {
  constexpr int kBlock = 64;
  const auto w = static_cast<Pixel>(white);
  std::size_t saturated = 0;
  for (int r = 0; r < image.rows; r += 8) {
    const Pixel* row = image.ptr<Pixel>(r);
    int c = 0;
    for (; c + kBlock <= image.cols; c += kBlock) {
      unsigned in_block = 0;
      for (int k = 0; k < kBlock; ++k) in_block += row[c + k] >= w ? 1u : 0u;
      saturated += in_block;
    }
    for (; c < image.cols; ++c) saturated += row[c] >= w ? 1u : 0u;
  }
  return saturated;
}
}  // namespace

const char* to_string(FrameDefect d) {
  switch (d) {
    case FrameDefect::kNone: return "ok";
    case FrameDefect::kWrongSize: return "wrong_size";
    case FrameDefect::kTruncated: return "truncated";
    case FrameDefect::kUnknownEncoding: return "unknown_encoding";
    case FrameDefect::kBadFormat: return "bad_format";
    case FrameDefect::kSaturated: return "saturated";
  }
  return "?";
}

FrameDefect decode_frame(const idl::Frame& frame, int expected_width, int expected_height,
                         std::vector<std::uint8_t>& storage, cv::Mat& image) {
  // A region of interest (rows row_offset .. row_offset + height of the sensor) must lie inside
  // the calibrated sensor; a full frame has row_offset 0 and the sensor's height.
  const std::uint64_t rows_end = static_cast<std::uint64_t>(frame.row_offset()) + frame.height();
  if (static_cast<int>(frame.width()) != expected_width || frame.height() == 0 ||
      rows_end > static_cast<std::uint64_t>(expected_height)) {
    return FrameDefect::kWrongSize;
  }
  const bool roi = static_cast<int>(frame.height()) != expected_height;
  int type = 0;
  std::size_t bytes_per_pixel = 0;
  switch (frame.pixel_format()) {
    case idl::PixelFormat::MONO8: type = CV_8UC1; bytes_per_pixel = 1; break;
    case idl::PixelFormat::MONO16: type = CV_16UC1; bytes_per_pixel = 2; break;
    default: return FrameDefect::kBadFormat;
  }
  const std::size_t step = frame.step();
  if (step < frame.width() * bytes_per_pixel || frame.bits_per_pixel() == 0 ||
      frame.bits_per_pixel() > 8 * bytes_per_pixel) {
    return FrameDefect::kBadFormat;
  }
  // A row step beyond what a frame may hold is refused before anything is sized by it: a zlib
  // frame from a faulty (or hostile) publisher declaring a 3 GB step must not make the service
  // allocate step x height bytes.
  if (step > idl::FRAME_MAX_BYTES || step * frame.height() > idl::FRAME_MAX_BYTES) {
    return FrameDefect::kBadFormat;
  }
  const std::size_t needed = step * frame.height();
  const std::uint8_t* data = nullptr;
  switch (frame.encoding()) {
    case idl::FrameEncoding::RAW:
      if (frame.pixels().size() != needed) return FrameDefect::kTruncated;
      data = frame.pixels().data();
      break;
    case idl::FrameEncoding::ZLIB:
      // The recordings' decoder (libs/recording), as playback and the off-line tools use it.
      if (!recording::decode_zlib(frame.pixels(), needed, storage)) return FrameDefect::kTruncated;
      data = storage.data();
      break;
    default:
      return FrameDefect::kUnknownEncoding;
  }
  cv::Mat sent;  // the rows the frame carries
  if (roi) {
    // Placed at its row_offset into a full-height image, the rest zero, so that rows map to the
    // calibration exactly as in a full frame. A zlib frame was inflated into `storage` already:
    // its rows move down in place (memmove) before the rows around them are cleared.
    const std::size_t full = step * static_cast<std::size_t>(expected_height);
    const std::size_t at = step * frame.row_offset();
    const bool inflated = data == storage.data();
    storage.resize(full);
    if (inflated) {
      std::memmove(storage.data() + at, storage.data(), needed);
    } else {
      std::memcpy(storage.data() + at, data, needed);
    }
    std::memset(storage.data(), 0, at);
    std::memset(storage.data() + at + needed, 0, full - at - needed);
    image = cv::Mat(expected_height, static_cast<int>(frame.width()), type, storage.data(), step);
    sent = image.rowRange(static_cast<int>(frame.row_offset()),
                          static_cast<int>(frame.row_offset() + frame.height()));
  } else {
    image = cv::Mat(static_cast<int>(frame.height()), static_cast<int>(frame.width()), type,
                    const_cast<std::uint8_t*>(data), step);
    sent = image;
  }
  // A frame blinded by light (steam lit by the sun, a flash) cannot hold a stripe. Every 8th row
  // (of the rows sent) is enough to tell, and keeps the check far below the extraction's cost.
  const unsigned white = (1u << frame.bits_per_pixel()) - 1u;
  const std::size_t seen =
      static_cast<std::size_t>((sent.rows + 7) / 8) * static_cast<std::size_t>(sent.cols);
  const std::size_t saturated = type == CV_8UC1 ? count_saturated<std::uint8_t>(sent, white)
                                                : count_saturated<std::uint16_t>(sent, white);
  if (static_cast<double>(saturated) > kMaxSaturatedFraction * static_cast<double>(seen)) {
    return FrameDefect::kSaturated;
  }
  return FrameDefect::kNone;
}

void to_idl(const pipeline::StripProfileData& in, idl::StripProfile& out) {
  out.frame_seq(in.frame_seq);
  out.stamp_ns(in.stamp_ns);
  out.x_mm(in.x_mm);
  out.z_mm(in.z_mm);
  out.valid(in.valid);
  out.strip_present(in.strip_present);
  out.left_edge_mm(in.left_edge_mm);
  out.right_edge_mm(in.right_edge_mm);
  out.quality(in.quality);
  out.columns_found(in.columns_found);
  out.gaps_filled(in.gaps_filled);
  out.splines_removed(in.splines_removed);
  out.residual_px(in.residual_px);
  out.processing_us(in.processing_us);
}

}  // namespace flatsight::extraction
