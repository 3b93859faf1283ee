// GenICam / GigE Vision cameras through Aravis 0.8.
#include <atomic>
#include <chrono>

#include <flatsight/idl/Frame.h>

#include "flatsight/acquisition/frame_mapping.hpp"
#include "flatsight/acquisition/sources.hpp"
#include "flatsight/common/clock.hpp"

#ifdef FLATSIGHT_HAVE_ARAVIS
#include <arv.h>

#include <algorithm>
#include <cmath>
#include <thread>
#include <vector>
#endif

namespace flatsight::acquisition {

#ifdef FLATSIGHT_HAVE_ARAVIS
namespace {

std::string take_message(GError*& error) {
  std::string text = error != nullptr && error->message != nullptr ? error->message : "unknown error";
  g_clear_error(&error);
  return text;
}

class AravisCamera final : public CameraSource {
 public:
  explicit AravisCamera(const CameraConfig& config)
      : config_(config),
        name_("aravis:" + (config.aravis.device.empty() ? std::string("first") : config.aravis.device)),
        limits_{config.min_rate_hz, config.max_rate_hz} {}
  ~AravisCamera() override {
    close();
    for (auto& reaper : reapers_) reaper.join();
  }

  std::string name() const override { return name_; }

  bool open(std::string* error) override {
    close();
    suspect_ = false;
    GError* gerror = nullptr;
    const char* id = config_.aravis.device.empty() ? nullptr : config_.aravis.device.c_str();
    camera_ = arv_camera_new(id, &gerror);
    if (camera_ == nullptr) {
      *error = "cannot open camera '" + config_.aravis.device + "': " + take_message(gerror);
      return false;
    }
    device_ = arv_camera_get_device(camera_);
    lost_.store(false);
    lost_handler_ = g_signal_connect(device_, "control-lost", G_CALLBACK(&AravisCamera::on_control_lost), this);

    if (!configure(error)) {
      close();
      return false;
    }
    stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, &gerror);
    if (stream_ == nullptr) {
      *error = "cannot create stream: " + take_message(gerror);
      close();
      return false;
    }
    const guint payload = arv_camera_get_payload(camera_, &gerror);
    if (gerror != nullptr) {
      *error = "cannot read payload size: " + take_message(gerror);
      close();
      return false;
    }
    for (int i = 0; i < config_.aravis.buffers; ++i) arv_stream_push_buffer(stream_, arv_buffer_new(payload, nullptr));
    arv_camera_start_acquisition(camera_, &gerror);
    if (gerror != nullptr) {
      *error = "cannot start acquisition: " + take_message(gerror);
      close();
      return false;
    }
    return true;
  }

  void close() override {
    if (camera_ == nullptr) return;
    if (lost_handler_ != 0) g_signal_handler_disconnect(device_, lost_handler_);
    lost_handler_ = 0;
    ArvCamera* camera = camera_;
    ArvStream* stream = stream_;
    camera_ = nullptr;
    stream_ = nullptr;
    device_ = nullptr;
    if (!suspect_ && !lost_.load()) {
      GError* gerror = nullptr;
      if (stream != nullptr) arv_camera_stop_acquisition(camera, &gerror);
      g_clear_error(&gerror);
      if (stream != nullptr) g_object_unref(stream);
      g_object_unref(camera);
      return;
    }
    // A camera that stopped answering: every GVCP write of the teardown (acquisition stop, stream
    // port reset, control release) waits for its timeout and retries, about 10 s in all. That
    // happens on a thread of its own, so that reconnection starts at once.
    reapers_.emplace_back([camera, stream] {
      if (stream != nullptr) g_object_unref(stream);
      g_object_unref(camera);
    });
  }

  RateLimits rate_limits() const override { return limits_; }

  double set_frame_rate(double rate_hz, std::string* error) override {
    if (camera_ == nullptr) {
      *error = "not open";
      return 0.0;
    }
    if (!rate_settable_) return rate_hz;  // the camera decides; we report what we asked
    GError* gerror = nullptr;
    arv_camera_set_frame_rate(camera_, rate_hz, &gerror);
    if (gerror != nullptr) {
      *error = "cannot set the frame rate to " + std::to_string(rate_hz) + " Hz: " + take_message(gerror);
      return 0.0;
    }
    const double now = arv_camera_get_frame_rate(camera_, &gerror);
    if (gerror != nullptr || !(now > 0.0)) {
      g_clear_error(&gerror);
      return rate_hz;
    }
    return now;
  }

  GrabResult grab(idl::Frame& frame, std::chrono::milliseconds timeout) override {
    if (camera_ == nullptr || stream_ == nullptr) return {GrabStatus::kLost, "not open"};
    if (lost_.load()) return {GrabStatus::kLost, "control lost (no heartbeat answer)"};
    const auto timeout_us = static_cast<guint64>(std::chrono::duration_cast<std::chrono::microseconds>(timeout).count());
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream_, timeout_us);
    if (buffer == nullptr) {
      suspect_ = true;
      if (lost_.load()) return {GrabStatus::kLost, "control lost (no heartbeat answer)"};
      return {GrabStatus::kTimeout, ""};
    }
    suspect_ = false;
    const std::int64_t received_ns = common::monotonic_ns();
    GrabResult result{GrabStatus::kFrame, ""};
    const ArvBufferStatus status = arv_buffer_get_status(buffer);
    if (status != ARV_BUFFER_STATUS_SUCCESS) {
      result = {GrabStatus::kError, "buffer status " + std::to_string(static_cast<int>(status))};
    } else {
      std::string error;
      if (!arv_buffer_to_frame(buffer, frame, &error)) {
        result = {GrabStatus::kError, error};
      } else {
        frame.stamp_ns(exposure_middle_ns(buffer, received_ns));
        frame.exposure_us(exposure_us_);
      }
    }
    arv_stream_push_buffer(stream_, buffer);
    return result;
  }

 private:
  static void on_control_lost(ArvDevice*, gpointer self) {
    // Aravis' heartbeat thread: only raise the flag; the camera worker acts on it.
    static_cast<AravisCamera*>(self)->lost_.store(true);
  }

  bool configure(std::string* error) {
    GError* gerror = nullptr;
    arv_camera_set_acquisition_mode(camera_, ARV_ACQUISITION_MODE_CONTINUOUS, &gerror);
    g_clear_error(&gerror);  // not every camera has the feature; continuous is the usual default
    if (!config_.aravis.pixel_format.empty()) {
      arv_camera_set_pixel_format_from_string(camera_, config_.aravis.pixel_format.c_str(), &gerror);
      if (gerror != nullptr) {
        *error = "cannot set PixelFormat " + config_.aravis.pixel_format + ": " + take_message(gerror);
        return false;
      }
    }
    if (config_.aravis.exposure_us > 0.0) {
      arv_camera_set_exposure_time(camera_, config_.aravis.exposure_us, &gerror);
      if (gerror != nullptr) {
        *error = "cannot set the exposure time: " + take_message(gerror);
        return false;
      }
    }
    if (config_.aravis.packet_size > 0 && arv_camera_is_gv_device(camera_)) {
      arv_camera_gv_set_packet_size(camera_, config_.aravis.packet_size, &gerror);
      if (gerror != nullptr) {
        *error = "cannot set the packet size: " + take_message(gerror);
        return false;
      }
    }
    limits_ = {config_.min_rate_hz, config_.max_rate_hz};
    rate_settable_ = arv_camera_is_frame_rate_available(camera_, &gerror);
    g_clear_error(&gerror);
    if (rate_settable_) {
      double lo = 0.0, hi = 0.0;
      arv_camera_get_frame_rate_bounds(camera_, &lo, &hi, &gerror);
      if (gerror == nullptr && hi > 0.0) {
        limits_.min_hz = std::max(limits_.min_hz, lo);
        limits_.max_hz = std::max(limits_.min_hz, std::min(limits_.max_hz, hi));
      }
      g_clear_error(&gerror);
    }
    exposure_us_ = arv_camera_get_exposure_time(camera_, &gerror);
    if (gerror != nullptr || !std::isfinite(exposure_us_)) exposure_us_ = 0.0;
    g_clear_error(&gerror);
    return true;
  }

  /// The buffer's system time stamp is taken by Aravis on the wall clock when the frame completed;
  /// moved to CLOCK_MONOTONIC by the current offset between the two clocks, and back by half the
  /// exposure. A stamp that makes no sense (clock step, missing) falls back to the reception time.
  std::int64_t exposure_middle_ns(ArvBuffer* buffer, std::int64_t received_ns) const {
    const auto system_ns = static_cast<std::int64_t>(arv_buffer_get_system_timestamp(buffer));
    const std::int64_t age_ns = common::wall_clock_ns() - system_ns;
    const std::int64_t completed_ns =
        (system_ns > 0 && age_ns >= 0 && age_ns < 1'000'000'000) ? common::monotonic_ns() - age_ns : received_ns;
    return completed_ns - static_cast<std::int64_t>(exposure_us_ * 500.0);
  }

  CameraConfig config_;
  std::string name_;
  RateLimits limits_;
  bool rate_settable_ = false;
  double exposure_us_ = 0.0;
  ArvCamera* camera_ = nullptr;
  ArvDevice* device_ = nullptr;
  ArvStream* stream_ = nullptr;
  gulong lost_handler_ = 0;
  std::atomic<bool> lost_{false};
  bool suspect_ = false;  ///< the last wait for a frame timed out
  std::vector<std::thread> reapers_;
};

}  // namespace

std::unique_ptr<CameraSource> make_aravis_camera(const CameraConfig& config, std::string*) {
  return std::make_unique<AravisCamera>(config);
}
#else
std::unique_ptr<CameraSource> make_aravis_camera(const CameraConfig&, std::string* error) {
  *error = "camera.source 'aravis': this build has no Aravis (FLATSIGHT_WITH_ARAVIS=OFF or libaravis-dev missing)";
  return nullptr;
}
#endif

}  // namespace flatsight::acquisition
