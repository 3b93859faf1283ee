#include "flatsight/dds/topic_types.hpp"

#include "flatsight/dds/topics.hpp"
#include "idl_texts.inc"  // kIdlTexts: {file name, text} of every IDL file of idl/, made by CMake

namespace flatsight::dds {

const std::vector<TopicType>& topic_types() {
  static const std::vector<TopicType> table = {
      {kFramesTopic, "flatsight::idl::Frame", "Frame.idl"},
      {kSpeedTopic, "flatsight::idl::SpeedSample", "SpeedSample.idl"},
      {kStripProfilesTopic, "flatsight::idl::StripProfile", "StripProfile.idl"},
      {kFlatnessProfilesTopic, "flatsight::idl::FlatnessProfile", "FlatnessProfile.idl"},
      {kStripEventsTopic, "flatsight::idl::StripEvent", "StripEvent.idl"},
      {kStripDataTopic, "flatsight::idl::StripData", "StripData.idl"},
      {kRecorderCommandTopic, "flatsight::idl::RecorderCommand", "Recorder.idl"},
      {kRecorderStatusTopic, "flatsight::idl::RecorderStatus", "Recorder.idl"},
      {kHealthTopic, "flatsight::idl::Health", "Health.idl"},
  };
  return table;
}

const TopicType* topic_type_of(std::string_view topic) {
  for (const TopicType& t : topic_types()) {
    if (t.topic == topic) return &t;
  }
  return nullptr;
}

std::string_view idl_text(std::string_view idl_file) {
  for (const auto& [file, text] : kIdlTexts) {
    if (file == idl_file) return text;
  }
  return {};
}

}  // namespace flatsight::dds
