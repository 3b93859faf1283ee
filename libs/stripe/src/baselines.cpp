#include "flatsight/stripe/baselines.hpp"

#include <cmath>
#include <cstdint>
#include <limits>

#include <opencv2/imgproc.hpp>

namespace flatsight::stripe {

const char* to_string(Baseline baseline) {
  switch (baseline) {
    case Baseline::kMaxParabolic: return "max_parabolic";
    case Baseline::kMaxGaussian: return "max_gaussian";
    case Baseline::kCentreOfMass: return "centre_of_mass";
    case Baseline::kSteger: return "steger";
  }
  return "unknown";
}

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

template <typename T>
void column_max(const cv::Mat& img, double thr, bool gaussian, std::vector<float>& rows) {
  const int w = img.cols, h = img.rows;
  std::vector<T> mx(static_cast<std::size_t>(w), 0);
  std::vector<int> arg(static_cast<std::size_t>(w), 0);
  for (int r = 0; r < h; ++r) {
    const T* p = img.ptr<T>(r);
    for (int c = 0; c < w; ++c) {
      if (p[c] > mx[c]) {
        mx[c] = p[c];
        arg[c] = r;
      }
    }
  }
  for (int c = 0; c < w; ++c) {
    if (mx[c] < thr) continue;
    const int r = arg[c];
    if (r == 0 || r == h - 1) {
      rows[c] = static_cast<float>(r);
      continue;
    }
    double a = img.at<T>(r - 1, c), b = img.at<T>(r, c), d = img.at<T>(r + 1, c);
    if (gaussian) {
      a = std::log(std::max(a, 1.0));
      b = std::log(std::max(b, 1.0));
      d = std::log(std::max(d, 1.0));
    }
    const double den = a - 2.0 * b + d;
    const double off = den < 0.0 ? 0.5 * (a - d) / den : 0.0;
    rows[c] = static_cast<float>(r + std::clamp(off, -0.5, 0.5));
  }
}

template <typename T>
void centre_of_mass(const cv::Mat& img, double thr, std::vector<float>& rows) {
  const int w = img.cols, h = img.rows;
  std::vector<double> num(static_cast<std::size_t>(w), 0.0), den(static_cast<std::size_t>(w), 0.0);
  for (int r = 0; r < h; ++r) {
    const T* p = img.ptr<T>(r);
    for (int c = 0; c < w; ++c) {
      const double v = p[c] - thr;
      if (v > 0) {
        num[c] += v * r;
        den[c] += v;
      }
    }
  }
  for (int c = 0; c < w; ++c)
    if (den[c] > 0) rows[c] = static_cast<float>(num[c] / den[c]);
}

void steger(const cv::Mat& img, double white, const BaselineParams& bp, std::vector<float>& rows) {
  cv::Mat f;
  img.convertTo(f, CV_32F, 1.0 / white);
  const double s = bp.steger_sigma;
  const int half = static_cast<int>(std::ceil(3.0 * s));
  const int n = 2 * half + 1;
  cv::Mat g0(n, 1, CV_32F), g1(n, 1, CV_32F), g2(n, 1, CV_32F);
  for (int i = 0; i < n; ++i) {
    const double x = i - half;
    const double g = std::exp(-x * x / (2 * s * s)) / (std::sqrt(2 * CV_PI) * s);
    g0.at<float>(i) = static_cast<float>(g);
    g1.at<float>(i) = static_cast<float>(-x / (s * s) * g);
    g2.at<float>(i) = static_cast<float>((x * x - s * s) / (s * s * s * s) * g);
  }
  // filter2D correlates: flip the odd kernel so that g1 is the derivative.
  cv::Mat g1f;
  cv::flip(g1, g1f, 0);
  cv::Mat rx, ry, rxx, rxy, ryy;
  cv::sepFilter2D(f, rx, CV_32F, g1f, g0, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
  cv::sepFilter2D(f, ry, CV_32F, g0, g1f, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
  cv::sepFilter2D(f, rxx, CV_32F, g2, g0, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
  cv::sepFilter2D(f, rxy, CV_32F, g1f, g1f, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
  cv::sepFilter2D(f, ryy, CV_32F, g0, g2, cv::Point(-1, -1), 0, cv::BORDER_REFLECT);
  const int w = img.cols, h = img.rows;
  std::vector<float> best(static_cast<std::size_t>(w), 0.0F);
  // Ridge strength normalised by sigma^2 so that a line of contrast C gives about C*k.
  const double thr = bp.threshold * 0.25 / (s * s);
  for (int r = 0; r < h; ++r) {
    const float *px = rx.ptr<float>(r), *py = ry.ptr<float>(r), *pxx = rxx.ptr<float>(r),
                *pxy = rxy.ptr<float>(r), *pyy = ryy.ptr<float>(r);
    for (int c = 0; c < w; ++c) {
      // Largest-magnitude negative eigenvalue of the Hessian and its eigenvector (the normal).
      const double a = pxx[c], b = pxy[c], d = pyy[c];
      const double tr = 0.5 * (a + d), disc = std::sqrt(0.25 * (a - d) * (a - d) + b * b);
      const double l = tr - disc;  // the more negative eigenvalue
      if (-l < thr) continue;
      double nx = b, ny = l - a;
      if (std::abs(nx) + std::abs(ny) < 1e-12) {
        nx = l - d;
        ny = b;
      }
      if (std::abs(nx) + std::abs(ny) < 1e-12) continue;
      const double len = std::hypot(nx, ny);
      nx /= len;
      ny /= len;
      const double den = a * nx * nx + 2 * b * nx * ny + d * ny * ny;
      if (den >= 0) continue;
      const double t = -(px[c] * nx + py[c] * ny) / den;
      if (std::abs(t * nx) > 0.5 || std::abs(t * ny) > 0.5) continue;
      if (-l > best[c]) {
        best[c] = static_cast<float>(-l);
        rows[c] = static_cast<float>(r + t * ny);
      }
    }
  }
}

}  // namespace

void extract_baseline(Baseline baseline, const cv::Mat& image, const BaselineParams& params,
                      std::vector<float>& rows) noexcept {
  try {
    rows.assign(static_cast<std::size_t>(std::max(image.cols, 0)), kNaN);
    if (image.empty() || (image.type() != CV_8UC1 && image.type() != CV_16UC1)) return;
    const bool u8 = image.type() == CV_8UC1;
    const double white = params.white_level > 0 ? params.white_level : (u8 ? 255.0 : 65535.0);
    const double thr = params.threshold * white;
    switch (baseline) {
      case Baseline::kMaxParabolic:
      case Baseline::kMaxGaussian: {
        const bool g = baseline == Baseline::kMaxGaussian;
        if (u8) column_max<std::uint8_t>(image, thr, g, rows);
        else column_max<std::uint16_t>(image, thr, g, rows);
        break;
      }
      case Baseline::kCentreOfMass:
        if (u8) centre_of_mass<std::uint8_t>(image, thr, rows);
        else centre_of_mass<std::uint16_t>(image, thr, rows);
        break;
      case Baseline::kSteger:
        steger(image, white, params, rows);
        break;
    }
  } catch (...) {
    rows.assign(rows.size(), kNaN);
  }
}

}  // namespace flatsight::stripe
