#include "flatsight/dds/json.hpp"

#include <algorithm>
#include <cmath>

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

}  // namespace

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

json to_json(const idl::RecorderCommand& c) {
  return {{"command_id", c.command_id()},
          {"action", name_of(c.action())},
          {"file", c.file()},
          {"playback_rate", number(c.playback_rate())}};
}

json to_json(const idl::RecorderStatus& s) {
  return {{"command_id", s.command_id()}, {"stamp_ns", s.stamp_ns()},
          {"state", name_of(s.state())},  {"file", s.file()},
          {"frames", s.frames()},         {"bytes", s.bytes()},
          {"dropped", s.dropped()},       {"message", s.message()}};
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
