#include "flatsight/geometry/intrinsic_calibration.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace flatsight::geometry {
namespace {

bool fail(std::string* error, const std::string& why) {
  if (error != nullptr) *error = why;
  return false;
}

std::string size_text(cv::Size s) { return std::to_string(s.width) + "x" + std::to_string(s.height); }

/// 8-bit grey copy of any 8/16-bit grey or colour image (16-bit scaled by its own maximum so that
/// 12-bit data uses the full range).
cv::Mat to_grey8(const cv::Mat& image) {
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 4)
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  else
    grey = image;
  if (grey.depth() != CV_8U) {
    double maxv = 0.0;
    cv::minMaxLoc(grey, nullptr, &maxv);
    cv::Mat g8;
    grey.convertTo(g8, CV_8U, maxv > 0.0 ? 255.0 / maxv : 1.0);
    return g8;
  }
  return grey;
}

}  // namespace

bool ChessboardSpec::validate(std::string* error) const {
  if (cols < 2 || rows < 2 || (cols == 2 && rows == 2))
    return fail(error, "board: expected at least 3x2 inner corners, got " + std::to_string(cols) +
                           "x" + std::to_string(rows));
  if (!std::isfinite(square_mm) || square_mm <= 0.0)
    return fail(error, "square-mm: expected a positive size in mm");
  return true;
}

bool DetectionOptions::validate(std::string* error) const {
  if (!(warn_edge_width_ratio > 0.0)) return fail(error, "warn_edge_width_ratio: expected > 0");
  if (!(max_edge_width_ratio >= warn_edge_width_ratio))
    return fail(error, "max_edge_width_ratio " + std::to_string(max_edge_width_ratio) +
                           ": expected >= warn_edge_width_ratio (" +
                           std::to_string(warn_edge_width_ratio) + ")");
  if (!(max_edge_width_px >= 0.0)) return fail(error, "max_edge_width_px: expected >= 0 (0 = none)");
  if (!(border_px >= 0.0)) return fail(error, "border_px: expected >= 0");
  if (!(min_corner_fraction > 0.0 && min_corner_fraction <= 1.0))
    return fail(error, "min_corner_fraction: expected (0, 1]");
  if (!(refine_smoothing_px >= 0.0 && refine_smoothing_px <= 5.0))
    return fail(error, "refine_smoothing_px: expected 0..5");
  if (subpix_half_window_px < 0 || subpix_half_window_px > 50)
    return fail(error, "subpix_half_window_px: expected 0..50");
  return true;
}

bool IntrinsicOptions::validate(std::string* error) const {
  if (min_views < 2) return fail(error, "min_views: expected >= 2");
  if (!(min_orientation_spread_deg >= 0.0)) return fail(error, "min_orientation_spread_deg: expected >= 0");
  return true;
}

const char* to_string(ViewStatus status) {
  switch (status) {
    case ViewStatus::used: return "used";
    case ViewStatus::not_found: return "not found";
    case ViewStatus::blurred: return "blurred";
    case ViewStatus::too_few_corners: return "too few corners";
    case ViewStatus::unreadable: return "unreadable";
  }
  return "?";
}

ViewDetection detect_chessboard(const cv::Mat& image, const ChessboardSpec& board,
                                const DetectionOptions& options, const std::string& name) {
  ViewDetection v;
  v.name = name;
  if (image.empty()) {
    v.status = ViewStatus::unreadable;
    v.reason = "empty or unreadable image";
    return v;
  }
  v.image_size = image.size();
  try {
    const cv::Mat grey = to_grey8(image);
    const cv::Size pattern(board.cols, board.rows);
    const int expected = board.cols * board.rows;
    // Detection: OpenCV's sector-based detector on a copy of at most kDetectMaxSide pixels. It
    // takes a bounded time (the classic detector can take minutes on a board of another size) and
    // its corners only seed the refinement below, which works on the full-resolution image.
    constexpr double kDetectMaxSide = 800.0;
    const double scale = std::min(1.0, kDetectMaxSide / std::max(grey.cols, grey.rows));
    cv::Mat small = grey;
    if (scale < 1.0) cv::resize(grey, small, cv::Size(), scale, scale, cv::INTER_AREA);
    // Each detector misses boards the others find (OpenCV's sample views left04 and left05 are
    // found only on a normalised image or by the quad detector), so they are tried in turn. The
    // quad detector, with OpenCV's default flags, comes last: it is the slowest on an image
    // showing a board of another size. Its fast check is not used: it rejects views that the
    // detector itself finds (calibration_img_9 of the real set).
    struct Attempt {
      const char* detector;
      bool sector;
      int flags;
    };
    static constexpr Attempt kAttempts[] = {
        {"sector", true, 0},
        {"sector normalised", true, cv::CALIB_CB_NORMALIZE_IMAGE},
        {"sector exhaustive", true, cv::CALIB_CB_EXHAUSTIVE},
        {"quad", false, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE},
    };
    std::vector<cv::Point2f> corners;
    bool found = false;
    for (const Attempt& a : kAttempts) {
      corners.clear();
      found = a.sector ? cv::findChessboardCornersSB(small, pattern, corners, a.flags)
                       : cv::findChessboardCorners(small, pattern, corners, a.flags);
      found = found && static_cast<int>(corners.size()) == expected;
      if (found) {
        v.detector = a.detector;
        break;
      }
    }
    if (!found) {
      v.status = ViewStatus::not_found;
      v.reason = "board of " + std::to_string(board.cols) + "x" + std::to_string(board.rows) +
                 " inner corners not found";
      return v;
    }
    for (cv::Point2f& p : corners)  // pixel centres at integers in both images
      p = (p + cv::Point2f(0.5f, 0.5f)) * static_cast<float>(1.0 / scale) - cv::Point2f(0.5f, 0.5f);
    // Refinement window: a third of the smallest corner spacing keeps the window inside the two
    // squares adjacent to each corner.
    std::vector<double> spacings;
    for (int r = 0; r < board.rows; ++r)
      for (int c = 0; c + 1 < board.cols; ++c)
        spacings.push_back(cv::norm(corners[r * board.cols + c + 1] - corners[r * board.cols + c]));
    for (int r = 0; r + 1 < board.rows; ++r)
      for (int c = 0; c < board.cols; ++c)
        spacings.push_back(cv::norm(corners[(r + 1) * board.cols + c] - corners[r * board.cols + c]));
    const double spacing = *std::min_element(spacings.begin(), spacings.end());
    std::nth_element(spacings.begin(), spacings.begin() + spacings.size() / 2, spacings.end());
    v.square_px = spacings[spacings.size() / 2];
    const int half = options.subpix_half_window_px > 0
                         ? options.subpix_half_window_px
                         : std::clamp(static_cast<int>(spacing / 3.0), 3, 15);
    // Gradient noise dominates cornerSubPix on real images; a light symmetric smoothing removes
    // it without moving a corner (the real set's RMS drops from 0.138 to 0.127 px with it).
    cv::Mat refine_img = grey;
    if (options.refine_smoothing_px > 0.0)
      cv::GaussianBlur(grey, refine_img, cv::Size(0, 0), options.refine_smoothing_px);
    cv::cornerSubPix(refine_img, corners, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-4));
    const cv::Scalar sharp = cv::estimateChessboardSharpness(grey, pattern, corners);
    v.edge_width_px = sharp[0];
    v.edge_width_ratio = v.square_px > 0.0 ? v.edge_width_px / v.square_px : INFINITY;
    char buf[200];
    if (!(v.edge_width_ratio <= options.max_edge_width_ratio)) {
      v.status = ViewStatus::blurred;
      std::snprintf(buf, sizeof buf,
                    "blurred (edge width %.2f px = %.3f of the %.1f px squares > %.3f)",
                    v.edge_width_px, v.edge_width_ratio, v.square_px, options.max_edge_width_ratio);
      v.reason = buf;
      return v;
    }
    if (options.max_edge_width_px > 0.0 && !(v.edge_width_px <= options.max_edge_width_px)) {
      v.status = ViewStatus::blurred;
      std::snprintf(buf, sizeof buf, "blurred (edge width %.2f px > %.2f px)", v.edge_width_px,
                    options.max_edge_width_px);
      v.reason = buf;
      return v;
    }
    if (v.edge_width_ratio > options.warn_edge_width_ratio) {
      std::snprintf(buf, sizeof buf,
                    "soft (edge width %.2f px = %.3f of the %.1f px squares > %.3f): its corners "
                    "are less precise; larger squares in the image or a sharper focus help",
                    v.edge_width_px, v.edge_width_ratio, v.square_px,
                    options.warn_edge_width_ratio);
      v.warning = buf;
    }
    const double b = options.border_px + half;
    for (int r = 0; r < board.rows; ++r)
      for (int c = 0; c < board.cols; ++c) {
        const cv::Point2f p = corners[r * board.cols + c];
        if (p.x < b || p.y < b || p.x > grey.cols - 1 - b || p.y > grey.rows - 1 - b) continue;
        v.image_points.push_back(p);
        v.object_points.emplace_back(static_cast<float>(c * board.square_mm),
                                     static_cast<float>(r * board.square_mm), 0.0f);
      }
    if (v.image_points.size() < options.min_corner_fraction * expected) {
      v.status = ViewStatus::too_few_corners;
      v.reason = "too few corners away from the image border (" +
                 std::to_string(v.image_points.size()) + " of " + std::to_string(expected) + ")";
      v.image_points.clear();
      v.object_points.clear();
      v.warning.clear();
      return v;
    }
    v.status = ViewStatus::used;
  } catch (const cv::Exception& e) {
    v.status = ViewStatus::not_found;
    v.reason = std::string("OpenCV error: ") + e.what();
  }
  return v;
}

IntrinsicResult calibrate_intrinsics(const std::vector<ViewDetection>& views,
                                     const IntrinsicOptions& options) {
  IntrinsicResult res;
  std::string why;
  if (!options.validate(&why)) {
    res.error = why;
    return res;
  }
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  const ViewDetection* first = nullptr;
  for (std::size_t i = 0; i < views.size(); ++i) {
    const ViewDetection& v = views[i];
    if (v.status != ViewStatus::used) continue;
    if (first == nullptr) {
      first = &v;
    } else if (v.image_size != first->image_size) {
      res.error = "views of different sizes: " + first->name + " is " + size_text(first->image_size) +
                  ", " + v.name + " is " + size_text(v.image_size);
      return res;
    }
    res.used.push_back(static_cast<int>(i));
    obj.push_back(v.object_points);
    img.push_back(v.image_points);
  }
  if (static_cast<int>(res.used.size()) < options.min_views) {
    res.error = "too few usable views: " + std::to_string(res.used.size()) + " of " +
                std::to_string(views.size()) + " (need at least " +
                std::to_string(options.min_views) + ")";
    return res;
  }
  res.image_size = first->image_size;
  int flags = 0;
  if (!options.tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (!options.k3) flags |= cv::CALIB_FIX_K3;
  cv::Mat K, D, std_intr, std_extr, per_view;
  std::vector<cv::Mat> rvecs, tvecs;
  try {
    res.rms_px = cv::calibrateCamera(
        obj, img, res.image_size, K, D, rvecs, tvecs, std_intr, std_extr, per_view, flags,
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-12));
  } catch (const cv::Exception& e) {
    res.error = std::string("calibration failed (degenerate set of views?): ") + e.err;
    return res;
  }
  if (!cv::checkRange(K) || !cv::checkRange(D) || !std::isfinite(res.rms_px)) {
    res.error = "calibration failed: non-finite result (degenerate set of views?)";
    return res;
  }
  // Board normals in the camera frame: if they all point the same way the focal length is not
  // observable, whatever RMS the optimiser reports.
  std::vector<cv::Vec3d> normals;
  for (const cv::Mat& r : rvecs) {
    cv::Matx33d R;
    cv::Rodrigues(r, R);
    normals.emplace_back(R(0, 2), R(1, 2), R(2, 2));
  }
  double spread = 0.0;
  for (std::size_t i = 0; i < normals.size(); ++i)
    for (std::size_t j = i + 1; j < normals.size(); ++j)
      spread = std::max(spread, std::acos(std::clamp(normals[i].dot(normals[j]), -1.0, 1.0)));
  res.orientation_spread_deg = spread * 180.0 / std::numbers::pi;
  if (res.orientation_spread_deg < options.min_orientation_spread_deg) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "degenerate set of views: the boards are all nearly parallel (spread %.1f deg < "
                  "%.1f deg); tilt the board between views",
                  res.orientation_spread_deg, options.min_orientation_spread_deg);
    res.error = buf;
    return res;
  }
  res.intrinsics = {K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2), K.at<double>(1, 2)};
  const auto d = [&](int i) { return i < static_cast<int>(D.total()) ? D.at<double>(i) : 0.0; };
  res.distortion = {d(0), d(1), d(2), d(3), d(4)};
  res.intrinsics_std = {std_intr.at<double>(0), std_intr.at<double>(1), std_intr.at<double>(2),
                        std_intr.at<double>(3)};
  for (int i = 0; i < per_view.rows; ++i) res.per_view_rms_px.push_back(per_view.at<double>(i));
  for (std::size_t i = 0; i < rvecs.size(); ++i) {
    res.rvecs.emplace_back(rvecs[i]);
    res.tvecs.emplace_back(tvecs[i]);
  }
  res.ok = true;
  return res;
}

}  // namespace flatsight::geometry
