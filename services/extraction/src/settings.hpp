#pragma once
// The extraction service's configuration (deploy/config/extraction.yaml, every key in
// docs/configuration.md), shared by flatsight-extraction and `flatsight replay`, so that a replay
// runs the frames through the very parameters of the live service.

#include <string>
#include <vector>

#include "flatsight/pipeline/frame_processor.hpp"

namespace flatsight::extraction {

struct Settings {
  std::string calibration;
  std::string stripe_params;
  int queue_depth = 32;
  int min_surface_columns = 20;
  double min_product_height_mm = 0.2;
  double edge_smoothing = 0.5;
};

/// Reads and validates `path` (empty: every default) into `s`. `calibration_override`, when not
/// empty, replaces the file's calibration key (which is then not required). False with one line
/// per problem in `errors`, each naming the file and the key.
bool load_settings(const std::string& path, const std::string& calibration_override, Settings& s,
                   std::vector<std::string>& errors);

/// The frame processor's parameters of `s` (the stripe_params file read). False with the reason.
bool frame_processor_params(const Settings& s, pipeline::FrameProcessorParams& params, std::string* error);

}  // namespace flatsight::extraction
