#include "flatsight/acquisition/sources.hpp"

#include <stdexcept>

namespace flatsight::acquisition {

Sources make_sources(const AcquisitionConfig& config, std::string* error) {
  Sources s;
  const bool needs_emulator = config.camera.source == "emulator" || config.speed.source == "emulator";
  if (needs_emulator) {
    try {
      s.clock = make_emulator_clock(config.emulator);
    } catch (const std::runtime_error& e) {
      *error = config.file + ": key 'emulator.clock_file': " + e.what();
      return s;
    } catch (const std::exception& e) {
      *error = config.file + ": key 'emulator.scenario': " + e.what();
      return s;
    }
  }
  if (config.camera.source == "recording" || config.speed.source == "recording") {
    s.playback = RecordingPlayback::open(config, error, &s.warnings);
    if (!s.playback) return Sources{};
  }
  if (config.camera.source == "recording") {
    // Played by s.playback.
  } else if (config.camera.source == "emulator") {
    s.camera = make_emulator_camera(s.clock, config.camera);
  } else if (config.camera.source == "aravis") {
    s.camera = make_aravis_camera(config.camera, error);
  } else {
    s.camera = make_video_camera(config.camera);
  }
  if (config.speed.source == "emulator") {
    s.speed = make_emulator_speed(s.clock);
  } else if (config.speed.source == "modbus") {
    s.speed = make_modbus_speed(config.speed.modbus);
  }
  return s;
}

}  // namespace flatsight::acquisition
