#pragma once
/// The acquisition service: a camera worker that grabs and publishes frames at the rate the speed
/// asks for, and a speed worker that polls the speed source and publishes every reading. Sources
/// and outputs are injected, so the service runs the same with DDS (the executable) and with
/// fakes (the service tests).

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "flatsight/acquisition/camera_source.hpp"
#include "flatsight/acquisition/config.hpp"
#include "flatsight/acquisition/recording_sources.hpp"
#include "flatsight/acquisition/speed_source.hpp"
#include "flatsight/common/latency_stats.hpp"
#include "flatsight/dds/health.hpp"

namespace flatsight::idl {
class Frame;
class SpeedSample;
}  // namespace flatsight::idl

namespace flatsight::acquisition {

/// Where frames and speed samples go (DDS writers in the executable, fakes in tests). Called from
/// the service's workers; must not throw.
class Outputs {
 public:
  virtual ~Outputs() = default;
  virtual bool write_frame(const idl::Frame& frame) = 0;
  virtual bool write_speed(const idl::SpeedSample& sample) = 0;
};

/// Counters published in `flatsight/health` (names as below).
struct Counters {
  std::uint64_t frames = 0;            ///< frames published
  std::uint64_t grab_errors = 0;       ///< frames lost or damaged by the camera
  std::uint64_t grab_timeouts = 0;     ///< waits for a frame that ended without one
  std::uint64_t camera_lost = 0;       ///< times the camera went away
  std::uint64_t connect_failures = 0;  ///< failed attempts to open the camera
  std::uint64_t reconnects = 0;        ///< successful openings after a loss
  std::uint64_t rate_changes = 0;      ///< frame rate re-programmed
  std::uint64_t rate_errors = 0;       ///< the camera refused a rate
  std::uint64_t speed_samples = 0;     ///< speed samples published
  std::uint64_t speed_invalid = 0;     ///< of which valid = false
  std::uint64_t write_failures = 0;    ///< samples DDS refused
};

/// A snapshot of the service.
struct Status {
  Counters counters;
  bool camera_connected = false;
  double rate_hz = 0.0;        ///< frame rate in force
  double speed_mps = 0.0;      ///< last valid speed (NaN before the first)
  bool speed_valid = false;    ///< the last reading was valid
  dds::ServiceState state = dds::ServiceState::kStarting;
  std::string message;         ///< why the state is not OK (or that a playback has ended)
  bool playback = false;       ///< a source is `recording`: `playback_state` holds its progress
  PlaybackState playback_state;
};

class AcquisitionService {
 public:
  /// `speed` may be null (fixed rate, no speed samples). `processing` and `latency` (may be null)
  /// receive, per frame, the time from grab to published and from the exposure middle to published.
  /// `playback` (may be null) plays the frames (then `camera` is null) and/or the speed (then
  /// `speed` is null) of a recording on its own threads into `outputs`; a played frame records
  /// its publication time in `processing` but no latency (its stamp is of the recording's time).
  AcquisitionService(const CameraConfig& camera_config, const SpeedConfig& speed_config,
                     std::unique_ptr<CameraSource> camera, std::unique_ptr<SpeedSource> speed,
                     Outputs& outputs, common::LatencyStats* processing = nullptr,
                     common::LatencyStats* latency = nullptr,
                     std::unique_ptr<RecordingPlayback> playback = nullptr);
  ~AcquisitionService();  ///< stop()s
  AcquisitionService(const AcquisitionService&) = delete;
  AcquisitionService& operator=(const AcquisitionService&) = delete;

  /// Starts both workers.
  void start();
  /// Stops both workers and closes the camera; idempotent.
  void stop();

  Status status() const;
  /// Flow control of a playback at rate max: the strip profile of frame `frame_seq` arrived.
  void acknowledge_frame(std::uint64_t frame_seq);
  /// True when a playback at rate max waits for acknowledge_frame() (flow control).
  bool wants_frame_credits() const;

 private:
  class PlaybackOutputs;
  void camera_loop();
  void speed_loop();
  /// Sleeps up to `seconds`; false if stop() was called meanwhile.
  bool sleep_unless_stopped(double seconds);
  double wanted_rate(const RateLimits& limits) const;
  void set_camera_message(const std::string& message);

  CameraConfig camera_config_;
  SpeedConfig speed_config_;
  std::unique_ptr<CameraSource> camera_;
  std::unique_ptr<SpeedSource> speed_;
  Outputs& outputs_;
  common::LatencyStats* processing_;
  common::LatencyStats* latency_;

  mutable std::mutex mutex_;  // guards counters_, messages and the flags below
  std::condition_variable wake_;
  bool stopping_ = false;
  Counters counters_;
  bool camera_connected_ = false;
  bool ever_connected_ = false;
  double rate_hz_ = 0.0;
  bool speed_valid_ = false;
  bool speed_seen_ = false;
  std::string camera_message_;
  std::string speed_message_;
  std::atomic<double> last_valid_speed_mps_;

  std::thread camera_thread_;
  std::thread speed_thread_;
  std::unique_ptr<RecordingPlayback> playback_;
  std::unique_ptr<PlaybackOutputs> playback_outputs_;
};

}  // namespace flatsight::acquisition
