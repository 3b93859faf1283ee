#include "settings.hpp"

#include "flatsight/common/config.hpp"
#include "flatsight/stripe/config.hpp"

namespace flatsight::extraction {

bool load_settings(const std::string& path, const std::string& calibration_override, Settings& s,
                   std::vector<std::string>& errors) {
  auto config = path.empty() ? common::Config::empty("(defaults)") : common::Config::load_file(path);
  if (!config.error()) {
    s.calibration = config.string("calibration", s.calibration);
    s.stripe_params = config.string("stripe_params", s.stripe_params);
    s.queue_depth = static_cast<int>(config.integer("queue_depth", s.queue_depth, 1, 256));
    s.min_surface_columns =
        static_cast<int>(config.integer("min_surface_columns", s.min_surface_columns, 1, 4096));
    s.min_product_height_mm = config.number("min_product_height_mm", s.min_product_height_mm, 0.0, 100.0);
    s.edge_smoothing = config.number("edge_smoothing", s.edge_smoothing, 0.01, 1.0);
    if (!calibration_override.empty()) s.calibration = calibration_override;
    if (s.calibration.empty()) config.fail("calibration", "the path of a calibration.yaml", "nothing");
    config.reject_unknown_keys();
  }
  errors = config.errors();
  return errors.empty();
}

bool frame_processor_params(const Settings& s, pipeline::FrameProcessorParams& params, std::string* error) {
  params.min_surface_columns = s.min_surface_columns;
  params.min_product_height_mm = s.min_product_height_mm;
  params.tracking.smoothing = s.edge_smoothing;
  if (!s.stripe_params.empty() && !stripe::load_extraction_params(s.stripe_params, params.extraction, error)) {
    return false;
  }
  return params.validate(error);
}

}  // namespace flatsight::extraction
