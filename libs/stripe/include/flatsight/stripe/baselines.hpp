// Simple stripe detectors, for comparison with the method only (benchmark and docs).
#pragma once

#include <vector>

#include <opencv2/core/mat.hpp>

namespace flatsight::stripe {

/// The baselines a user would otherwise pick.
enum class Baseline {
  kMaxParabolic,  ///< column maximum, sub-pixel vertex of the parabola through it and its neighbours
  kMaxGaussian,   ///< column maximum, vertex of the parabola through the logarithms (Gaussian fit)
  kCentreOfMass,  ///< centre of mass of the whole column above a global threshold
  kSteger,        ///< Steger's ridge detector (Gaussian derivatives, Hessian normal, sub-pixel)
};

/// Name for tables and JSON ("max_parabolic", "max_gaussian", "centre_of_mass", "steger").
const char* to_string(Baseline baseline);

/// Parameters of the baselines.
struct BaselineParams {
  /// A column has a stripe if its maximum (or, for Steger, the ridge strength sigma^2*|r''|)
  /// reaches this fraction of white (full range of the pixel type unless `white_level` > 0).
  double threshold = 0.2;
  double white_level = 0.0;
  /// Steger: standard deviation of the Gaussian derivative filters (px); about w/sqrt(3) for a
  /// stripe of half width w.
  double steger_sigma = 1.5;
};

/// Runs one baseline on a CV_8UC1 or CV_16UC1 image. `rows` gets one entry per column: the
/// sub-pixel row, or NaN where the baseline finds nothing. Never throws (an unusable image gives
/// all NaN).
void extract_baseline(Baseline baseline, const cv::Mat& image, const BaselineParams& params,
                      std::vector<float>& rows) noexcept;

}  // namespace flatsight::stripe
