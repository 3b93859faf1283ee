// Laser stripe extraction, the reference paper's method (section 4.2).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "flatsight/stripe/params.hpp"
#include "flatsight/stripe/result.hpp"

namespace flatsight::stripe {

/// Extracts the laser stripe from frames, one frame at a time.
///
/// With a roll-path characterisation in the parameters (ExtractionParams::roll_path):
///  1. local search from both image sides along the roll-path quadratic with trapezoidal windows,
///     until the stripe leaves the roll path (strip limits, roll-path points);
///  2. global search area above the roll-path stripe between the limits, bounded by the lines from
///     the limits to the laser focus if it is given;
///  3. peak detection in every column of the global area (maximum, centre of mass in a small
///     window, significance against the column background);
///  4. split-and-merge linking with Akima splines, removal of short splines and islands, gap
///     filling through re-detected peaks that agree with the neighbours (else interpolation).
/// Without one (a single photo of any scene), the whole image is the global area (steps 3-4).
/// Only the search areas (plus the background rows next to each peak) are read.
///
/// The image is CV_8UC1 or CV_16UC1, any size; the stripe runs across it (one row per column).
/// Buffers are kept between frames, so after the first frame of a size no memory is allocated.
/// Not thread-safe: use one extractor per thread.
class StripeExtractor {
 public:
  /// Parameters are checked with validate(); if invalid, every extract() returns kBadParams.
  explicit StripeExtractor(ExtractionParams params = {});
  ~StripeExtractor();
  StripeExtractor(StripeExtractor&&) noexcept;
  StripeExtractor& operator=(StripeExtractor&&) noexcept;
  StripeExtractor(const StripeExtractor&) = delete;
  StripeExtractor& operator=(const StripeExtractor&) = delete;

  /// Replaces the parameters. Returns false (keeping the old ones) if they fail validate().
  bool set_params(const ExtractionParams& params, std::string* error = nullptr);
  [[nodiscard]] const ExtractionParams& params() const { return params_; }

  /// Extracts the stripe of `image` into `result` (reusing its storage). Never throws: a bad image
  /// or an internal failure is reported in result.status and result.message.
  void extract(const cv::Mat& image, ExtractionResult& result) noexcept;
  /// Convenience overload returning a new result.
  [[nodiscard]] ExtractionResult extract(const cv::Mat& image) noexcept;

  struct Workspace;  // implementation detail: per-column buffers

 private:
  ExtractionParams params_;
  bool params_ok_ = false;
  std::string params_error_;
  std::unique_ptr<Workspace> ws_;
};

/// One-shot extraction with a temporary extractor (allocates; prefer StripeExtractor per frame).
[[nodiscard]] ExtractionResult extract_stripe(const cv::Mat& image,
                                              const ExtractionParams& params = {}) noexcept;

/// Outcome of characterising the roll-path stripe.
struct RollPathFit {
  bool ok = false;
  std::string message;       ///< why not, if !ok
  RollPath roll_path;        ///< valid if ok
  int columns_used = 0;      ///< measured columns that entered the final fit
  double rms_px = 0.0;       ///< RMS residual of those columns to the quadratic
  double max_abs_px = 0.0;   ///< largest residual of those columns
};

/// Characterises the roll-path stripe (paper 4.2.1) from frames showing the stripe on the empty
/// roll path: whole-image extraction (peak detection + linking, `params.roll_path` ignored) in
/// each frame, then a least-squares quadratic row = a*x^2 + b*x + c through all measured columns,
/// refitted without points farther than max(3*rms, 0.5 px) from the previous fit. Needs measured
/// points over at least a third of the width. Never throws.
[[nodiscard]] RollPathFit fit_roll_path(const std::vector<cv::Mat>& frames_without_strip,
                                        const ExtractionParams& params = {}) noexcept;

}  // namespace flatsight::stripe
