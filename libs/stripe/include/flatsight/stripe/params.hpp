// Parameters of the laser stripe extraction (reference paper, section 4.2).
#pragma once

#include <optional>
#include <string>

namespace flatsight::stripe {

/// The laser stripe on the empty roll path, characterised off line as a least-squares quadratic
/// row(column) = a * column^2 + b * column + c (image pixels, pixel centres at integer
/// coordinates, rows increase downward). Produced by fit_roll_path() from a frame with no strip;
/// recomputed only when the scene changes (camera or laser moved, rolls changed).
struct RollPath {
  double a = 0.0;  ///< px^-1
  double b = 0.0;  ///< dimensionless (rows per column)
  double c = 0.0;  ///< px: row at column 0
  /// Row of the roll-path stripe at `column` (px).
  [[nodiscard]] double row_at(double column) const { return (a * column + b) * column + c; }
};

/// A point in image coordinates (px): column x, row y.
struct ImagePoint {
  double x = 0.0;
  double y = 0.0;
};

/// Every parameter of the extraction, with the defaults used in the service and the offline tool.
/// Intensities are given as fractions of `white_level` so that one configuration serves 8-bit and
/// 12/16-bit cameras. Lengths are in pixels of the image as processed.
struct ExtractionParams {
  // ---- Step 1: peak detection in one column -------------------------------------------------
  /// Grey level of full white. 0 means the full range of the pixel type (255 for CV_8UC1, 65535
  /// for CV_16UC1); set 4095 for a 12-bit camera delivering CV_16UC1.
  double white_level = 0.0;
  /// Half height of the centre-of-mass window around the column maximum (px). The window holds
  /// 2*h+1 rows; it should cover the stripe profile to about 2.5 sigma. The centre of mass is
  /// refined `refine_iterations` times with a window of the same size centred on the previous
  /// estimate (fractional end pixels), which removes the bias of a window centred on an integer row.
  int peak_half_window_px = 3;
  /// Centre-of-mass refinements with a re-centred window (0 = plain centre of mass).
  int refine_iterations = 1;
  /// Background of the column: the mean of the rows at distance (peak_half_window_px,
  /// background_outer_px] above and below the maximum (the paper's "pixels around the laser,
  /// excluding the area of the maximum"). Must exceed peak_half_window_px.
  int background_outer_px = 12;
  /// A peak is significant only if peak - background >= min_contrast * white_level ...
  double min_contrast = 0.08;
  /// ... and peak - background >= min_contrast_sigma * (standard deviation of the background
  /// pixels). Columns failing either test are gaps. 0 disables the noise test.
  double min_contrast_sigma = 4.0;
  /// Edge rejection: the peak must also exceed the mean of EACH side of the background by at least
  /// this fraction of the required contrast (a brightness step is not a stripe). 0 disables it.
  double side_contrast_fraction = 0.5;
  /// With a roll path (two candidates per column): a peak whose RMS width (the square root of the
  /// second moment of (I - floor)+ about its centre over the 2 * peak_half_window_px + 1 rows
  /// around its maximum, floor = the lower background side's mean) is below this is a thin stray
  /// line (a scale edge, a spark trail), not the stripe: it is no candidate and does not make a
  /// column ambiguous. Below the width of the narrowest stripe expected (a Gaussian stripe of
  /// sigma s measures about sqrt(s^2 + 1/12) px: the emulator's default, sigma 1.2 px, 1.2).
  /// 0 disables the test.
  double thin_line_sigma_px = 0.9;
  /// With a roll path: a blob or reflection touching the stripe merges with it into one peak wider
  /// than the stripe beside it, whose centre of mass it pulls by a pixel or two. A one-candidate
  /// column whose RMS width exceeds this times the mean width (in squares) of the one-candidate
  /// columns 8-20 positions away on each side (the wider side: where the stripe itself widens,
  /// the far side is as wide) is no candidate (the gap stage bridges it from the stripe on both
  /// sides). 0 disables the test.
  double wide_peak_ratio = 1.2;

  // ---- Steps 2-3: roll-path stripe and local (trapezoidal) search ---------------------------
  /// The roll-path characterisation; without one the whole image is searched (steps 1 and 5 only).
  std::optional<RollPath> roll_path;
  /// Half height of the local search window next to the last column where the roll-path stripe
  /// was found (px). The window widens by `roll_search_growth` px per column since that column (the
  /// trapezoid), up to `roll_search_max_half_px`.
  int roll_search_half_px = 6;
  double roll_search_growth = 0.5;
  int roll_search_max_half_px = 16;
  /// A peak belongs to the roll path while it is within this distance of the quadratic (px). It
  /// must be below the image height of the thinnest strip (the default installation: 2 mm is
  /// about 1.2 px) and above the noise of a roll-path peak (~0.05 px).
  double roll_tolerance_px = 0.5;
  /// The local search ends after this many consecutive columns without a roll-path peak; the
  /// last roll-path column before them is the strip limit on that side. Shorter roll-path gaps
  /// (laser degradation) are bridged along the quadratic.
  int roll_max_gap_columns = 32;

  // ---- Step 4: global search area ------------------------------------------------------------
  /// Height of the global search area above the roll-path stripe (px): the largest expected
  /// height of the strip surface (thickness + flutter + waves) in image rows. The default covers
  /// about 220 mm in the default installation (1.7 mm per row at 45 degrees): waves of 500
  /// I-units at 1 m wavelength are 45 mm peak to peak.
  int strip_max_height_px = 128;
  /// Rows below the roll-path stripe included in the global area (px), for very thin strips.
  int strip_below_px = 2;
  /// Columns of the global area start this far inside the strip limits (px).
  int strip_limit_margin_px = 0;
  /// The laser emitter (focus) in image coordinates (px; may lie outside the image). When set,
  /// the global area is further bounded by the two lines from the strip limits on the roll path to
  /// the focus: the strip surface lies inside the laser fan. Unset: vertical bounds at the limits.
  std::optional<ImagePoint> laser_focus_px;

  // ---- Step 5: split-and-merge linking with Akima splines -------------------------------------
  /// Iterative end-point fit threshold epsilon (px): a set of peaks is split at its farthest peak
  /// while that peak is farther than epsilon from the set's Akima spline. Also the agreement
  /// tolerance of gap filling.
  double link_epsilon_px = 1.5;
  /// Knot spacing of the Akima spline fitted to a set of peaks (in peaks).
  int link_knot_spacing = 16;
  /// Splines with fewer peaks than this are noise and are removed (stage 2).
  int min_spline_points = 24;
  /// Also remove a spline that jumps away from both neighbours while the neighbours continue each
  /// other (a spurious streak or a reflection between two stretches of stripe), if it is shorter
  /// than both of them.
  bool remove_islands = true;
  /// Gaps between two kept splines up to this many columns are filled (stage 3); longer gaps are
  /// left as gaps.
  int max_gap_columns = 160;
  /// A gap is filled only if the two sides continue each other: the straight-line extrapolation
  /// of each side's end (slope from its last 24 points within 40 columns) must meet the other side's end within this
  /// distance (px). A larger mismatch is a discontinuity of the surface (a fold, a crease, a
  /// step), left as a break rather than bridged with a wrong curve.
  double max_gap_mismatch_px = 12.0;
  /// ... but over a short gap the sides must agree more closely: the tolerance is
  /// link_epsilon_px + this * (columns from one side's end to the other's), capped at
  /// max_gap_mismatch_px (0.4: 2.7 px across a 2-column gap, 12 px from about 26 columns; the
  /// slope of an end extrapolated from a split or fading stripe is uncertain by a few tenths of
  /// a pixel per column). A step of several pixels at a strip edge is not bridged.
  double gap_mismatch_per_column_px = 0.4;
  /// Stage 4, smoothing: the stripe is a continuous curve across columns while the noise of the
  /// centre of mass is independent from column to column, so each measured row is replaced by the
  /// value at its column of the least-squares quadratic through the measured rows within +-h
  /// columns (h = this, shrunk near the ends of a piece so that the window stays centred; a
  /// Savitzky-Golay filter where every column is measured). Pieces never span a break (a gap left
  /// unfilled, a discontinuity between splines, roll path / product). A quadratic follows any
  /// curvature without bias; the cost is lateral resolution: detail narrower than about h
  /// columns is attenuated (h = 6: 13 columns, the width of about three fibres of 200 across a
  /// 1500 mm strip in the default installation, about 890 columns). Filled columns are
  /// interpolated from the smoothed rows. 0 disables the smoothing.
  int smooth_half_columns = 6;

  /// Checks every field; on failure returns false and, if `error` is not null, names the first
  /// bad field and what was expected.
  [[nodiscard]] bool validate(std::string* error = nullptr) const;
};

}  // namespace flatsight::stripe
