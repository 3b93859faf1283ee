// Constructed stripe images with known sub-pixel rows, for the stripe unit tests.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include <opencv2/core.hpp>

#include "flatsight/stripe/result.hpp"

namespace flatsight::stripe::testing {

inline constexpr double kNoStripe = std::numeric_limits<double>::quiet_NaN();

/// A stripe to draw: per column the true row (NaN = none) and the peak amplitude (grey levels).
struct StripeSpec {
  std::vector<double> rows;
  std::vector<double> amplitude;
  double sigma_px = 1.5;  ///< Gaussian profile standard deviation (px)
};

inline StripeSpec make_stripe(int width, const std::function<double(int)>& row, double amplitude,
                              double sigma_px = 1.5) {
  StripeSpec s;
  s.sigma_px = sigma_px;
  s.rows.resize(static_cast<std::size_t>(width));
  s.amplitude.assign(static_cast<std::size_t>(width), amplitude);
  for (int c = 0; c < width; ++c) s.rows[c] = row(c);
  return s;
}

/// Adds the stripe, integrated over each pixel (erf of the pixel edges), to a float image.
inline void add_stripe(cv::Mat& f, const StripeSpec& s) {
  const double k = 1.0 / (std::sqrt(2.0) * s.sigma_px);
  for (int c = 0; c < f.cols; ++c) {
    const double y = s.rows[c];
    if (std::isnan(y) || s.amplitude[c] <= 0) continue;
    // Peak amplitude A of the continuous profile; pixel value = A * integral / (sqrt(2 pi) sigma)
    // normalised so that a pixel centred on the stripe gets about A.
    const double norm = s.amplitude[c] / std::erf(0.5 * k) ;
    const int r0 = std::max(0, static_cast<int>(y - 8 * s.sigma_px));
    const int r1 = std::min(f.rows - 1, static_cast<int>(y + 8 * s.sigma_px) + 1);
    for (int r = r0; r <= r1; ++r) {
      const double v = 0.5 * (std::erf((r + 0.5 - y) * k) - std::erf((r - 0.5 - y) * k));
      f.at<float>(r, c) += static_cast<float>(norm * v);
    }
  }
}

/// Adds Gaussian noise of standard deviation `sigma` (grey levels), deterministic from `seed`.
inline void add_noise(cv::Mat& f, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0.0F, static_cast<float>(sigma));
  for (int r = 0; r < f.rows; ++r)
    for (int c = 0; c < f.cols; ++c) f.at<float>(r, c) += n(rng);
}

/// Converts to CV_8UC1 (or CV_16UC1 with `scale` e.g. 16 for 12-bit-like levels), rounding and
/// saturating.
inline cv::Mat to_image(const cv::Mat& f, int type = CV_8UC1, double scale = 1.0) {
  cv::Mat out;
  f.convertTo(out, type, scale);
  return out;
}

inline cv::Mat blank(int width, int height, double level) {
  return cv::Mat(height, width, CV_32F, cv::Scalar(level));
}

/// RMS and worst absolute error of the reported rows against the truth over the columns where
/// both exist; counts the columns with a reported row and no truth (false points).
struct Errors {
  double rms = 0.0;
  double max_abs = 0.0;
  int compared = 0;
  int false_points = 0;
  int missing = 0;  // truth but nothing reported
  int over_1px = 0;
};

inline Errors compare(const ExtractionResult& r, const std::vector<double>& truth, int c0 = 0,
                      int c1 = -1) {
  Errors e;
  if (c1 < 0) c1 = static_cast<int>(truth.size()) - 1;
  double ss = 0.0;
  for (int c = c0; c <= c1; ++c) {
    const bool has = r.points[c].state != PointState::kNone;
    if (std::isnan(truth[c])) {
      e.false_points += has ? 1 : 0;
      continue;
    }
    if (!has) {
      ++e.missing;
      continue;
    }
    const double d = r.points[c].row - truth[c];
    ss += d * d;
    e.max_abs = std::max(e.max_abs, std::abs(d));
    e.over_1px += std::abs(d) > 1.0 ? 1 : 0;
    ++e.compared;
  }
  e.rms = e.compared > 0 ? std::sqrt(ss / e.compared) : 0.0;
  return e;
}

}  // namespace flatsight::stripe::testing
