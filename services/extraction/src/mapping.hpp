#pragma once
// Where the IDL types of the extraction service meet the library types.

#include <string>

#include <opencv2/core/mat.hpp>

#include <flatsight/idl/Frame.h>
#include <flatsight/idl/StripProfile.h>

#include "flatsight/pipeline/frame_processor.hpp"

namespace flatsight::extraction {

/// Why a frame cannot be used.
enum class FrameDefect { kNone, kWrongSize, kTruncated, kUnknownEncoding, kBadFormat, kSaturated };
const char* to_string(FrameDefect defect);

/// Decodes a Frame into an image (CV_8UC1 or CV_16UC1) without copying raw MONO8/MONO16 pixels
/// where possible; zlib frames are inflated into `storage`. Checks the declared size against the
/// expected one and the pixel bytes against the size. A frame of a region of interest (fewer rows
/// than `expected_height`, its first at row_offset) is placed into a full-height image in
/// `storage` at its row_offset, the other rows zero; one reaching past `expected_height` is
/// kWrongSize. Never throws.
FrameDefect decode_frame(const idl::Frame& frame, int expected_width, int expected_height,
                         std::vector<std::uint8_t>& storage, cv::Mat& image);

/// The fraction of saturated pixels above which a frame is refused ("saturated out").
inline constexpr double kMaxSaturatedFraction = 0.5;

/// Copies a strip profile into its IDL form.
void to_idl(const pipeline::StripProfileData& in, idl::StripProfile& out);

}  // namespace flatsight::extraction
