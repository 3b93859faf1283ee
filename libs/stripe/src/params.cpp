#include <cmath>

#include "flatsight/stripe/params.hpp"
#include "flatsight/stripe/result.hpp"

namespace flatsight::stripe {

namespace {

bool fail(std::string* error, const std::string& what) {
  if (error) *error = what;
  return false;
}

}  // namespace

bool ExtractionParams::validate(std::string* error) const {
  auto finite = [](double v) { return std::isfinite(v); };
  if (!finite(white_level) || white_level < 0.0 || white_level > 65535.0)
    return fail(error, "white_level: expected 0 (full range of the pixel type) or a grey level up to 65535");
  if (peak_half_window_px < 1 || peak_half_window_px > 32)
    return fail(error, "peak_half_window_px: expected an integer in [1, 32]");
  if (refine_iterations < 0 || refine_iterations > 10)
    return fail(error, "refine_iterations: expected an integer in [0, 10]");
  if (background_outer_px <= peak_half_window_px || background_outer_px > 256)
    return fail(error, "background_outer_px: expected an integer greater than peak_half_window_px and at most 256");
  if (!finite(min_contrast) || min_contrast <= 0.0 || min_contrast > 1.0)
    return fail(error, "min_contrast: expected a fraction of white_level in (0, 1]");
  if (!finite(min_contrast_sigma) || min_contrast_sigma < 0.0 || min_contrast_sigma > 100.0)
    return fail(error, "min_contrast_sigma: expected a number in [0, 100]");
  if (!finite(side_contrast_fraction) || side_contrast_fraction < 0.0 || side_contrast_fraction > 1.0)
    return fail(error, "side_contrast_fraction: expected a number in [0, 1]");
  if (!finite(thin_line_sigma_px) || thin_line_sigma_px < 0.0 || thin_line_sigma_px > 32.0)
    return fail(error, "thin_line_sigma_px: expected a number of px in [0, 32]");
  if (!finite(wide_peak_ratio) || (wide_peak_ratio != 0.0 && (wide_peak_ratio < 1.0 || wide_peak_ratio > 10.0)))
    return fail(error, "wide_peak_ratio: expected 0 (off) or a number in [1, 10]");
  if (roll_path && (!finite(roll_path->a) || !finite(roll_path->b) || !finite(roll_path->c)))
    return fail(error, "roll_path: expected finite coefficients a, b, c");
  if (roll_search_half_px < 1 || roll_search_half_px > 256)
    return fail(error, "roll_search_half_px: expected an integer in [1, 256]");
  if (!finite(roll_search_growth) || roll_search_growth < 0.0 || roll_search_growth > 16.0)
    return fail(error, "roll_search_growth: expected a number of px per column in [0, 16]");
  if (roll_search_max_half_px < roll_search_half_px || roll_search_max_half_px > 1024)
    return fail(error, "roll_search_max_half_px: expected an integer in [roll_search_half_px, 1024]");
  if (!finite(roll_tolerance_px) || roll_tolerance_px <= 0.0 || roll_tolerance_px > 256.0)
    return fail(error, "roll_tolerance_px: expected a number in (0, 256]");
  if (roll_max_gap_columns < 0 || roll_max_gap_columns > 4096)
    return fail(error, "roll_max_gap_columns: expected an integer in [0, 4096]");
  if (strip_max_height_px < 1 || strip_max_height_px > 65535)
    return fail(error, "strip_max_height_px: expected an integer in [1, 65535]");
  if (strip_below_px < 0 || strip_below_px > 1024)
    return fail(error, "strip_below_px: expected an integer in [0, 1024]");
  if (strip_limit_margin_px < 0 || strip_limit_margin_px > 1024)
    return fail(error, "strip_limit_margin_px: expected an integer in [0, 1024]");
  if (laser_focus_px && (!finite(laser_focus_px->x) || !finite(laser_focus_px->y)))
    return fail(error, "laser_focus_px: expected finite x and y");
  if (!finite(link_epsilon_px) || link_epsilon_px <= 0.0 || link_epsilon_px > 100.0)
    return fail(error, "link_epsilon_px: expected a number in (0, 100]");
  if (link_knot_spacing < 2 || link_knot_spacing > 1024)
    return fail(error, "link_knot_spacing: expected an integer in [2, 1024]");
  if (min_spline_points < 1 || min_spline_points > 65535)
    return fail(error, "min_spline_points: expected an integer in [1, 65535]");
  if (max_gap_columns < 0 || max_gap_columns > 65535)
    return fail(error, "max_gap_columns: expected an integer in [0, 65535]");
  if (!finite(max_gap_mismatch_px) || max_gap_mismatch_px < 0.0)
    return fail(error, "max_gap_mismatch_px: expected a non-negative number");
  if (!finite(gap_mismatch_per_column_px) || gap_mismatch_per_column_px < 0.0)
    return fail(error, "gap_mismatch_per_column_px: expected a non-negative number");
  if (smooth_half_columns < 0 || smooth_half_columns > 64)
    return fail(error, "smooth_half_columns: expected an integer in [0, 64]");
  return true;
}

const char* to_string(ExtractionStatus status) {
  switch (status) {
    case ExtractionStatus::kOk: return "ok";
    case ExtractionStatus::kNoStrip: return "no_strip";
    case ExtractionStatus::kNoStripe: return "no_stripe";
    case ExtractionStatus::kBadImage: return "bad_image";
    case ExtractionStatus::kBadParams: return "bad_params";
    case ExtractionStatus::kInternalError: return "internal_error";
  }
  return "unknown";
}

int ExtractionResult::columns_reported() const {
  int n = 0;
  for (const StripePoint& p : points) n += p.state != PointState::kNone ? 1 : 0;
  return n;
}

}  // namespace flatsight::stripe
