#include "flatsight/dds/json.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace flatsight::dds {

using nlohmann::json;

namespace {

// JSON has no NaN: a value that is not a number is written as null, never as a number.
json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

template <typename T>
json numbers(const std::vector<T>& values) {
  json out = json::array();
  for (const auto& v : values) out.push_back(number(static_cast<double>(v)));
  return out;
}

json bytes(const std::vector<std::uint8_t>& values) {
  json out = json::array();
  for (auto v : values) out.push_back(static_cast<int>(v));
  return out;
}

const char* name_of(idl::PixelFormat f) { return f == idl::PixelFormat::MONO8 ? "MONO8" : "MONO16"; }
const char* name_of(idl::FrameEncoding e) { return e == idl::FrameEncoding::RAW ? "RAW" : "ZLIB"; }
const char* name_of(idl::StripEventKind k) { return k == idl::StripEventKind::HEAD_IN ? "HEAD_IN" : "TAIL_OUT"; }

const char* name_of(idl::RecorderAction a) {
  switch (a) {
    case idl::RecorderAction::START_RECORDING: return "START_RECORDING";
    case idl::RecorderAction::STOP_RECORDING: return "STOP_RECORDING";
    case idl::RecorderAction::START_PLAYBACK: return "START_PLAYBACK";
    case idl::RecorderAction::STOP_PLAYBACK: return "STOP_PLAYBACK";
    case idl::RecorderAction::QUERY: return "QUERY";
    case idl::RecorderAction::SPLIT_RECORDING: return "SPLIT_RECORDING";
  }
  return "?";
}

const char* name_of(idl::RecorderState s) {
  switch (s) {
    case idl::RecorderState::IDLE: return "IDLE";
    case idl::RecorderState::RECORDING: return "RECORDING";
    case idl::RecorderState::PLAYING: return "PLAYING";
    case idl::RecorderState::FAILED: return "FAILED";
  }
  return "?";
}

/// The fields of one JSON object, read with their types checked; a bad field throws Bad.
struct Bad : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Fields {
 public:
  explicit Fields(const json& object) : object_(object) {
    if (!object.is_object()) throw Bad("not a JSON object");
  }
  const json& field(const char* key) const {
    const auto it = object_.find(key);
    if (it == object_.end()) throw Bad(std::string("field '") + key + "': missing");
    return *it;
  }
  double number(const char* key) const {
    const json& v = field(key);
    if (v.is_null()) return std::numeric_limits<double>::quiet_NaN();
    if (!v.is_number()) fail(key, "a number");
    return v.get<double>();
  }
  float single(const char* key) const { return static_cast<float>(number(key)); }
  template <typename T>
  T integer(const char* key) const {
    const json& v = field(key);
    if (!v.is_number_integer()) fail(key, "an integer");
    return v.get<T>();
  }
  bool boolean(const char* key) const {
    const json& v = field(key);
    if (!v.is_boolean()) fail(key, "true or false");
    return v.get<bool>();
  }
  std::string text(const char* key) const {
    const json& v = field(key);
    if (!v.is_string()) fail(key, "a string");
    return v.get<std::string>();
  }
  std::vector<float> floats(const char* key, std::size_t max) const {
    const json& v = field(key);
    const char* expected = "an array of at most 2048 numbers";
    if (!v.is_array() || v.size() > max) fail(key, expected);
    std::vector<float> out;
    out.reserve(v.size());
    for (const auto& x : v) {
      if (!x.is_null() && !x.is_number()) fail(key, expected);
      out.push_back(x.is_null() ? std::numeric_limits<float>::quiet_NaN() : static_cast<float>(x.get<double>()));
    }
    return out;
  }
  std::vector<std::uint8_t> bytes(const char* key, std::size_t max) const {
    const json& v = field(key);
    const char* expected = "an array of at most 2048 integers 0-255";
    if (!v.is_array() || v.size() > max) fail(key, expected);
    std::vector<std::uint8_t> out;
    out.reserve(v.size());
    for (const auto& x : v) {
      if (!x.is_number_integer() || x.get<std::int64_t>() < 0 || x.get<std::int64_t>() > 255) fail(key, expected);
      out.push_back(static_cast<std::uint8_t>(x.get<int>()));
    }
    return out;
  }
  [[noreturn]] static void fail(const char* key, const char* expected) {
    throw Bad(std::string("field '") + key + "': expected " + expected);
  }

 private:
  const json& object_;
};

template <typename F>
bool read_fields(const json& in, std::string* error, F&& read) {
  try {
    read(Fields(in));
    return true;
  } catch (const Bad& e) {
    if (error != nullptr) *error = e.what();
  } catch (const json::exception& e) {  // a number out of its type's range
    if (error != nullptr) *error = e.what();
  }
  return false;
}

}  // namespace

bool from_json(const json& in, idl::SpeedSample& s, std::string* error) {
  return read_fields(in, error, [&](const Fields& f) {
    s.seq(f.integer<std::uint64_t>("seq"));
    s.stamp_ns(f.integer<std::int64_t>("stamp_ns"));
    s.speed_mps(f.number("speed_mps"));
    s.valid(f.boolean("valid"));
    s.source(eprosima::fastrtps::fixed_string<64>(f.text("source")));
  });
}

bool from_json(const json& in, idl::StripProfile& p, std::string* error) {
  return read_fields(in, error, [&](const Fields& f) {
    p.frame_seq(f.integer<std::uint64_t>("frame_seq"));
    p.stamp_ns(f.integer<std::int64_t>("stamp_ns"));
    p.x_mm(f.floats("x_mm", idl::PROFILE_MAX_POINTS));
    p.z_mm(f.floats("z_mm", idl::PROFILE_MAX_POINTS));
    p.valid(f.bytes("valid", idl::PROFILE_MAX_POINTS));
    if (p.x_mm().size() != p.valid().size() || p.z_mm().size() != p.valid().size()) {
      Fields::fail("valid", "as many entries as x_mm and z_mm");
    }
    p.strip_present(f.boolean("strip_present"));
    p.left_edge_mm(f.single("left_edge_mm"));
    p.right_edge_mm(f.single("right_edge_mm"));
    p.quality(f.single("quality"));
    p.columns_found(f.integer<std::uint32_t>("columns_found"));
    p.gaps_filled(f.integer<std::uint32_t>("gaps_filled"));
    p.splines_removed(f.integer<std::uint32_t>("splines_removed"));
    p.residual_px(f.single("residual_px"));
    p.processing_us(f.single("processing_us"));
  });
}

const char* name_of(idl::HealthState s) {
  switch (s) {
    case idl::HealthState::STARTING: return "STARTING";
    case idl::HealthState::OK: return "OK";
    case idl::HealthState::WARNING: return "WARNING";
    case idl::HealthState::ERROR: return "ERROR";
    case idl::HealthState::STOPPING: return "STOPPING";
  }
  return "?";
}

const char* name_of(idl::DefectClass d) {
  switch (d) {
    case idl::DefectClass::FLAT: return "FLAT";
    case idl::DefectClass::TILT: return "TILT";
    case idl::DefectClass::WAVY_EDGE_LEFT: return "WAVY_EDGE_LEFT";
    case idl::DefectClass::WAVY_EDGE_RIGHT: return "WAVY_EDGE_RIGHT";
    case idl::DefectClass::WAVY_EDGES_BOTH: return "WAVY_EDGES_BOTH";
    case idl::DefectClass::CENTRE_BUCKLE: return "CENTRE_BUCKLE";
    case idl::DefectClass::QUARTER_BUCKLE: return "QUARTER_BUCKLE";
    case idl::DefectClass::HERRINGBONE_MIXED: return "HERRINGBONE_MIXED";
    case idl::DefectClass::UNKNOWN: return "UNKNOWN";
  }
  return "?";
}

std::uint32_t adler32(const std::vector<std::uint8_t>& data) {
  std::uint32_t a = 1, b = 0;
  for (auto byte : data) {
    a = (a + byte) % 65521;
    b = (b + a) % 65521;
  }
  return (b << 16) | a;
}

json to_json(const idl::Frame& f) {
  return {{"seq", f.seq()},
          {"stamp_ns", f.stamp_ns()},
          {"width", f.width()},
          {"height", f.height()},
          {"step", f.step()},
          {"bits_per_pixel", f.bits_per_pixel()},
          {"pixel_format", name_of(f.pixel_format())},
          {"encoding", name_of(f.encoding())},
          {"exposure_us", number(f.exposure_us())},
          {"rate_hz", number(f.rate_hz())},
          {"source", f.source()},
          {"pixels_bytes", f.pixels().size()},
          {"pixels_adler32", adler32(f.pixels())}};
}

json to_json(const idl::SpeedSample& s) {
  return {{"seq", s.seq()},
          {"stamp_ns", s.stamp_ns()},
          {"speed_mps", number(s.speed_mps())},
          {"valid", s.valid()},
          {"source", s.source()}};
}

json to_json(const idl::StripProfile& p) {
  return {{"frame_seq", p.frame_seq()},
          {"stamp_ns", p.stamp_ns()},
          {"x_mm", numbers(p.x_mm())},
          {"z_mm", numbers(p.z_mm())},
          {"valid", bytes(p.valid())},
          {"strip_present", p.strip_present()},
          {"left_edge_mm", number(p.left_edge_mm())},
          {"right_edge_mm", number(p.right_edge_mm())},
          {"quality", number(p.quality())},
          {"columns_found", p.columns_found()},
          {"gaps_filled", p.gaps_filled()},
          {"splines_removed", p.splines_removed()},
          {"residual_px", number(p.residual_px())},
          {"processing_us", number(p.processing_us())}};
}

json to_json(const idl::FlatnessProfile& p) {
  return {{"strip_id", p.strip_id()},
          {"interval", p.interval()},
          {"start_m", number(p.start_m())},
          {"end_m", number(p.end_m())},
          {"start_stamp_ns", p.start_stamp_ns()},
          {"end_stamp_ns", p.end_stamp_ns()},
          {"frames", p.frames()},
          {"fibre_x_mm", numbers(p.fibre_x_mm())},
          {"iunits", numbers(p.iunits())},
          {"steepness_pct", numbers(p.steepness_pct())},
          {"fibre_valid", bytes(p.fibre_valid())},
          {"zone_iunits", numbers(p.zone_iunits())},
          {"shape_coefficients", numbers(p.shape_coefficients())},
          {"defect", name_of(p.defect())},
          {"max_iunits", number(p.max_iunits())},
          {"quality_flags", p.quality_flags()},
          {"quality", number(p.quality())},
          {"coverage", number(p.coverage())},
          {"points_interpolated", p.points_interpolated()},
          {"points_despiked", p.points_despiked()},
          {"fibres_invalid", p.fibres_invalid()},
          {"rigid_motion_mm", number(p.rigid_motion_mm())},
          {"rigid_reference_fibres", p.rigid_reference_fibres()},
          {"defect_score", number(p.defect_score())}};
}

json to_json(const idl::StripEvent& e) {
  return {{"kind", name_of(e.kind())},
          {"strip_id", e.strip_id()},
          {"stamp_ns", e.stamp_ns()},
          {"length_m", number(e.length_m())},
          {"width_mm", number(e.width_mm())},
          {"intervals", e.intervals()},
          {"mean_abs_iunits", number(e.mean_abs_iunits())},
          {"max_iunits", number(e.max_iunits())},
          {"map_rows", e.map_rows()},
          {"map_cols", e.map_cols()},
          {"map_cells", e.map_iunits().size()}};
}

json to_json(const idl::StripData& d) {
  return {{"seq", d.seq()},
          {"stamp_ns", d.stamp_ns()},
          {"strip_id", d.strip_id()},
          {"width_mm", number(d.width_mm())},
          {"thickness_mm", number(d.thickness_mm())},
          {"origin", d.origin()}};
}

json to_json(const idl::RecorderCommand& c) {
  return {{"command_id", c.command_id()},
          {"action", name_of(c.action())},
          {"file", c.file()},
          {"playback_rate", number(c.playback_rate())},
          {"origin", c.origin()},
          {"name", c.name()},
          {"topics", c.topics()},
          {"reason", c.reason() == idl::RecorderReason::REASON_PLC ? "REASON_PLC" : "REASON_COMMAND"}};
}

json to_json(const idl::RecorderStatus& s) {
  return {{"command_id", s.command_id()}, {"stamp_ns", s.stamp_ns()},
          {"state", name_of(s.state())},  {"file", s.file()},
          {"frames", s.frames()},         {"bytes", s.bytes()},
          {"dropped", s.dropped()},       {"message", s.message()},
          {"command_refused", s.command_refused()},
          {"mode", s.mode()},
          {"name", s.name()},
          {"topics", s.topics()},
          {"part", s.part()},
          {"messages", s.messages()},
          {"frames_zlib", s.frames_zlib()},
          {"frames_raw", s.frames_raw()},
          {"compression_ratio", number(s.compression_ratio())},
          {"duration_s", number(s.duration_s())},
          {"free_disk_bytes", s.free_disk_bytes()},
          {"last_error", s.last_error()},
          {"files", s.files()},
          {"pre_trigger_s", number(s.pre_trigger_s())}};
}

json to_json(const idl::Health& h) {
  json counters = json::object();
  const auto n = std::min(h.counter_names().size(), h.counter_values().size());
  for (std::size_t i = 0; i < n; ++i) counters[h.counter_names()[i].to_string()] = h.counter_values()[i];
  return {{"service", h.service()},
          {"host", h.host()},
          {"pid", h.pid()},
          {"stamp_ns", h.stamp_ns()},
          {"state", name_of(h.state())},
          {"message", h.message()},
          {"counters", counters},
          {"processing_p50_us", number(h.processing_p50_us())},
          {"processing_p99_us", number(h.processing_p99_us())},
          {"latency_p50_us", number(h.latency_p50_us())},
          {"latency_p99_us", number(h.latency_p99_us())}};
}

}  // namespace flatsight::dds
