#include "flatsight/stripe/overlay.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace flatsight::stripe {

cv::Mat draw_overlay(const cv::Mat& image, const ExtractionResult& result, int mark_px) {
  cv::Mat gray;
  if (image.type() == CV_8UC1 || image.type() == CV_16UC1) {
    double mx = 0.0;
    cv::minMaxLoc(image, nullptr, &mx);
    image.convertTo(gray, CV_8U, mx > 0 ? 255.0 / mx : 1.0);
  } else {
    gray = cv::Mat::zeros(std::max(image.rows, 1), std::max(image.cols, 1), CV_8UC1);
  }
  cv::Mat out;
  cv::cvtColor(gray, out, cv::COLOR_GRAY2BGR);
  const int w = std::min(out.cols, static_cast<int>(result.points.size()));
  auto put = [&](int c, int r, const cv::Vec3b& color) {
    if (c >= 0 && c < out.cols && r >= 0 && r < out.rows) out.at<cv::Vec3b>(r, c) = color;
  };
  const cv::Vec3b blue(255, 96, 0), yellow(0, 200, 255), green(0, 255, 0), cyan(255, 255, 0),
      magenta(255, 0, 255);
  auto outline = [&](const std::vector<int>& top, const std::vector<int>& bottom, const cv::Vec3b& color) {
    for (int c = 0; c < w && c < static_cast<int>(top.size()); ++c) {
      if (top[c] < 0) continue;
      put(c, top[c], color);
      put(c, bottom[c], color);
      const bool edge = c == 0 || top[c - 1] < 0 || c + 1 >= w || top[c + 1] < 0;
      if (edge) {
        for (int r = top[c]; r <= bottom[c]; ++r) put(c, r, color);
      } else {
        // Vertical steps of the outline between neighbouring columns.
        for (int r = std::min(top[c], top[c - 1]); r <= std::max(top[c], top[c - 1]); ++r) put(c, r, color);
        for (int r = std::min(bottom[c], bottom[c - 1]); r <= std::max(bottom[c], bottom[c - 1]); ++r)
          put(c, r, color);
      }
    }
  };
  outline(result.local_top, result.local_bottom, blue);
  outline(result.global_top, result.global_bottom, yellow);
  const int half = std::max(0, mark_px / 2);
  for (int c = 0; c < w; ++c) {
    const StripePoint& p = result.points[c];
    if (p.state == PointState::kNone) continue;
    const cv::Vec3b color = p.state == PointState::kFilled
                                ? magenta
                                : (p.region == PointRegion::kRollPath ? cyan : green);
    const int r = static_cast<int>(std::lround(p.row));
    for (int k = -half; k <= half; ++k) put(c, r + k, color);
  }
  return out;
}

}  // namespace flatsight::stripe
