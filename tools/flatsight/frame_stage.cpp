#include "frame_stage.hpp"

#include <opencv2/core.hpp>

#include "flatsight/geometry/calibration_file.hpp"
#include "mapping.hpp"
#include "settings.hpp"

namespace flatsight::tools {

namespace {

class ServiceFrameStage final : public FrameStage {
 public:
  ServiceFrameStage(pipeline::FrameProcessorParams params, geometry::LaserPlaneLut lut, std::string calibration)
      : processor_(std::move(params), std::move(lut)), calibration_(std::move(calibration)) {}

  const char* process(const idl::Frame& frame, idl::StripProfile& out) override {
    const auto defect = extraction::decode_frame(frame, processor_.lut().width(), processor_.lut().height(),
                                                 storage_, image_);
    if (defect != extraction::FrameDefect::kNone) return extraction::to_string(defect);
    if (!processor_.process(image_, frame.seq(), frame.stamp_ns(), profile_)) return "rejected";
    extraction::to_idl(profile_, out);
    return nullptr;
  }

  std::string calibration() const override { return calibration_; }

 private:
  pipeline::FrameProcessor processor_;
  std::string calibration_;
  std::vector<std::uint8_t> storage_;
  cv::Mat image_;
  pipeline::StripProfileData profile_;
};

}  // namespace

std::unique_ptr<FrameStage> FrameStage::create(const std::string& config, const std::string& calibration,
                                               std::string* error) {
  extraction::Settings settings;
  std::vector<std::string> errors;
  if (!extraction::load_settings(config, calibration, settings, errors)) {
    std::string all;
    for (const auto& e : errors) all += (all.empty() ? "" : "\n") + e;
    if (error != nullptr) *error = all;
    return nullptr;
  }
  pipeline::FrameProcessorParams params;
  if (!extraction::frame_processor_params(settings, params, error)) return nullptr;
  try {
    auto lut = geometry::LaserPlaneLut::build(geometry::read_calibration(settings.calibration).model);
    return std::make_unique<ServiceFrameStage>(std::move(params), std::move(lut), settings.calibration);
  } catch (const std::exception& e) {
    if (error != nullptr) *error = e.what();
    return nullptr;
  }
}

}  // namespace flatsight::tools
