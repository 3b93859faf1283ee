#pragma once
/// The acquisition service's configuration (deploy/config/acquisition.yaml; every key is
/// described in docs/acquisition.md). Loaded once at start-up; every problem is one line naming
/// the file and the key.

#include <cstdint>
#include <string>
#include <vector>

#include "flatsight/sim/scenario.hpp"

namespace flatsight::common {
class Config;
}

namespace flatsight::acquisition {

/// The strip emulator, used by the emulator camera and the emulator speed source.
struct EmulatorConfig {
  std::string scenario_file;  ///< resolved against the config file's directory
  sim::Scenario scenario;     ///< loaded from scenario_file (defaults when the file is empty)
  std::uint64_t seed = 1;
  /// Keeps scenario time 0 (CLOCK_MONOTONIC ns) in this file across restarts, so that a restarted
  /// acquisition continues the emulated strip where it would be by now instead of starting it
  /// again (a real strip keeps moving while the service is down). Empty: time 0 at each start.
  std::string clock_file;
};

/// A GenICam / GigE Vision camera through Aravis.
struct AravisConfig {
  std::string device;        ///< Aravis device id or IP address; empty: the first camera found
  std::string pixel_format;  ///< GenICam PixelFormat to set (Mono8, Mono12, Mono16); empty: leave
  double exposure_us = 0.0;  ///< exposure to set; 0: leave the camera's
  int buffers = 8;           ///< stream buffers queued to the camera
  int packet_size = 0;       ///< GigE Vision packet size in bytes; 0: Aravis' automatic choice
};

/// A video device or file through OpenCV's VideoCapture.
struct VideoConfig {
  std::string device = "0";  ///< a device number ("0" = /dev/video0), a file path or a URL
  bool loop = true;          ///< a file starts again at its end (else: end of file = camera lost)
  int bits_per_pixel = 8;    ///< significant bits of 16-bit sources (10, 12, 16)
};

/// Playback of a recording (MCAP, docs/recording.md) as the camera and/or the velocimeter.
struct RecordingConfig {
  std::string file;          ///< the recording; resolved against the config file's directory
  double rate = 1.0;         ///< factor on the recorded timing (1: real time); ignored when max
  bool max = false;          ///< rate "max": as fast as the chain takes the frames
  bool loop = false;         ///< start again at the end
  /// With rate max: frames published and not yet answered by the extraction's strip profile on
  /// flatsight/strip_profiles before the next waits; 0: no flow control.
  int flow_window = 2;
  double credit_timeout_s = 2.0;  ///< a frame waits at most this long for its credit
};

/// The camera and its rate.
struct CameraConfig {
  std::string source = "emulator";  ///< emulator | aravis | video | recording
  double frames_per_m = 20.0;       ///< profiles per metre of strip; 0: fixed rate_hz
  double rate_hz = 40.0;            ///< fixed rate, and the rate until a first valid speed
  double min_rate_hz = 5.0;         ///< camera limits (narrowed further by the device's own)
  double max_rate_hz = 250.0;
  double rate_tolerance = 0.02;     ///< relative change of the wanted rate that re-programs it
  int grab_timeout_ms = 1000;       ///< one wait for a frame
  double lost_after_s = 3.0;        ///< no frame for this long: the camera is taken as lost
  double reconnect_initial_s = 0.5; ///< first retry delay, doubling up to reconnect_max_s
  double reconnect_max_s = 8.0;
  AravisConfig aravis;
  VideoConfig video;
  RecordingConfig recording;  ///< its pacing (rate, loop, flow control) applies to every playback
};

/// A Modbus TCP register holding the speed.
struct ModbusConfig {
  std::string host = "127.0.0.1";
  int port = 502;
  int unit_id = 1;
  std::string table = "holding";   ///< holding (function 3) | input (function 4)
  int address = 0;                 ///< zero-based register address
  std::string format = "uint16";   ///< uint16 | int16 | uint32 | int32 | float32
  std::string word_order = "big";  ///< 32-bit values: big = high word first, little = low first
  double scale = 0.001;            ///< speed_mps = raw * scale + offset
  double offset = 0.0;
  int timeout_ms = 200;            ///< response (and connect) timeout
  double max_speed_mps = 10.0;     ///< |speed| above this is implausible (valid = false)
};

/// The speed source.
struct SpeedConfig {
  std::string source = "emulator";  ///< emulator | modbus | none | recording
  double poll_hz = 50.0;            ///< readings per second
  ModbusConfig modbus;
  /// speed.recording.file: the recording whose speed samples are played; empty: the camera's
  /// (camera.recording.file). Resolved against the config file's directory.
  std::string recording_file;
};

/// How frames go on flatsight/frames (`frames:`).
struct FramesConfig {
  /// raw: pixels as grabbed (FrameEncoding RAW); zlib: each frame's pixels as one zlib stream
  /// (FrameEncoding ZLIB, ISA-L through libs/recording encode_zlib), for a link too narrow for raw
  /// frames (docs/deployment.md, two hosts). Frames that arrive encoded (a recording) go as they are.
  std::string encoding = "raw";
  int zlib_level = 1;  ///< ISA-L's level, 0..3 (1: the recorder's)
  /// frames.roi_top, frames.roi_height: a region of interest of rows. roi_height > 0 sends only
  /// rows roi_top .. roi_top + roi_height - 1 of each RAW frame (Frame.height = roi_height,
  /// Frame.row_offset = roi_top), before frames.encoding; 0 sends every row.
  int roi_top = 0;
  int roi_height = 0;
};

struct AcquisitionConfig {
  std::string file;  ///< the file it came from
  EmulatorConfig emulator;
  CameraConfig camera;
  SpeedConfig speed;
  FramesConfig frames;
  int health_period_ms = 1000;
};

/// The configuration, or every problem found (one line each, naming file and key).
struct ConfigLoad {
  AcquisitionConfig config;
  std::vector<std::string> errors;
  bool ok() const { return errors.empty(); }
};

/// Reads every key from `config`; relative file names are taken from `base_dir`. Unknown keys
/// are errors. Never throws.
ConfigLoad load_config(const common::Config& config, const std::string& base_dir);
/// Reads and validates `path`. Never throws.
ConfigLoad load_config_file(const std::string& path);

}  // namespace flatsight::acquisition
