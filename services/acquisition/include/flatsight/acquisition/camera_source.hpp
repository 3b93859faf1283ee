#pragma once
/// Camera sources: one interface, one implementation per kind of camera (the strip emulator,
/// GenICam/GigE Vision through Aravis, video devices and files through OpenCV). The service owns
/// its source through a std::unique_ptr and is tested with fakes of this interface.

#include <chrono>
#include <string>

#include "flatsight/acquisition/rate_control.hpp"

namespace flatsight::idl {
class Frame;
}

namespace flatsight::acquisition {

/// What one grab() gave.
enum class GrabStatus {
  kFrame,    ///< the frame holds a new image
  kTimeout,  ///< no image within the timeout; the camera may still be there
  kError,    ///< an image was lost or damaged (counted); the camera is still there
  kLost,     ///< the camera is gone: the service closes it and opens it again later
};

struct GrabResult {
  GrabStatus status = GrabStatus::kTimeout;
  std::string message;  ///< why, for kError and kLost
};

/// A camera. Calls come from one thread (the service's camera worker).
class CameraSource {
 public:
  virtual ~CameraSource() = default;

  /// Name published in Frame.source, e.g. "emulator:clean", "aravis:127.0.0.1", "video:/dev/video0".
  virtual std::string name() const = 0;
  /// Connects and starts streaming. False, with one line in `error`, if the camera is not there
  /// (the service retries with backoff).
  virtual bool open(std::string* error) = 0;
  /// Stops streaming and releases the device; harmless when not open.
  virtual void close() = 0;
  /// Rate range of the opened camera: the configured limits narrowed to what the device accepts.
  virtual RateLimits rate_limits() const = 0;
  /// Sets the frame rate (Hz). Returns the rate now in force, or <= 0 with `error` set.
  virtual double set_frame_rate(double rate_hz, std::string* error) = 0;
  /// Waits up to `timeout` for the next image and fills in `frame` its pixels, width, height,
  /// step, bits, pixel format, encoding (RAW), stamp_ns (middle of the exposure, CLOCK_MONOTONIC)
  /// and exposure_us. seq, rate_hz and source are the service's. Never throws.
  virtual GrabResult grab(idl::Frame& frame, std::chrono::milliseconds timeout) = 0;
};

}  // namespace flatsight::acquisition
