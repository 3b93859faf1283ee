#pragma once
/// Fibres across the strip: from a per-column strip profile (x_mm[], z_mm[], valid[] and the
/// tracked strip edges, as in `flatsight/strip_profiles`) to one height per fibre.
///
/// Fibre j (0..N-1, from the left edge) covers the band
///   [x_left + m + j * w, x_left + m + (j + 1) * w),  w = (x_right - x_left - 2 m) / N,
/// with m = `edge_margin_mm`. Because the band follows the tracked edges in every frame, a lateral
/// drift of the strip does not move a fibre across the surface (the paper's software tracking).
/// The fibre height is the mean height of the valid columns inside the band; a band without a
/// valid column is interpolated linearly from the nearest valid columns on both sides if they are
/// at most `max_gap_mm` apart, and is invalid otherwise.

#include <cstdint>
#include <span>
#include <string>

namespace flatsight::flatness {

/// How fibres are laid across the strip.
struct FibreLayoutParams {
  /// Number of fibres N (the paper and the plant use 200). 1..1024 (IDL MAX_FIBRES).
  int fibre_count = 200;
  /// Strip left out at each edge, mm: stripe points at the very edge are the least reliable
  /// (edge detection jitter, edge drop, laser speckle at the edge). >= 0.
  double edge_margin_mm = 10.0;
  /// Widest run of invalid columns bridged by interpolation, mm. > 0.
  double max_gap_mm = 30.0;
  /// Narrowest and widest plausible strip, mm: edges outside this make the whole frame invalid.
  double min_width_mm = 100.0;
  double max_width_mm = 2500.0;

  /// True when every field is in range; otherwise false and, if `error` is not null, one line
  /// naming the field and the expected range.
  bool validate(std::string* error) const;
};

/// One frame's strip profile, per image column (as `flatsight/strip_profiles`). Not owning.
/// `x_mm` must be non-decreasing where valid (columns increase with x); `valid[c]` != 0 means the
/// column was measured (1) or filled by linking (2).
struct ColumnProfileView {
  std::span<const float> x_mm;
  std::span<const float> z_mm;
  std::span<const std::uint8_t> valid;
  double left_edge_mm = 0.0;
  double right_edge_mm = 0.0;
};

/// Diagnostics of one resampling.
struct FibreSamplingResult {
  bool ok = false;             ///< false: edges implausible or inputs inconsistent; no fibre valid
  int fibres_valid = 0;        ///< fibres with a height (measured or interpolated)
  int fibres_interpolated = 0; ///< of which interpolated across a gap
  int fibres_invalid = 0;
  const char* error = "";      ///< why `ok` is false (static string)
};

/// Resamples one column profile into N fibre heights. `heights_mm`, `valid` and (if not empty)
/// `fibre_x_mm` must have `params.fibre_count` elements; invalid fibres get height 0 and valid 0.
/// Never throws; O(columns + N).
FibreSamplingResult sample_fibres(const ColumnProfileView& profile, const FibreLayoutParams& params,
                                  std::span<double> heights_mm, std::span<std::uint8_t> valid,
                                  std::span<float> fibre_x_mm);

}  // namespace flatsight::flatness
