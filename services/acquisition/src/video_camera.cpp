// Video devices (V4L2 and whatever else VideoCapture opens) and video files through OpenCV.
#include <chrono>
#include <thread>

#include <opencv2/videoio.hpp>

#include <flatsight/idl/Frame.h>

#include "flatsight/acquisition/frame_mapping.hpp"
#include "flatsight/acquisition/sources.hpp"
#include "flatsight/common/clock.hpp"

namespace flatsight::acquisition {

namespace {

bool is_device_number(const std::string& s) {
  return !s.empty() && s.find_first_not_of("0123456789") == std::string::npos;
}

class VideoCamera final : public CameraSource {
 public:
  explicit VideoCamera(const CameraConfig& config)
      : config_(config),
        name_("video:" + config.video.device),
        limits_{config.min_rate_hz, config.max_rate_hz},
        rate_hz_(config.rate_hz),
        // Files and streams play at the rate the service chooses; devices run at their own pace.
        paced_(!is_device_number(config.video.device) && config.video.device.rfind("/dev/", 0) != 0) {
    if (name_.size() > 64) name_ = "video:..." + config.video.device.substr(config.video.device.size() - 55);
  }

  std::string name() const override { return name_; }

  bool open(std::string* error) override {
    try {
      const auto& device = config_.video.device;
      const bool ok = is_device_number(device) ? capture_.open(std::stoi(device), cv::CAP_ANY)
                                               : capture_.open(device, cv::CAP_ANY);
      if (!ok || !capture_.isOpened()) {
        *error = "cannot open video '" + device + "'";
        return false;
      }
      if (!paced_) capture_.set(cv::CAP_PROP_FPS, rate_hz_);
      last_ns_ = 0;
      return true;
    } catch (const cv::Exception& e) {
      *error = std::string("OpenCV: ") + e.what();
      return false;
    }
  }

  void close() override {
    try {
      capture_.release();
    } catch (const cv::Exception&) {
    }
  }

  RateLimits rate_limits() const override { return limits_; }

  double set_frame_rate(double rate_hz, std::string*) override {
    rate_hz_ = rate_hz;
    if (!paced_) {
      try {
        capture_.set(cv::CAP_PROP_FPS, rate_hz);  // a device may ignore it; its frames still come
      } catch (const cv::Exception&) {
      }
    }
    return rate_hz_;
  }

  GrabResult grab(idl::Frame& frame, std::chrono::milliseconds timeout) override {
    if (!capture_.isOpened()) return {GrabStatus::kLost, "not open"};
    std::int64_t stamp = 0;
    if (paced_) {
      const std::int64_t now = common::monotonic_ns();
      const auto period_ns = static_cast<std::int64_t>(1e9 / rate_hz_);
      std::int64_t next = last_ns_ == 0 ? now : last_ns_ + period_ns;
      if (next < now - period_ns) next = now;
      if (next - now > std::chrono::duration_cast<std::chrono::nanoseconds>(timeout).count()) {
        std::this_thread::sleep_for(timeout);
        return {GrabStatus::kTimeout, ""};
      }
      if (next > now) std::this_thread::sleep_for(std::chrono::nanoseconds(next - now));
      last_ns_ = next;
      stamp = next;
    }
    try {
      if (!capture_.read(image_) || image_.empty()) {
        if (paced_ && config_.video.loop && capture_.set(cv::CAP_PROP_POS_FRAMES, 0) &&
            capture_.read(image_) && !image_.empty()) {
          // started again from the first frame
        } else {
          return {GrabStatus::kLost, paced_ ? "end of video" : "video read failed"};
        }
      }
    } catch (const cv::Exception& e) {
      return {GrabStatus::kLost, std::string("OpenCV: ") + e.what()};
    }
    if (!paced_) stamp = common::monotonic_ns();
    std::string error;
    if (!mat_to_frame(image_, config_.video.bits_per_pixel, frame, &error)) return {GrabStatus::kError, error};
    frame.stamp_ns(stamp);
    frame.exposure_us(0.0);  // VideoCapture has no portable exposure in microseconds
    return {GrabStatus::kFrame, ""};
  }

 private:
  CameraConfig config_;
  std::string name_;
  RateLimits limits_;
  double rate_hz_;
  bool paced_;
  std::int64_t last_ns_ = 0;
  cv::VideoCapture capture_;
  cv::Mat image_;
};

}  // namespace

std::unique_ptr<CameraSource> make_video_camera(const CameraConfig& config) {
  return std::make_unique<VideoCamera>(config);
}

}  // namespace flatsight::acquisition
