#pragma once
/// The whole measurement chain on the strip emulator, in one process, through the same library
/// code the services run (FrameProcessor, StripIntegrator), compared with the emulator's truth.
/// Used by `flatsight chain`, the accuracy protocol (bench/accuracy) and the tests.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "flatsight/pipeline/frame_processor.hpp"
#include "flatsight/pipeline/strip_integrator.hpp"
#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/scenario.hpp"

namespace flatsight::pipeline {

struct EmulatedRunParams {
  FrameProcessorParams processing;
  StripIntegratorParams integration;  ///< integration.laser_tan is set from the installation
  /// Frames to run; 0: until the strip's tail has passed (or max_frames).
  int frames = 0;
  int max_frames = 20000;
  /// Frames per metre of strip (the acquisition's speed-following rate); 0: the scenario's camera.
  double frames_per_m = 20.0;
  double min_fps = 5.0, max_fps = 250.0;
  /// Profiles whose start lies within this distance of the strip head are not compared (the
  /// head is detected a few frames late, and the first interval is cut short by it).
  double skip_head_m = 0.0;
  /// Without a roll path in `processing.extraction`, characterise it first from frames of the
  /// same installation with no strip (as a site does off line), instead of whole-image search.
  bool characterise_roll_path = true;
  /// The look-up table of the scenario's installation, when the caller already has it (several
  /// runs on one installation); null: built from the emulator's camera (about 1 s).
  const geometry::LaserPlaneLut* lut = nullptr;
};

/// One fibre of one profile compared with the truth.
struct FibreError {
  std::uint32_t interval = 0;
  int fibre = 0;
  double x_rel_mm = 0.0;      ///< position from the strip centre line
  double measured_iu = 0.0;   ///< relative to the mean of the valid fibres
  double truth_iu = 0.0;      ///< truth interpolated at x_rel, relative to the same mean
  double error_iu = 0.0;
};

struct EmulatedRunResult {
  bool ok = false;
  std::string message;
  int frames = 0;
  double mean_extraction_us = 0.0;   ///< FrameProcessor::process per frame
  double max_extraction_us = 0.0;
  double mean_integration_us = 0.0;  ///< StripIntegrator::add_profile per frame
  std::vector<flatness::FlatnessProfile> profiles;
  std::vector<sim::IntervalTruth> truths;  ///< truth of each profile's interval (same order)
  std::vector<FibreError> errors;          ///< every valid fibre of every compared profile
  std::vector<StripEventData> events;
  std::optional<stripe::RollPath> roll_path;  ///< the characterisation used, if any
};

/// The roll-path characterisation of the scenario's installation: `frames` frames of the same
/// scenario with the strip taken away (adverse conditions included), through stripe::fit_roll_path.
stripe::RollPathFit characterise_roll_path(const sim::Scenario& scenario, std::uint64_t seed,
                                           const stripe::ExtractionParams& params, int frames = 5);

/// Runs the chain. `progress` (may be empty) is called every 50 frames with (frame, frames or -1).
/// Never throws: failures are in result.ok / result.message.
EmulatedRunResult run_emulated(const sim::Scenario& scenario, std::uint64_t seed,
                               const EmulatedRunParams& params,
                               const std::function<void(int, int)>& progress = {});

/// The defect class the scenario puts on the strip, as the shape analysis should name it: no
/// defect -> flat; one kind -> its class (a wavy edge by its side); several kinds -> herringbone
/// or mixed.
flatness::DefectClass scenario_defect_class(const sim::Scenario& scenario);

}  // namespace flatsight::pipeline
