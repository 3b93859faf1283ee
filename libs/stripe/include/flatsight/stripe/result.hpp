// The result of extracting the laser stripe from one frame.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace flatsight::stripe {

/// How the row of one column was obtained.
enum class PointState : std::uint8_t {
  kNone = 0,      ///< no stripe in this column (gap, outside the stripe, rejected)
  kMeasured = 1,  ///< centre of mass of a significant peak
  kFilled = 2,    ///< interpolated across a gap (roll-path quadratic or gap-filling spline)
};

/// Where the stripe of one column lies.
enum class PointRegion : std::uint8_t {
  kNone = 0,
  kRollPath = 1,  ///< on the empty roll path (local search)
  kSurface = 2,   ///< on the product (global search), or anywhere in whole-image mode
};

/// One column of the extracted stripe.
struct StripePoint {
  float row = 0.0F;  ///< sub-pixel row (px, pixel centres at integers); meaningless if kNone
  PointState state = PointState::kNone;
  PointRegion region = PointRegion::kNone;
};

/// Outcome of one extraction.
enum class ExtractionStatus : std::uint8_t {
  kOk = 0,           ///< a stripe was found on the product (or anywhere, in whole-image mode)
  kNoStrip = 1,      ///< only the roll-path stripe was found (head/tail, no product)
  kNoStripe = 2,     ///< no stripe at all
  kBadImage = 3,     ///< empty image, wrong pixel type, or size different from the roll path's
  kBadParams = 4,    ///< parameters fail validate()
  kInternalError = 5 ///< an exception was caught (out of memory, OpenCV error); see message
};

/// Human-readable name of a status ("ok", "no_strip", ...).
const char* to_string(ExtractionStatus status);

/// Counters and residuals of one extraction (no logging happens inside the per-frame loop).
struct ExtractionDiagnostics {
  int columns_searched = 0;     ///< columns in which a peak was looked for
  int columns_found = 0;        ///< columns with a significant peak (step 1, before linking)
  int columns_ambiguous = 0;    ///< global-area columns where a second peak competes with the first
  int columns_tracked = 0;      ///< ambiguous columns taken by tracking a kept spline into them
  int pieces_dropped = 0;       ///< pieces off the stripe between neighbours that continue each other
  int columns_measured = 0;     ///< columns reported as kMeasured
  int columns_filled = 0;       ///< columns reported as kFilled
  int gaps_filled = 0;          ///< gaps (runs of columns) bridged by stage 3 or the roll path
  int splines_found = 0;        ///< splines after the split stage
  int splines_removed = 0;      ///< splines removed as noise (short or islands)
  int splines_kept = 0;
  double residual_rms_px = 0.0; ///< RMS distance of the kept peaks to their fitted splines
  long long pixels_read = 0;    ///< pixels read from the frame (search areas only)
};

/// The stripe of one frame and what the extraction saw.
struct ExtractionResult {
  ExtractionStatus status = ExtractionStatus::kNoStripe;
  std::string message;             ///< empty unless status is kBadImage/kBadParams/kInternalError
  int width = 0;                   ///< image columns
  int height = 0;                  ///< image rows
  std::vector<StripePoint> points; ///< one per column (size == width)

  /// Strip limits from the local search (step 3): the last roll-path column seen from the left,
  /// and the first seen from the right. The product lies strictly between them. -1 / width when
  /// the roll path was not found on that side; both are -1 without a roll-path characterisation.
  int roll_left_end = -1;
  int roll_right_begin = -1;
  /// The columns of the first and last point of the stripe on the product (its edges in the
  /// image), -1 if none.
  int surface_first_column = -1;
  int surface_last_column = -1;

  /// Search areas, for the overlay and for tests: per column the first and last row searched
  /// (-1 if the column was not searched). `local_*` for the roll path, `global_*` for the product.
  std::vector<int> local_top, local_bottom, global_top, global_bottom;

  ExtractionDiagnostics diagnostics;

  /// True if the stripe on the product was found (status kOk).
  [[nodiscard]] bool ok() const { return status == ExtractionStatus::kOk; }
  /// Number of columns with a reported row (measured or filled).
  [[nodiscard]] int columns_reported() const;
};

}  // namespace flatsight::stripe
