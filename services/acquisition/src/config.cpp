#include "flatsight/acquisition/config.hpp"

#include <cstdint>
#include <filesystem>

#include "flatsight/common/config.hpp"
#include "flatsight/dds/recording_player.hpp"

namespace flatsight::acquisition {

namespace {
std::string resolve(const std::string& path, const std::string& base_dir) {
  if (path.empty()) return path;
  std::filesystem::path p(path);
  if (p.is_absolute() || base_dir.empty()) return path;
  return (std::filesystem::path(base_dir) / p).lexically_normal().string();
}
}  // namespace

ConfigLoad load_config(const common::Config& root, const std::string& base_dir) {
  ConfigLoad out;
  AcquisitionConfig& c = out.config;
  c.file = root.name();

  const auto emulator = root.section("emulator");
  c.emulator.scenario_file = emulator.string("scenario", "");
  c.emulator.seed = static_cast<std::uint64_t>(emulator.integer("seed", 1, 0, INT64_MAX));
  c.emulator.clock_file = emulator.string("clock_file", "");
  if (!c.emulator.clock_file.empty()) c.emulator.clock_file = resolve(c.emulator.clock_file, base_dir);

  const auto camera = root.section("camera");
  auto& cam = c.camera;
  cam.source = camera.choice("source", cam.source, {"emulator", "aravis", "video", "recording"});
  cam.frames_per_m = camera.number("frames_per_m", cam.frames_per_m, 0.0, 10000.0);
  cam.rate_hz = camera.number("rate_hz", cam.rate_hz, 0.01, 100000.0);
  cam.min_rate_hz = camera.number("min_rate_hz", cam.min_rate_hz, 0.01, 100000.0);
  cam.max_rate_hz = camera.number("max_rate_hz", cam.max_rate_hz, 0.01, 100000.0);
  cam.rate_tolerance = camera.number("rate_tolerance", cam.rate_tolerance, 0.0, 1.0);
  cam.grab_timeout_ms = static_cast<int>(camera.integer("grab_timeout_ms", cam.grab_timeout_ms, 10, 60000));
  cam.lost_after_s = camera.number("lost_after_s", cam.lost_after_s, 0.1, 3600.0);
  cam.reconnect_initial_s = camera.number("reconnect_initial_s", cam.reconnect_initial_s, 0.01, 3600.0);
  cam.reconnect_max_s = camera.number("reconnect_max_s", cam.reconnect_max_s, 0.01, 3600.0);
  if (cam.min_rate_hz > cam.max_rate_hz) {
    camera.fail("min_rate_hz", "a rate not above camera.max_rate_hz (" + std::to_string(cam.max_rate_hz) + ")",
                "'" + std::to_string(cam.min_rate_hz) + "'");
  }
  if (cam.reconnect_initial_s > cam.reconnect_max_s) {
    camera.fail("reconnect_initial_s", "a delay not above camera.reconnect_max_s",
                "'" + std::to_string(cam.reconnect_initial_s) + "'");
  }

  const auto aravis = camera.section("aravis");
  cam.aravis.device = aravis.string("device", "");
  cam.aravis.pixel_format = aravis.choice("pixel_format", "", {"", "Mono8", "Mono10", "Mono12", "Mono16"});
  cam.aravis.exposure_us = aravis.number("exposure_us", 0.0, 0.0, 10e6);
  cam.aravis.buffers = static_cast<int>(aravis.integer("buffers", cam.aravis.buffers, 2, 256));
  cam.aravis.packet_size = static_cast<int>(aravis.integer("packet_size", 0, 0, 65535));

  const auto video = camera.section("video");
  cam.video.device = video.string("device", cam.video.device);
  cam.video.loop = video.boolean("loop", cam.video.loop);
  cam.video.bits_per_pixel = static_cast<int>(video.integer("bits_per_pixel", 8, 8, 16));
  if (cam.source == "video" && !cam.video.device.empty() &&
      cam.video.device.find_first_not_of("0123456789") != std::string::npos &&
      cam.video.device.find("://") == std::string::npos) {
    cam.video.device = resolve(cam.video.device, base_dir);
  }

  const auto recording = camera.section("recording");
  auto& rec = cam.recording;
  rec.file = resolve(recording.string("file", ""), base_dir);
  const std::string rate = recording.string("rate", "1");
  std::string rate_error;
  if (!dds::parse_playback_rate(rate, rec.rate, rec.max, &rate_error)) {
    recording.fail("rate", "a rate factor > 0 or 'max'", "'" + rate + "'");
  }
  rec.loop = recording.boolean("loop", rec.loop);
  rec.flow_window = static_cast<int>(recording.integer("flow_window", rec.flow_window, 0, 64));
  rec.credit_timeout_s = recording.number("credit_timeout_s", rec.credit_timeout_s, 0.001, 3600.0);
  if (cam.source == "recording" && rec.file.empty()) {
    recording.fail("file", "a recording file (MCAP) for camera.source 'recording'", "none");
  }

  const auto speed = root.section("speed");
  c.speed.source = speed.choice("source", c.speed.source, {"emulator", "modbus", "none", "recording"});
  c.speed.recording_file = resolve(speed.section("recording").string("file", ""), base_dir);
  if (c.speed.source == "recording" && c.speed.recording_file.empty() && rec.file.empty()) {
    speed.section("recording")
        .fail("file", "a recording file (MCAP) for speed.source 'recording' (or camera.recording.file)", "none");
  }
  if (c.speed.source == "recording" && c.speed.recording_file.empty()) c.speed.recording_file = rec.file;
  c.speed.poll_hz = speed.number("poll_hz", c.speed.poll_hz, 0.1, 1000.0);
  const auto modbus = speed.section("modbus");
  auto& m = c.speed.modbus;
  m.host = modbus.string("host", m.host);
  m.port = static_cast<int>(modbus.integer("port", m.port, 1, 65535));
  m.unit_id = static_cast<int>(modbus.integer("unit_id", m.unit_id, 0, 255));
  m.table = modbus.choice("table", m.table, {"holding", "input"});
  m.address = static_cast<int>(modbus.integer("address", m.address, 0, 65535));
  m.format = modbus.choice("format", m.format, {"uint16", "int16", "uint32", "int32", "float32"});
  m.word_order = modbus.choice("word_order", m.word_order, {"big", "little"});
  m.scale = modbus.number("scale", m.scale, -1e9, 1e9);
  m.offset = modbus.number("offset", m.offset, -1e9, 1e9);
  m.timeout_ms = static_cast<int>(modbus.integer("timeout_ms", m.timeout_ms, 1, 60000));
  m.max_speed_mps = modbus.number("max_speed_mps", m.max_speed_mps, 0.0, 1000.0);
  if (m.scale == 0.0) modbus.fail("scale", "a non-zero number", "'0'");
  if (c.speed.source == "modbus" && m.host.empty()) modbus.fail("host", "a host name or address", "''");

  const auto frames = root.section("frames");
  c.frames.encoding = frames.choice("encoding", c.frames.encoding, {"raw", "zlib"});
  c.frames.zlib_level = static_cast<int>(frames.integer("zlib_level", c.frames.zlib_level, 0, 3));
  c.frames.roi_top = static_cast<int>(frames.integer("roi_top", c.frames.roi_top, 0, 65535));
  c.frames.roi_height = static_cast<int>(frames.integer("roi_height", c.frames.roi_height, 0, 65535));
  if (c.frames.roi_top > 0 && c.frames.roi_height == 0) {
    frames.fail("roi_height", "a number of rows > 0 with frames.roi_top " + std::to_string(c.frames.roi_top), "'0'");
  }

  c.health_period_ms = static_cast<int>(root.section("health").integer("period_ms", 1000, 100, 60000));

  root.reject_unknown_keys();
  out.errors = root.errors();

  const bool needs_emulator = cam.source == "emulator" || c.speed.source == "emulator";
  if (out.errors.empty() && needs_emulator) {
    if (c.emulator.scenario_file.empty()) {
      c.emulator.scenario = sim::Scenario{};
    } else {
      c.emulator.scenario_file = resolve(c.emulator.scenario_file, base_dir);
      auto scenario = sim::load_scenario_file(c.emulator.scenario_file);
      if (!scenario.ok()) {
        for (auto& e : scenario.errors) out.errors.push_back(root.name() + ": key 'emulator.scenario': " + e);
      } else {
        c.emulator.scenario = std::move(scenario.scenario);
      }
    }
  }
  return out;
}

ConfigLoad load_config_file(const std::string& path) {
  const auto config = common::Config::load_file(path);
  if (config.error()) {
    ConfigLoad out;
    out.errors = config.errors();
    return out;
  }
  return load_config(config, std::filesystem::path(path).parent_path().string());
}

}  // namespace flatsight::acquisition
