#pragma once
/// The flatness profile of one integration interval and the enums it uses.
///
/// Conventions: fibres are indexed 0..N-1 from the strip's left edge (smallest x) to its right
/// edge; distance along the strip is in metres from the strip head (the first frame accepted after
/// `FlatnessIntegrator::begin_strip`); heights in millimetres; I-units by eq. (1) of the reference
/// paper, I = (L_j - L_ref) / L_ref * 1e5; steepness by eq. (2), S = 100 * H / lambda %.
/// Every number in a profile is finite: where a value cannot be computed it is 0 and the
/// matching validity flag / quality bit says so.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace flatsight::flatness {

/// Defect class of a profile. Same order as `flatsight::idl::DefectClass`.
enum class DefectClass : std::uint8_t {
  kFlat = 0,          ///< range of the profile below `ShapeParams::flat_range_iu`
  kTilt,              ///< bad leveling: fibre length grows steadily from one edge to the other
  kWavyEdgeLeft,      ///< long fibres at the left edge (fibre 0) only
  kWavyEdgeRight,     ///< long fibres at the right edge (fibre N-1) only
  kWavyEdgesBoth,     ///< long fibres at both edges
  kCentreBuckle,      ///< long fibres in the centre
  kQuarterBuckle,     ///< long fibres at the quarters (about 1/4 and 3/4 of the width)
  kHerringboneMixed,  ///< every fibre long alike (herringbone), or two or more defects together
  kUnknown,           ///< not enough valid fibres to say
};

/// Short lower-case name ("flat", "tilt", "wavy_edge_left", ...); never null.
const char* to_string(DefectClass defect);

/// Which fibre's length is L_ref in eq. (1).
enum class ReferenceFibre : std::uint8_t {
  kShortest,  ///< the shortest valid fibre: every I-unit value >= 0
  kCentre,    ///< the valid fibre nearest to the centre of the strip
  kMean,      ///< the mean length of the valid fibres: the profile has zero mean (default)
};

/// "shortest", "centre" or "mean"; never null.
const char* to_string(ReferenceFibre reference);
/// Parses "shortest", "centre" (also "center") or "mean"; false (and `out` untouched) otherwise.
bool parse_reference(std::string_view text, ReferenceFibre* out);

/// Bits of `ProfileQuality::flags`; same values as the QUALITY_* constants of the IDL.
namespace quality_flags {
inline constexpr std::uint32_t kSpeedMissing = 1;        ///< speed absent, not finite, too high
inline constexpr std::uint32_t kSpeedNonPositive = 2;    ///< speed zero (used) or negative (rejected)
inline constexpr std::uint32_t kTimeBackwards = 4;       ///< a frame or speed stamp went backwards
inline constexpr std::uint32_t kFrameGap = 8;            ///< frames missing in the sequence
inline constexpr std::uint32_t kFibresInterpolated = 16; ///< short gaps in fibres interpolated
inline constexpr std::uint32_t kFibresInvalid = 32;      ///< some fibres without a valid length
inline constexpr std::uint32_t kIntervalInvalid = 64;    ///< the profile as a whole is not usable
/// The strip's head was not measured (the integration joined the strip under way, e.g. restarted
/// in its middle): start_m / end_m count from where it joined, not from the head. The I-units
/// are those of the interval, as usable as its other bits say.
inline constexpr std::uint32_t kHeadMissed = 128;
}  // namespace quality_flags

/// What went into a profile and what went wrong, counted over the frames of its interval.
struct ProfileQuality {
  std::uint32_t flags = 0;                   ///< `quality_flags` bits
  std::uint32_t frames = 0;                  ///< frames whose samples entered the interval
  std::uint32_t frames_missing = 0;          ///< frames absent from the sequence (seq gaps)
  std::uint32_t frames_rejected = 0;         ///< frames dropped: stamp not after the previous one
  std::uint32_t frames_standstill = 0;       ///< frames dropped: the strip had not moved
  std::uint32_t speed_samples_rejected = 0;  ///< NaN/inf, negative, above max, stamp backwards
  std::uint32_t frames_speed_missing = 0;    ///< frames without a usable speed (held or none)
  std::uint32_t frames_speed_zero = 0;       ///< frames at which the interpolated speed was 0
  std::uint32_t holes = 0;                   ///< stretches left out of every fibre (see coverage)
  std::uint32_t points_interpolated = 0;     ///< fibre samples bridged by interpolation
  std::uint32_t points_despiked = 0;         ///< fibre samples left out as false points in time
  std::uint32_t fibres_invalid = 0;          ///< fibres without a valid length
  double coverage = 0.0;                     ///< fraction of the interval's length integrated
  double fibre_valid_fraction = 0.0;         ///< valid fibres / N
  bool usable = false;  ///< coverage and valid fibres above their minimum; false sets kIntervalInvalid
};

/// The flatness of one integration interval.
struct FlatnessProfile {
  std::string strip_id;              ///< as given to `begin_strip`
  std::uint32_t interval = 0;        ///< index within the strip, from 0
  double start_m = 0.0;              ///< interval along the strip, m from the head (the first one: from where every fibre was measured)
  double end_m = 0.0;
  std::int64_t start_stamp_ns = 0;   ///< time at which start_m / end_m passed the laser line
  std::int64_t end_stamp_ns = 0;     ///< (interpolated between frames)
  ReferenceFibre reference = ReferenceFibre::kMean;
  std::int32_t reference_fibre = -1;  ///< index of the reference fibre; -1 for kMean
  double reference_length_m = 0.0;   ///< L_ref over the integrated part of the interval
  double integrated_length_m = 0.0;  ///< the flat length the fibres were integrated over

  std::vector<float> fibre_x_mm;       ///< mean fibre position across the roll path (world x);
                                       ///< empty when the frames carried no positions
  std::vector<double> length_m;        ///< eq. (9) fibre lengths over the integrated part
  std::vector<double> iunits;          ///< eq. (1); 0 where not valid
  std::vector<double> steepness_pct;   ///< eq. (2); 0 where not valid or no wave
  std::vector<double> wave_height_mm;  ///< H: peak-to-peak of the fibre's detrended trace
  std::vector<double> wavelength_m;    ///< lambda from the trace's crossings (0: none found)
  std::vector<std::uint8_t> fibre_valid;  ///< 1 valid, 0 not

  std::vector<double> zone_iunits;         ///< mean I-units of the valid fibres in each zone
  std::vector<double> shape_coefficients;  ///< Legendre terms on the normalised width, I-units at
                                           ///< the right edge: [0] tilt P1, [1] bending P2,
                                           ///< [2] cubic P3, [3] quarter P4, ...
  double shape_residual_iu = 0.0;          ///< RMS of the profile minus its polynomial fit
  DefectClass defect = DefectClass::kUnknown;
  double defect_score = 0.0;     ///< fraction of the profile's variance the basic shapes explain, [0, 1]
  double max_iunits = 0.0;       ///< largest valid I-units value
  double range_iunits = 0.0;     ///< max - min of the valid values (independent of the reference)
  /// RMS of the rigid vertical motion of the strip removed over the interval, mm (0: none was
  /// removed; see IntegrationParams::rigid_motion_compensation) and the flat fibres it came from.
  double rigid_motion_mm = 0.0;
  std::uint32_t rigid_reference_fibres = 0;

  ProfileQuality quality;
};

}  // namespace flatsight::flatness
