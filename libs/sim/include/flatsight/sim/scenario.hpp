#pragma once
/// The scenario of the strip emulator: installation, camera, laser, strip, motion, velocimeter,
/// flatness defects, integration intervals and adverse conditions.
///
/// A scenario is a YAML file (`deploy/scenarios/*.yaml`; every key is described in
/// `docs/simulator.md`). Every key is optional and takes the default written here; unknown keys,
/// wrong types and out-of-range values are errors naming the key and the expected value.
/// `scenario_to_yaml()` writes a scenario back with every default filled in, and loading that text
/// gives the same scenario again.
///
/// Units: lengths across the strip and heights in millimetres, lengths along the strip in metres,
/// speeds in m/s, times in seconds unless the name says otherwise. Intensities are fractions of
/// the sensor's full scale (1.0 = the largest pixel value), so that a scenario renders alike in 8,
/// 12 and 16 bit.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "flatsight/geometry/camera_model.hpp"

namespace flatsight::sim {

/// Camera settings of the emulated sensor (the geometry is in `installation`).
struct CameraSettings {
  int bit_depth = 8;              ///< 8 (CV_8UC1), 12 or 16 (CV_16UC1; 12 bit uses 0..4095)
  double exposure_us = 200.0;     ///< exposure time; sets the motion blur when that is on
  double black_level = 0.02;      ///< dark offset of every pixel, fraction of full scale
  double frame_rate_hz = 40.0;    ///< frame rate of `flatsight simulate` when frames_per_m = 0
  /// > 0: `flatsight simulate` sets the frame rate from the true speed, as acquisition does:
  /// rate = speed * frames_per_m, clamped to [min_fps, max_fps].
  double frames_per_m = 0.0;
  double min_fps = 5.0;           ///< lower limit of the speed-following frame rate
  double max_fps = 250.0;         ///< upper limit of the speed-following frame rate
  int frames = 200;               ///< default number of frames of `flatsight simulate`
};

/// The laser stripe.
struct LaserSettings {
  double stripe_sigma_px = 1.2;   ///< standard deviation of the Gaussian stripe profile, pixels
  double peak = 0.7;              ///< peak of the stripe on a surface of reflectance 1, full scale
  double strip_reflectance = 1.0;       ///< mean reflectance of the strip surface
  double roll_path_reflectance = 0.55;  ///< reflectance of the roll path (background stripe)
  double reflectance_variation = 0.15;  ///< relative RMS variation of reflectance on the strip
  double reflectance_length_mm = 25.0;  ///< correlation length of that variation
};

/// The strip: size, position and the motions of the whole strip.
struct StripSettings {
  double width_mm = 1500.0;          ///< strip width, (0, 1800]
  double thickness_mm = 2.0;         ///< the strip's top surface lies this high on the rolls
  double length_m = 200.0;           ///< strip length from head to tail
  double head_gap_m = 0.5;           ///< head distance before the laser line at t = 0
  int fibres = 200;                  ///< number of fibres across the width (truth and defects)
  double lateral_offset_mm = 0.0;    ///< mean x of the strip centre line
  double lateral_drift_mm = 15.0;    ///< amplitude of the slow lateral drift of the centre line
  double lateral_drift_period_s = 30.0;  ///< period of that drift
  double flutter_mm = 0.5;           ///< amplitude of the vertical flutter of the whole strip
  double flutter_hz = 1.3;           ///< main frequency of the flutter
  double cross_tilt_mm = 0.0;        ///< right edge higher than the left by this much (rigid)
  double roughness_mm = 0.005;       ///< RMS height of the surface roughness
  double roughness_length_mm = 20.0; ///< correlation length of the roughness
};

/// The line speed: accelerate from initial_mps to max_mps, hold, decelerate to final_mps, then
/// run at final_mps. A small ripple rides on it.
struct SpeedSettings {
  double initial_mps = 0.5;
  double max_mps = 2.5;      ///< at most 200 m/min = 3.3334 m/s
  double accel_mps2 = 0.5;
  double hold_s = 120.0;
  double decel_mps2 = 0.5;
  double final_mps = 0.5;
  double ripple = 0.003;     ///< relative amplitude of a sinusoidal speed ripple
  double ripple_hz = 0.7;
};

/// The laser surface velocimeter: samples at rate_hz with Gaussian noise and dropouts.
struct VelocimeterSettings {
  double rate_hz = 100.0;
  double noise_mps = 0.002;          ///< absolute noise, standard deviation
  double noise_rel = 0.001;          ///< relative noise, standard deviation (fraction of speed)
  double dropout_probability = 0.0;  ///< probability that a dropout window is invalid
  double dropout_s = 0.25;           ///< length of a dropout window
};

/// Kinds of flatness defect, each given as a target I-unit distribution across the width.
enum class DefectType {
  kFlat,           ///< no defect: a flat strip
  kTilt,           ///< bad leveling: I-units rise linearly from one edge to the other
  kWavyEdge,       ///< long edge(s): I-units (1 - d / extent)^2 within `extent` of the edge
  kCentreBuckle,   ///< long centre: (1 - |u - 0.5| / extent)^2
  kQuarterBuckle,  ///< long quarters: the same shape at u = 0.25 and u = 0.75
  kHerringbone,    ///< uniform I-units, crests forming a chevron (phase rises with |u - 0.5|)
};

/// Which edge a tilt or wavy-edge defect concerns.
enum class Side { kLeft, kRight, kBoth };

/// One defect: a family of longitudinal waves whose per-fibre peak-to-peak height follows from
/// the target I-units: H(u) = (2 lambda / pi) sqrt(I(u) / 1e5). u = 0 at the left strip edge and
/// 1 at the right. The defects of a scenario add up (a "mix" is a list of several).
struct DefectSpec {
  DefectType type = DefectType::kCentreBuckle;
  double iunits = 20.0;          ///< peak of the target distribution, I-units, [0, 1000]
  double wavelength_mm = 1000.0; ///< wave length along the strip, [100, 20000]
  double phase_deg = 0.0;        ///< wave phase at s = 0
  double extent = 0.3;           ///< width of the defect, fraction of the strip width, (0, 1]
  Side side = Side::kBoth;       ///< tilt: the long side (kBoth = kRight); wavy edge: which edges
  double phase_gradient_deg = 0.0;  ///< extra phase from the left to the right edge (skew waves)
  double chevron_angle_deg = 30.0;  ///< herringbone: crest angle from the strip's cross direction
};

/// Integration intervals for the truth: [k * step_m, k * step_m + length_m] along the strip.
struct IntegrationSettings {
  double length_m = 2.0;     ///< interval length
  double step_m = 2.0;       ///< distance between interval starts (< length_m: overlapping)
  double sample_mm = 1.0;    ///< step of the numerical fibre-length integration
};

/// Uneven, variable stray light (stronger at the image centre, as the interference filter lets
/// through).
struct AmbientSettings {
  bool enabled = false;
  double level = 0.18;        ///< stray light at the image centre, full scale
  double edge_ratio = 0.25;   ///< level at the image corners / level at the centre
  double variation = 0.3;     ///< relative amplitude of its variation over time
  double period_s = 3.0;      ///< period of that variation
};

/// Sensor noise: read noise and shot (photon) noise.
struct NoiseSettings {
  bool enabled = false;
  double read = 0.004;        ///< read noise standard deviation, full scale
  double shot = 0.0006;       ///< shot noise: variance = shot * signal (signal in full scale)
};

/// Saturation: the laser brighter than the sensor's range (flat-topped stripe).
struct SaturationSettings {
  bool enabled = false;
  double gain = 3.0;          ///< laser peak multiplied by this
};

/// Specular reflections: fainter secondary stripes displaced from the real one.
struct SpecularSettings {
  bool enabled = false;
  int count = 2;              ///< number of secondary stripes
  double intensity = 0.4;     ///< their peak relative to the real stripe
  double offset_px = 45.0;    ///< typical row displacement from the real stripe
  double span = 0.35;         ///< typical length, fraction of the image width
};

/// Spurious bright spots (scale) and streaks (sparks).
struct SpotsSettings {
  bool enabled = false;
  double spots_per_frame = 25.0;
  double spot_radius_px = 2.5;
  double streaks_per_frame = 4.0;
  double streak_length_px = 60.0;
  double intensity = 0.8;     ///< peak, full scale
};

/// Steam/smoke haze: attenuation of the stripe in drifting clouds, and a glow around it.
struct HazeSettings {
  bool enabled = false;
  double attenuation = 0.6;   ///< largest fraction of the laser light lost in a cloud
  double glow = 0.12;         ///< peak of the scattered glow relative to the stripe peak
  double glow_sigma_px = 14.0;
  double cloud_size_mm = 350.0;
  double drift_mps = 0.4;     ///< speed at which the clouds cross the field of view
};

/// Laser degradation: weak stretches and gaps along the stripe (fixed along the laser fan).
struct DegradationSettings {
  bool enabled = false;
  int gaps = 3;
  double gap_width_mm = 25.0;
  int weak = 3;
  double weak_width_mm = 150.0;
  double weak_factor = 0.3;   ///< remaining intensity in a weak stretch
};

/// Motion blur: the stripe integrated over the exposure while the strip moves and flutters.
struct MotionBlurSettings {
  bool enabled = false;
  double exposure_us = 3000.0;  ///< replaces camera.exposure_us when enabled
  int samples = 5;              ///< sub-exposures drawn
};

/// Stray light shaped like the stripe, randomised per frame in kind, placement and strength:
/// thin line segments parallel to the stripe (scale edges, spark trails lit by the laser) at the
/// stripe's own brightness, above and below it; strong second (specular) stripes; bright blobs
/// touching the stripe. Every count is the mean of a Poisson draw per frame; every placement
/// and strength is drawn uniformly in the given range. Drawn from a random stream of its own,
/// so that switching it on leaves every other condition's pixels as they were.
struct StraySettings {
  bool enabled = false;
  double lines_per_frame = 3.0;      ///< thin segments parallel to the stripe
  double line_length_px = 150.0;     ///< mean length (drawn in [0.4, 1.6] x this)
  double line_offset_min_px = 4.0;   ///< distance from the stripe centre, drawn in [min, max]
  double line_offset_max_px = 40.0;
  double line_sigma_px = 0.6;        ///< Gaussian profile across a segment (thin)
  double line_above_fraction = 0.5;  ///< probability that a segment lies above the stripe
  double line_brightness = 1.0;      ///< peak relative to the stripe's peak there, x [0.8, 1.2]
  double line_slant_deg = 0.0;       ///< largest angle to the stripe (0: parallel)
  double line_dash_fraction = 0.0;   ///< probability that a segment is broken into dashes
  double specular_per_frame = 0.0;   ///< second stripes following the stripe at an offset
  double specular_offset_min_px = 8.0;
  double specular_offset_max_px = 40.0;
  double specular_brightness = 0.8;  ///< peak relative to the stripe, x [0.7, 1.25]
  double specular_span = 0.3;        ///< mean length, fraction of the image width
  double blobs_per_frame = 0.0;      ///< blobs centred within blob_reach_px of the stripe
  double blob_radius_px = 4.0;       ///< mean radius (drawn in [0.5, 1.5] x this)
  double blob_reach_px = 6.0;
  double blob_brightness = 1.0;      ///< peak relative to the stripe, x [0.6, 1.2]
};

/// All adverse conditions; each is off by default and can be switched on and scaled.
struct AdverseSettings {
  AmbientSettings ambient;
  NoiseSettings noise;
  SaturationSettings saturation;
  SpecularSettings specular;
  SpotsSettings spots;
  HazeSettings haze;
  DegradationSettings laser_degradation;
  MotionBlurSettings motion_blur;
  StraySettings stray;
};

/// A complete scenario.
struct Scenario {
  std::string name = "unnamed";
  std::string description;
  std::uint64_t seed = 1;        ///< default seed (the command line may override it)
  geometry::InstallationParams installation;
  CameraSettings camera;
  LaserSettings laser;
  StripSettings strip;
  SpeedSettings speed;
  VelocimeterSettings velocimeter;
  std::vector<DefectSpec> defects;  ///< empty: flat strip
  IntegrationSettings integration;
  AdverseSettings adverse;

  /// Cross-checks that single keys cannot express (strip inside the roll path, ...). Returns
  /// the first problem as "key 'a.b': expected ..., got ..." or nothing.
  std::optional<std::string> validate() const;
};

/// The outcome of loading a scenario: the scenario, or every problem found (one line each,
/// "FILE: key 'strip.width_mm': expected a number in (0, 1800], got '2500'").
struct ScenarioLoad {
  Scenario scenario;
  std::vector<std::string> errors;
  bool ok() const { return errors.empty(); }
};

/// Parses scenario YAML text; `name` stands for the file in messages. Never throws.
ScenarioLoad load_scenario_string(const std::string& text, const std::string& name);
/// Reads and parses a scenario file. Never throws.
ScenarioLoad load_scenario_file(const std::string& path);
/// The scenario as YAML with every key written (defaults filled in).
std::string scenario_to_yaml(const Scenario& scenario);

/// Names used in the YAML file.
const char* to_string(DefectType type);
const char* to_string(Side side);

}  // namespace flatsight::sim
