#pragma once
/// Intrinsic calibration from checkerboard views (OpenCV's detectors to find the board,
/// cornerSubPix to refine the corners, calibrateCamera), with each rejected view given a reason.

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flatsight/geometry/camera_model.hpp"

namespace flatsight::geometry {

/// A checkerboard given by its INNER corners: cols x rows (e.g. 16 x 11 for the paper's 12x17
/// squares), square side square_mm.
struct ChessboardSpec {
  int cols = 16;
  int rows = 11;
  double square_mm = 60.0;
  /// True if cols, rows >= 2, not both equal to 2, and square_mm > 0; else writes the reason.
  bool validate(std::string* error) const;
};

/// How views are screened.
///
/// Sharpness is OpenCV's estimateChessboardSharpness: the mean 10-90 % rise width of the board's
/// edges, pixels. It is about 3 px on an ideal edge and 3-4.5 px for real cameras in focus, so
/// the width in pixels alone says little about the corners; what degrades them is the blur
/// relative to the squares (the edges of a square eat into it and the saddle of each corner
/// flattens). The blur check is therefore on the ratio edge width / square side in the image (the
/// median distance between neighbouring corners, pixels). For a Gaussian blur of sigma s well
/// above a pixel the width approaches 2.56 s.
struct DetectionOptions {
  /// Above this ratio (edge width / square side) the view is still used but carries a warning
  /// ("soft"). OpenCV's sample views (a soft 640x480 camera, edge width 3.6-4.3 px on squares of
  /// 31-46 px) are at 0.08-0.12.
  double warn_edge_width_ratio = 0.14;
  /// Above this ratio the view is rejected as "blurred" (OpenCV's sample views blurred with a
  /// Gaussian of sigma 3 px are at 0.19-0.28, with sigma 4 px at 0.24-0.35).
  double max_edge_width_ratio = 0.20;
  /// An absolute limit on the edge width, pixels, rejecting as "blurred" too; 0 = none.
  double max_edge_width_px = 0.0;
  /// Corners closer than this to the image border are dropped (their refinement window is cut).
  double border_px = 4.0;
  /// A found board keeping fewer than this fraction of its corners is "too few corners".
  double min_corner_fraction = 0.75;
  /// cornerSubPix half window, pixels; 0 = automatic (a third of the smallest corner spacing,
  /// 3..15).
  int subpix_half_window_px = 0;
  /// Gaussian smoothing (sigma, pixels) of the image that cornerSubPix refines on; 0 = none.
  double refine_smoothing_px = 1.0;
  bool validate(std::string* error) const;
};

/// Why a view was not used.
enum class ViewStatus { used, not_found, blurred, too_few_corners, unreadable };

/// Text of a ViewStatus ("used", "not found", "blurred", "too few corners", "unreadable").
const char* to_string(ViewStatus status);

/// One checkerboard view after detection.
struct ViewDetection {
  std::string name;                        ///< file name or label, for reports
  cv::Size image_size{0, 0};               ///< pixels
  ViewStatus status = ViewStatus::not_found;
  std::string reason;                      ///< human-readable detail when not used
  std::vector<cv::Point2f> image_points;   ///< refined corners, pixels (centres at integers)
  std::vector<cv::Point3f> object_points;  ///< the same corners on the board, mm (z = 0)
  double edge_width_px = 0.0;              ///< sharpness measure (smaller is sharper)
  double square_px = 0.0;                  ///< median distance of neighbouring corners, pixels
  double edge_width_ratio = 0.0;           ///< edge_width_px / square_px
  /// Non-empty when the view is used but soft (edge width ratio above warn_edge_width_ratio).
  std::string warning;
  /// Which detector found the board, in the order they are tried: "sector", "sector normalised",
  /// "sector exhaustive" (findChessboardCornersSB plain, on a histogram-normalised image,
  /// exhaustive), "quad" (findChessboardCorners, adaptive threshold); empty when not found.
  std::string detector;
};

/// Detects the board in one image (8- or 16-bit, grey or colour). Never throws for image content;
/// an empty image gives status unreadable. The detectors are tried in turn until one finds the
/// board: OpenCV's sector-based detector (plain, on a histogram-normalised image, exhaustive),
/// then OpenCV's quad detector (adaptive threshold, normalised image), each on a copy of at most
/// 800 pixels a side; the corners then are refined on the full-resolution image.
ViewDetection detect_chessboard(const cv::Mat& image, const ChessboardSpec& board,
                                const DetectionOptions& options, const std::string& name);

/// Which distortion terms to estimate.
struct IntrinsicOptions {
  bool tangential = false;  ///< estimate p1, p2 (the paper does not)
  bool k3 = true;           ///< estimate k3
  int min_views = 3;        ///< fewer usable views is an error
  /// Minimum spread of the board orientations (largest angle between two board normals, degrees);
  /// below it the set is degenerate (all views parallel) and the focal length is not determined.
  double min_orientation_spread_deg = 5.0;
  bool validate(std::string* error) const;
};

/// The result of calibrate_intrinsics.
struct IntrinsicResult {
  bool ok = false;
  std::string error;                 ///< when !ok: one line, naming the view(s) concerned
  cv::Size image_size{0, 0};
  Intrinsics intrinsics;
  Distortion distortion;
  double rms_px = 0.0;               ///< calibrateCamera RMS re-projection error, pixels
  std::vector<int> used;             ///< indices into the input views that were used
  std::vector<double> per_view_rms_px;  ///< aligned with `used`
  std::vector<cv::Vec3d> rvecs, tvecs;  ///< board -> camera of each used view
  Intrinsics intrinsics_std;         ///< standard deviations of the estimates, pixels
  double orientation_spread_deg = 0.0;
};

/// Calibrates from the views whose status is `used`. Errors (returned, not thrown): fewer usable
/// views than options.min_views, views of different image sizes (names the first two), a
/// degenerate set, or an OpenCV failure.
IntrinsicResult calibrate_intrinsics(const std::vector<ViewDetection>& views,
                                     const IntrinsicOptions& options);

}  // namespace flatsight::geometry
