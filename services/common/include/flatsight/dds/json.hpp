#pragma once
/// JSON views of the topic types, for `flatsight echo` and the web page. Frames are summarised
/// (size, format, checksum of the pixels), never dumped.

#include <nlohmann/json.hpp>

#include <flatsight/idl/FlatnessProfile.h>
#include <flatsight/idl/Frame.h>
#include <flatsight/idl/Health.h>
#include <flatsight/idl/Recorder.h>
#include <flatsight/idl/SpeedSample.h>
#include <flatsight/idl/StripEvent.h>
#include <flatsight/idl/StripProfile.h>

namespace flatsight::dds {

nlohmann::json to_json(const idl::Frame& frame);
nlohmann::json to_json(const idl::SpeedSample& sample);
nlohmann::json to_json(const idl::StripProfile& profile);
nlohmann::json to_json(const idl::FlatnessProfile& profile);
nlohmann::json to_json(const idl::StripEvent& event);
nlohmann::json to_json(const idl::RecorderCommand& command);
nlohmann::json to_json(const idl::RecorderStatus& status);
nlohmann::json to_json(const idl::Health& health);

/// Names of the enumerators, as written in the IDL.
const char* name_of(idl::HealthState state);
const char* name_of(idl::DefectClass defect);

/// Adler-32 of a byte sequence (a cheap fingerprint of frame pixels in summaries).
std::uint32_t adler32(const std::vector<std::uint8_t>& bytes);

}  // namespace flatsight::dds
