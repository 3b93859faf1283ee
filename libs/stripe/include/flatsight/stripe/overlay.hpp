// Drawing an extraction result on its image, for a person to look at.
#pragma once

#include <opencv2/core/mat.hpp>

#include "flatsight/stripe/result.hpp"

namespace flatsight::stripe {

/// Returns a BGR 8-bit copy of `image` (CV_8UC1 or CV_16UC1, contrast-stretched to its maximum)
/// with the search areas outlined (local roll-path windows in blue, the global area in yellow),
/// the measured points in green (roll path in cyan) and the filled points in magenta, each drawn
/// `mark_px` pixels tall so that they stay visible when the picture is shown smaller.
cv::Mat draw_overlay(const cv::Mat& image, const ExtractionResult& result, int mark_px = 3);

}  // namespace flatsight::stripe
