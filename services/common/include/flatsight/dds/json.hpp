#pragma once
/// JSON views of the topic types, for `flatsight echo` and the web page. Frames are summarised
/// (size, format, checksum of the pixels), never dumped.

#include <nlohmann/json.hpp>

#include <flatsight/idl/FlatnessProfile.h>
#include <flatsight/idl/Frame.h>
#include <flatsight/idl/Health.h>
#include <flatsight/idl/Recorder.h>
#include <flatsight/idl/SpeedSample.h>
#include <flatsight/idl/StripData.h>
#include <flatsight/idl/StripEvent.h>
#include <flatsight/idl/StripProfile.h>

namespace flatsight::dds {

nlohmann::json to_json(const idl::Frame& frame);
nlohmann::json to_json(const idl::SpeedSample& sample);
nlohmann::json to_json(const idl::StripProfile& profile);
nlohmann::json to_json(const idl::FlatnessProfile& profile);
nlohmann::json to_json(const idl::StripEvent& event);
nlohmann::json to_json(const idl::StripData& data);
nlohmann::json to_json(const idl::RecorderCommand& command);
nlohmann::json to_json(const idl::RecorderStatus& status);
nlohmann::json to_json(const idl::Health& health);

/// Reads back what `to_json` wrote (null, how it writes a value that is not a number, is NaN), for
/// replaying recordings made with `flatsight echo`. False with the reason in `error`, naming the
/// field: "field 'x_mm': expected an array of at most 2048 numbers".
bool from_json(const nlohmann::json& in, idl::SpeedSample& out, std::string* error);
bool from_json(const nlohmann::json& in, idl::StripProfile& out, std::string* error);

/// Names of the enumerators, as written in the IDL.
const char* name_of(idl::HealthState state);
const char* name_of(idl::DefectClass defect);

/// Adler-32 of a byte sequence (a cheap fingerprint of frame pixels in summaries).
std::uint32_t adler32(const std::vector<std::uint8_t>& bytes);

}  // namespace flatsight::dds
