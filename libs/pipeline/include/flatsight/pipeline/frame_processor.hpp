#pragma once
/// Intraframe processing of one camera frame, as the extraction service and `flatsight replay`
/// run it: stripe extraction (libs/stripe), image -> laser-plane mapping through the calibration
/// look-up table (libs/geometry), and lateral tracking of the strip edges.

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "flatsight/geometry/laser_lut.hpp"
#include "flatsight/stripe/extractor.hpp"
#include "flatsight/stripe/tracker.hpp"

namespace flatsight::pipeline {

/// Per-column validity of a strip profile (same values as StripProfile.valid in the IDL).
enum class ColumnState : std::uint8_t { kNone = 0, kMeasured = 1, kFilled = 2 };

/// One frame's stripe in laser-plane coordinates: what `flatsight/strip_profiles` carries.
struct StripProfileData {
  std::uint64_t frame_seq = 0;
  std::int64_t stamp_ns = 0;
  std::vector<float> x_mm;          ///< per image column, mm across the roll path (NaN if none)
  std::vector<float> z_mm;          ///< per image column, mm above the roll path (NaN if none)
  std::vector<std::uint8_t> valid;  ///< ColumnState per column
  bool strip_present = false;       ///< the strip's surface is in this frame and tracked
  float left_edge_mm = 0.0f;        ///< tracked edges (smoothed), meaningful if strip_present
  float right_edge_mm = 0.0f;
  float quality = 0.0f;             ///< measured columns / columns between the edges, [0, 1]
  std::uint32_t columns_found = 0;
  std::uint32_t gaps_filled = 0;
  std::uint32_t splines_removed = 0;
  float residual_px = 0.0f;
  float processing_us = 0.0f;       ///< set by the caller (the service times the whole step)
  stripe::ExtractionStatus status = stripe::ExtractionStatus::kNoStripe;
  std::string message;              ///< why the frame could not be used, if it could not
};

/// Parameters of the intraframe chain.
struct FrameProcessorParams {
  stripe::ExtractionParams extraction;
  stripe::EdgeTrackerParams tracking{0.5, 40.0, 3, 10, 10.0};  ///< edges in mm
  /// Columns of stripe on the product needed to call the strip present in a frame. >= 1.
  int min_surface_columns = 20;
  /// Once a strip is tracked, the product found in a frame must span at least this fraction of
  /// the tracked width for the frame to show that strip (and to feed the tracker); less is false
  /// points (spots, reflections) between the roll-path limits after the tail. [0, 1].
  double min_span_fraction = 0.5;
  /// Product whose median height above the roll path (over its measured columns) is below this
  /// is the roll path itself, taken for product where its stripe is broken (laser gaps,
  /// reflections): no strip in that frame. A strip lies on the rolls at least its thickness high.
  /// mm, >= 0; 0 disables (products thinner than this: foil).
  double min_product_height_mm = 0.2;
  bool validate(std::string* error) const;
};

/// Processes frames one after another (the edge tracker keeps state between frames).
/// Not thread-safe: one per worker.
class FrameProcessor {
 public:
  /// `lut` is the calibration's look-up table; its size must match the frames.
  FrameProcessor(FrameProcessorParams params, geometry::LaserPlaneLut lut);

  /// Extracts, maps and tracks one frame (CV_8UC1 or CV_16UC1). Never throws. Returns false if the
  /// frame could not be used at all (bad image, size different from the calibration, internal
  /// error): `out.status` and `out.message` say why, and the tracker is not updated.
  bool process(const cv::Mat& image, std::uint64_t seq, std::int64_t stamp_ns,
               StripProfileData& out) noexcept;

  const stripe::ExtractionResult& last_extraction() const { return result_; }
  const FrameProcessorParams& params() const { return params_; }
  const geometry::LaserPlaneLut& lut() const { return lut_; }

 private:
  FrameProcessorParams params_;
  geometry::LaserPlaneLut lut_;
  stripe::StripeExtractor extractor_;
  stripe::EdgeTracker tracker_;
  stripe::ExtractionResult result_;
  std::vector<float> rows_;
  std::vector<geometry::LaserPointF> mapped_;
};

}  // namespace flatsight::pipeline
