#include "flatsight/pipeline/frame_processor.hpp"

#include <cmath>
#include <limits>

namespace flatsight::pipeline {

bool FrameProcessorParams::validate(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error != nullptr) *error = m;
    return false;
  };
  if (!extraction.validate(error)) return false;
  if (!tracking.validate(error)) return false;
  if (min_surface_columns < 1) return fail("min_surface_columns: expected an integer >= 1");
  if (!(min_span_fraction >= 0.0 && min_span_fraction <= 1.0))
    return fail("min_span_fraction: expected a number in [0, 1]");
  if (!(min_product_height_mm >= 0.0) || !std::isfinite(min_product_height_mm))
    return fail("min_product_height_mm: expected a number >= 0");
  return true;
}

FrameProcessor::FrameProcessor(FrameProcessorParams params, geometry::LaserPlaneLut lut)
    : params_(std::move(params)),
      lut_(std::move(lut)),
      extractor_(params_.extraction),
      tracker_(params_.tracking) {}

bool FrameProcessor::process(const cv::Mat& image, std::uint64_t seq, std::int64_t stamp_ns,
                             StripProfileData& out) noexcept {
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  out.frame_seq = seq;
  out.stamp_ns = stamp_ns;
  out.message.clear();
  out.strip_present = false;
  out.quality = 0.0f;
  out.columns_found = out.gaps_filled = out.splines_removed = 0;
  out.residual_px = 0.0f;
  try {
    if (image.empty() || image.cols != lut_.width() || image.rows != lut_.height()) {
      out.status = stripe::ExtractionStatus::kBadImage;
      out.message = "frame " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                    " does not match the calibration's " + std::to_string(lut_.width()) + "x" +
                    std::to_string(lut_.height());
      out.x_mm.clear();
      out.z_mm.clear();
      out.valid.clear();
      return false;
    }
    extractor_.extract(image, result_);
    out.status = result_.status;
    if (result_.status == stripe::ExtractionStatus::kBadImage ||
        result_.status == stripe::ExtractionStatus::kBadParams ||
        result_.status == stripe::ExtractionStatus::kInternalError) {
      out.message = result_.message;
      return false;
    }
    const int width = result_.width;
    rows_.assign(static_cast<std::size_t>(width), kNaN);
    for (int c = 0; c < width; ++c) {
      const auto& p = result_.points[static_cast<std::size_t>(c)];
      if (p.state != stripe::PointState::kNone) rows_[static_cast<std::size_t>(c)] = p.row;
    }
    mapped_.resize(rows_.size());
    lut_.map_profile(rows_, mapped_);
    out.x_mm.resize(rows_.size());
    out.z_mm.resize(rows_.size());
    out.valid.resize(rows_.size());
    for (std::size_t c = 0; c < rows_.size(); ++c) {
      const auto& p = result_.points[c];
      const bool ok = p.state != stripe::PointState::kNone && std::isfinite(mapped_[c].x_mm) &&
                      std::isfinite(mapped_[c].z_mm);
      out.x_mm[c] = ok ? mapped_[c].x_mm : kNaN;
      out.z_mm[c] = ok ? mapped_[c].z_mm : kNaN;
      out.valid[c] = !ok ? 0 : static_cast<std::uint8_t>(p.state == stripe::PointState::kMeasured
                                                            ? ColumnState::kMeasured
                                                            : ColumnState::kFilled);
    }
    out.columns_found = static_cast<std::uint32_t>(result_.diagnostics.columns_found);
    out.gaps_filled = static_cast<std::uint32_t>(result_.diagnostics.gaps_filled);
    out.splines_removed = static_cast<std::uint32_t>(result_.diagnostics.splines_removed);
    out.residual_px = static_cast<float>(result_.diagnostics.residual_rms_px);

    // Edges: the outermost product columns, mapped to mm, then tracked.
    const int first = result_.surface_first_column;
    const int last = result_.surface_last_column;
    bool measured = result_.status == stripe::ExtractionStatus::kOk && first >= 0 &&
                    last >= first && last - first + 1 >= params_.min_surface_columns &&
                    out.valid[static_cast<std::size_t>(first)] != 0 &&
                    out.valid[static_cast<std::size_t>(last)] != 0;
    // Product at roll level is the roll path, its stripe broken (see min_product_height_mm): its
    // median height is below the threshold exactly when more than half its measured columns are.
    if (measured && params_.min_product_height_mm > 0.0) {
      int columns = 0, below = 0;
      for (int c = first; c <= last; ++c) {
        const auto& p = result_.points[static_cast<std::size_t>(c)];
        if (p.state != stripe::PointState::kMeasured || p.region != stripe::PointRegion::kSurface ||
            out.valid[static_cast<std::size_t>(c)] == 0)
          continue;
        ++columns;
        below += out.z_mm[static_cast<std::size_t>(c)] < params_.min_product_height_mm ? 1 : 0;
      }
      if (columns > 0) measured = 2 * below <= columns;
    }
    // Once a strip is tracked, a frame whose product spans less than `min_span_fraction` of its
    // width is not that strip (false points between the roll-path limits after its tail).
    if (measured && tracker_.edges().valid) {
      const double span = out.x_mm[static_cast<std::size_t>(last)] - out.x_mm[static_cast<std::size_t>(first)];
      measured = span >= params_.min_span_fraction * tracker_.edges().width;
    }
    const auto& track =
        measured ? tracker_.update(out.x_mm[static_cast<std::size_t>(first)],
                                   out.x_mm[static_cast<std::size_t>(last)], true)
                 : tracker_.update(0.0, 0.0, false);
    // A frame whose edges the tracker set aside (a one-frame jump) keeps the tracked edges.
    out.strip_present = measured && track.valid;
    out.left_edge_mm = static_cast<float>(track.left);
    out.right_edge_mm = static_cast<float>(track.right);
    if (measured) {
      int good = 0;
      for (int c = first; c <= last; ++c) {
        if (out.valid[static_cast<std::size_t>(c)] == static_cast<std::uint8_t>(ColumnState::kMeasured)) ++good;
      }
      out.quality = static_cast<float>(good) / static_cast<float>(last - first + 1);
    }
    return true;
  } catch (const std::exception& e) {
    out.status = stripe::ExtractionStatus::kInternalError;
    out.message = e.what();
    return false;
  }
}

}  // namespace flatsight::pipeline
