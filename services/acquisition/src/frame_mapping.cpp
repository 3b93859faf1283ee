#include "flatsight/acquisition/frame_mapping.hpp"

#include <cstring>
#include <cstdio>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#ifdef FLATSIGHT_HAVE_ARAVIS
#include <arv.h>
#endif

#include "flatsight/recording/frame_codec.hpp"

namespace flatsight::acquisition {

namespace {

void set_error(std::string* error, const std::string& text) {
  if (error != nullptr) *error = text;
}

/// Copies `height` rows of `row_bytes` from `data` (rows `src_step` apart) into the frame.
bool copy_rows(const std::uint8_t* data, std::size_t src_step, int width, int height,
               int bytes_per_pixel, idl::Frame& frame, std::string* error) {
  const std::size_t row_bytes = static_cast<std::size_t>(width) * bytes_per_pixel;
  const std::size_t total = row_bytes * static_cast<std::size_t>(height);
  if (total > idl::FRAME_MAX_BYTES) {
    set_error(error, "image of " + std::to_string(total) + " bytes is larger than FRAME_MAX_BYTES");
    return false;
  }
  frame.width(static_cast<std::uint32_t>(width));
  frame.height(static_cast<std::uint32_t>(height));
  frame.step(static_cast<std::uint32_t>(row_bytes));
  frame.encoding(idl::FrameEncoding::RAW);
  frame.row_offset(0);  // a full frame
  auto& pixels = frame.pixels();
  pixels.resize(total);
  if (src_step == row_bytes) {
    std::memcpy(pixels.data(), data, total);
  } else {
    for (int r = 0; r < height; ++r) {
      std::memcpy(pixels.data() + r * row_bytes, data + r * src_step, row_bytes);
    }
  }
  return true;
}

/// Every field of `from` but its pixels, into `to` (a frame re-encoded or cut keeps them all).
void copy_all_but_pixels(const idl::Frame& from, idl::Frame& to) {
  to.seq(from.seq());
  to.stamp_ns(from.stamp_ns());
  to.width(from.width());
  to.height(from.height());
  to.step(from.step());
  to.bits_per_pixel(from.bits_per_pixel());
  to.pixel_format(from.pixel_format());
  to.encoding(from.encoding());
  to.exposure_us(from.exposure_us());
  to.rate_hz(from.rate_hz());
  to.source(from.source());
  to.row_offset(from.row_offset());
}

}  // namespace

bool mat_to_frame(const cv::Mat& image, int bits_per_pixel, idl::Frame& frame, std::string* error) {
  if (image.empty() || image.dims != 2) {
    set_error(error, "empty image");
    return false;
  }
  try {
    const cv::Mat* mono = &image;
    cv::Mat grey;
    if (image.type() == CV_8UC3 || image.type() == CV_8UC4) {
      cv::cvtColor(image, grey, image.type() == CV_8UC3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
      mono = &grey;
      bits_per_pixel = 8;
    }
    if (mono->type() == CV_8UC1) {
      frame.pixel_format(idl::PixelFormat::MONO8);
      frame.bits_per_pixel(8);
      return copy_rows(mono->ptr<std::uint8_t>(0), mono->step[0], mono->cols, mono->rows, 1, frame,
                       error);
    }
    if (mono->type() == CV_16UC1) {
      if (bits_per_pixel != 10 && bits_per_pixel != 12 && bits_per_pixel != 16) {
        set_error(error, "a 16-bit image needs 10, 12 or 16 significant bits, got " +
                             std::to_string(bits_per_pixel));
        return false;
      }
      frame.pixel_format(idl::PixelFormat::MONO16);
      frame.bits_per_pixel(static_cast<std::uint16_t>(bits_per_pixel));
      // x86 and ARM Linux are little endian, as MONO16 is: the bytes go as they are.
      return copy_rows(mono->ptr<std::uint8_t>(0), mono->step[0], mono->cols, mono->rows, 2, frame,
                       error);
    }
    set_error(error, "unsupported OpenCV image type " + cv::typeToString(mono->type()));
    return false;
  } catch (const cv::Exception& e) {
    set_error(error, std::string("OpenCV: ") + e.what());
    return false;
  }
}

#ifdef FLATSIGHT_HAVE_ARAVIS
bool arv_buffer_to_frame(_ArvBuffer* buffer, idl::Frame& frame, std::string* error) {
  if (buffer == nullptr) {
    set_error(error, "no buffer");
    return false;
  }
  const ArvPixelFormat format = arv_buffer_get_image_pixel_format(buffer);
  const int width = arv_buffer_get_image_width(buffer);
  const int height = arv_buffer_get_image_height(buffer);
  int bytes = 0;
  int bits = 0;
  idl::PixelFormat pixel_format = idl::PixelFormat::MONO8;
  if (format == ARV_PIXEL_FORMAT_MONO_8) {
    bytes = 1;
    bits = 8;
  } else if (format == ARV_PIXEL_FORMAT_MONO_10 || format == ARV_PIXEL_FORMAT_MONO_12 ||
             format == ARV_PIXEL_FORMAT_MONO_16) {
    bytes = 2;
    bits = format == ARV_PIXEL_FORMAT_MONO_10 ? 10 : format == ARV_PIXEL_FORMAT_MONO_12 ? 12 : 16;
    pixel_format = idl::PixelFormat::MONO16;
  } else {
    char text[96];
    std::snprintf(text, sizeof(text), "unsupported GenICam pixel format 0x%08x (use Mono8, Mono10, Mono12 or Mono16)",
                  static_cast<unsigned>(format));
    set_error(error, text);
    return false;
  }
  if (width <= 0 || height <= 0) {
    set_error(error, "buffer without image size");
    return false;
  }
  std::size_t size = 0;
  const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_data(buffer, &size));
  const std::size_t needed = static_cast<std::size_t>(width) * height * bytes;
  if (data == nullptr || size < needed) {
    set_error(error, "buffer of " + std::to_string(size) + " bytes, " + std::to_string(needed) +
                         " needed for " + std::to_string(width) + "x" + std::to_string(height));
    return false;
  }
  frame.pixel_format(pixel_format);
  frame.bits_per_pixel(static_cast<std::uint16_t>(bits));
  return copy_rows(data, static_cast<std::size_t>(width) * bytes, width, height, bytes, frame, error);
}
#else
bool arv_buffer_to_frame(_ArvBuffer*, idl::Frame&, std::string* error) {
  set_error(error, "built without Aravis");
  return false;
}
#endif

bool encode_frame_zlib(const idl::Frame& raw, int level, idl::Frame& out) {
  if (raw.encoding() != idl::FrameEncoding::RAW) return false;
  if (!recording::encode_zlib(raw.pixels(), out.pixels(), level)) return false;
  // A stream longer than the bound (noise does not compress) cannot be sent: the raw frame goes.
  if (out.pixels().size() > idl::FRAME_MAX_BYTES) return false;
  copy_all_but_pixels(raw, out);
  out.encoding(idl::FrameEncoding::ZLIB);
  return true;
}

bool crop_frame_rows(const idl::Frame& raw, std::uint32_t top, std::uint32_t height, idl::Frame& out,
                     std::string* error) {
  if (raw.encoding() != idl::FrameEncoding::RAW) {
    set_error(error, "frames.roi_top/roi_height: only RAW frames can be cut to rows");
    return false;
  }
  if (height == 0 || static_cast<std::uint64_t>(top) + height > raw.height() ||
      raw.pixels().size() != static_cast<std::size_t>(raw.step()) * raw.height()) {
    set_error(error, "frames.roi_top " + std::to_string(top) + " + frames.roi_height " + std::to_string(height) +
                         " is beyond the frame's " + std::to_string(raw.height()) + " rows");
    return false;
  }
  const std::size_t begin = static_cast<std::size_t>(raw.step()) * top;
  const std::size_t size = static_cast<std::size_t>(raw.step()) * height;
  out.pixels().assign(raw.pixels().begin() + static_cast<std::ptrdiff_t>(begin),
                      raw.pixels().begin() + static_cast<std::ptrdiff_t>(begin + size));
  copy_all_but_pixels(raw, out);
  out.height(height);
  out.row_offset(raw.row_offset() + top);
  return true;
}

}  // namespace flatsight::acquisition
