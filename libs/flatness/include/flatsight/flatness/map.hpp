#pragma once
/// Flatness maps and the CSV files of the offline tools.
///
/// Heights CSV (input of `flatsight flatness`): header `stamp_ns,speed_mps,h_0,h_1,...,h_(N-1)`,
/// then one row per frame: integer stamp (ns), speed (m/s), the height of each fibre (mm). An empty
/// field or `nan` is a missing value (a missing speed sample, an invalid fibre), not an error.
///
/// Profiles CSV (output of `flatsight flatness`, input of `flatsight map`): header
/// `interval,start_m,end_m,fibre,iunits,steepness_pct`, one row per fibre per interval; an invalid
/// fibre has empty iunits and steepness fields.

#include <cstdint>
#include <iosfwd>
#include <span>
#include <string>
#include <vector>

#include "flatsight/flatness/profile.hpp"

namespace flatsight::flatness {

/// One row of a heights CSV.
struct HeightsRow {
  std::int64_t stamp_ns = 0;
  double speed_mps = 0.0;        ///< NaN when the field was missing
  std::vector<double> heights_mm;  ///< 0 where not valid
  std::vector<std::uint8_t> valid;
};

/// A whole heights CSV.
struct HeightsTable {
  int fibre_count = 0;
  std::vector<HeightsRow> rows;
};

/// Reads a heights CSV. On error returns false with `error` = "FILE:LINE:COLUMN: what" (line and
/// column from 1; column counts fields). Unparseable numbers, wrong field counts, a wrong header
/// and an unreadable file are errors.
bool read_heights_csv(const std::string& path, HeightsTable& out, std::string* error);

/// Writes the header of a profiles CSV.
void write_profiles_csv_header(std::ostream& os);
/// Writes one profile as N rows of a profiles CSV (values with 9 significant digits).
void write_profiles_csv_rows(std::ostream& os, const FlatnessProfile& profile);

/// A strip's flatness map: one row of I-units per interval.
struct FlatnessMap {
  std::string strip_id;
  int fibre_count = 0;
  std::vector<std::uint32_t> interval;
  std::vector<double> start_m, end_m;
  std::vector<double> iunits;             ///< row-major, interval x fibre; 0 where not valid
  std::vector<std::uint8_t> valid;
  std::size_t rows() const { return start_m.size(); }
};

/// Appends a profile to a map (the first profile sets the fibre count; others must match, else
/// false).
bool append_to_map(const FlatnessProfile& profile, FlatnessMap& map);

/// Reads a profiles CSV into a map. Rows of one interval must be consecutive and hold fibres
/// 0..N-1 in order. Errors as `read_heights_csv`.
bool read_profiles_csv(const std::string& path, FlatnessMap& out, std::string* error);

/// How a map is drawn.
struct MapRenderParams {
  double width_mm = 1500.0;   ///< strip width for the x axis (fibres spread evenly over it). > 0
  int plot_width_px = 900;    ///< plot area, pixels. >= 100
  int plot_height_px = 700;
  /// Colour scale limit, I-units: the scale is [-limit, +limit] (blue - white - red) when the map
  /// has negative values, else [0, limit] (white - red). 0: the 99th percentile of |value| rounded up to a
  /// "nice" number.
  double limit_iu = 0.0;
  bool validate(std::string* error) const;
};

/// Draws the heat map: x = width (mm from the left edge), y = length (m from the head, downwards),
/// colour bar in I-units, title with the strip id; invalid fibres grey. Writes a PNG. False with
/// `error` set if the map is empty or the file cannot be written (OpenCV errors are caught).
bool render_map_png(const FlatnessMap& map, const MapRenderParams& params, const std::string& path,
                    std::string* error);

}  // namespace flatsight::flatness
