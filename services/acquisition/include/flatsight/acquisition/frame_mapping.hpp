#pragma once
/// The one place where camera images meet the IDL type: cv::Mat and Aravis buffers into
/// flatsight::idl::Frame (RAW encoding). Pixels are copied row by row into a packed layout
/// (step = width * bytes per pixel); the frame's pixel vector is reused between calls.

#include <string>

#include <opencv2/core/mat.hpp>

#include <flatsight/idl/Frame.h>

struct _ArvBuffer;  // Aravis' buffer type (ArvBuffer), declared in <arv.h>

namespace flatsight::acquisition {

/// Fills width, height, step, bits_per_pixel, pixel_format, encoding and pixels of `frame` from
/// `image`: CV_8UC1 (MONO8), CV_16UC1 (MONO16, `bits_per_pixel` significant bits: 10, 12 or 16),
/// CV_8UC3/CV_8UC4 (converted to grey, MONO8). Returns false with `error` set for anything else
/// (and for images larger than FRAME_MAX_BYTES). Never throws.
bool mat_to_frame(const cv::Mat& image, int bits_per_pixel, idl::Frame& frame, std::string* error);

/// The same from a completed Aravis buffer: Mono8 (MONO8) and the unpacked Mono10, Mono12,
/// Mono16 formats (MONO16). Packed and colour formats give false with `error` naming the format.
bool arv_buffer_to_frame(_ArvBuffer* buffer, idl::Frame& frame, std::string* error);

/// `raw` (a RAW frame) into `out` as a ZLIB frame: every field copied, pixels one zlib stream of
/// raw's pixels (ISA-L `level` 0..3, libs/recording encode_zlib), encoding ZLIB. Returns false
/// (out untouched but its pixels) if raw is not RAW or the encoder failed: the caller sends raw.
bool encode_frame_zlib(const idl::Frame& raw, int level, idl::Frame& out);

/// Rows `top` .. `top + height - 1` of `raw` (a RAW frame) into `out`: every field copied, height
/// `height`, row_offset raw.row_offset() + top, pixels those rows. Returns false with `error`
/// naming frames.roi_top and frames.roi_height, their values and the frame's height, when the rows
/// are not all inside the frame (or raw is not RAW, or height is 0).
bool crop_frame_rows(const idl::Frame& raw, std::uint32_t top, std::uint32_t height, idl::Frame& out,
                     std::string* error);

}  // namespace flatsight::acquisition
