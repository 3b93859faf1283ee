#pragma once
/// The camera and speed sources that ship, and the factory that picks them from the config.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "flatsight/acquisition/camera_source.hpp"
#include "flatsight/acquisition/config.hpp"
#include "flatsight/acquisition/recording_sources.hpp"
#include "flatsight/acquisition/speed_source.hpp"

namespace flatsight::sim {
class StripEmulator;
}

namespace flatsight::acquisition {

/// One strip emulator shared by the emulator camera and the emulator velocimeter, and the
/// monotonic instant that is scenario time 0 (so both stamp on the same clock).
struct EmulatorClock {
  std::shared_ptr<const sim::StripEmulator> emulator;
  std::int64_t t0_ns = 0;   ///< CLOCK_MONOTONIC ns of scenario time 0
  std::string name;         ///< "emulator:<scenario name>"
  /// Scenario time of a monotonic instant, s.
  double time_s(std::int64_t monotonic_ns) const { return 1e-9 * static_cast<double>(monotonic_ns - t0_ns); }
};

/// Builds the emulator of `config` starting now (or at the time 0 kept in `config.clock_file`).
/// Throws std::invalid_argument for a scenario the emulator refuses, std::runtime_error for a
/// clock file that cannot be written (start-up only).
std::shared_ptr<const EmulatorClock> make_emulator_clock(const EmulatorConfig& config);

/// The emulator camera: renders the frame whose exposure is centred on each scheduled frame
/// time; the next frame time is the last one plus 1 / rate. Rate limits: the configured ones.
std::unique_ptr<CameraSource> make_emulator_camera(std::shared_ptr<const EmulatorClock> clock,
                                                   const CameraConfig& config);
/// A GenICam / GigE Vision camera through Aravis; null with `error` when built without Aravis.
std::unique_ptr<CameraSource> make_aravis_camera(const CameraConfig& config, std::string* error);
/// A video device or file through OpenCV's VideoCapture.
std::unique_ptr<CameraSource> make_video_camera(const CameraConfig& config);

/// The emulator's velocimeter (noise and dropouts as the scenario says).
std::unique_ptr<SpeedSource> make_emulator_speed(std::shared_ptr<const EmulatorClock> clock);
/// A Modbus TCP register (libmodbus), read once per read().
std::unique_ptr<SpeedSource> make_modbus_speed(const ModbusConfig& config);

/// Decodes 1 or 2 registers as `format` ("uint16", "int16", "uint32", "int32", "float32") with
/// `word_order` ("big": registers[0] is the high word). Pure; used by the Modbus source.
double decode_registers(const std::uint16_t* registers, const std::string& format,
                        const std::string& word_order);

/// The sources of a configuration. Null camera and playback with `error` if a source is not
/// available (a recording that cannot be played is reported naming the key and the file).
struct Sources {
  std::shared_ptr<const EmulatorClock> clock;  ///< set when an emulator source is used
  std::unique_ptr<CameraSource> camera;        ///< null for camera.source = recording
  std::unique_ptr<SpeedSource> speed;          ///< null for speed.source = none or recording
  std::unique_ptr<RecordingPlayback> playback; ///< set when a source is `recording`
  std::vector<std::string> warnings;           ///< e.g. a truncated recording, played in part
};
Sources make_sources(const AcquisitionConfig& config, std::string* error);

}  // namespace flatsight::acquisition
