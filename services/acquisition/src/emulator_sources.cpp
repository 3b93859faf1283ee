#include <chrono>
#include <fstream>
#include <stdexcept>
#include <thread>

#include <flatsight/idl/Frame.h>

#include "flatsight/acquisition/frame_mapping.hpp"
#include "flatsight/acquisition/sources.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/sim/emulator.hpp"

namespace flatsight::acquisition {

namespace {

class EmulatorCamera final : public CameraSource {
 public:
  EmulatorCamera(std::shared_ptr<const EmulatorClock> clock, const CameraConfig& config)
      : clock_(std::move(clock)),
        limits_{config.min_rate_hz, config.max_rate_hz},
        rate_hz_(config.rate_hz),
        bits_(clock_->emulator->scenario().camera.bit_depth),
        exposure_us_(clock_->emulator->scenario().adverse.motion_blur.enabled
                         ? clock_->emulator->scenario().adverse.motion_blur.exposure_us
                         : clock_->emulator->scenario().camera.exposure_us) {}

  std::string name() const override { return clock_->name; }
  bool open(std::string*) override {
    open_ = true;
    last_ns_ = 0;
    return true;
  }
  void close() override { open_ = false; }
  RateLimits rate_limits() const override { return limits_; }
  double set_frame_rate(double rate_hz, std::string*) override {
    rate_hz_ = rate_hz;
    return rate_hz_;
  }

  GrabResult grab(idl::Frame& frame, std::chrono::milliseconds timeout) override {
    if (!open_) return {GrabStatus::kLost, "not open"};
    const std::int64_t now = common::monotonic_ns();
    const auto period_ns = static_cast<std::int64_t>(1e9 / rate_hz_);
    // The next exposure follows the last by one period of the rate in force now, so a rate change
    // takes effect at the very next frame. A render that fell behind restarts the schedule now
    // instead of bursting to catch up.
    std::int64_t next = last_ns_ == 0 ? now : last_ns_ + period_ns;
    if (next < now - period_ns) next = now;
    const std::int64_t timeout_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(timeout).count();
    if (next - now > timeout_ns) {
      std::this_thread::sleep_for(timeout);
      return {GrabStatus::kTimeout, ""};
    }
    if (next > now) std::this_thread::sleep_for(std::chrono::nanoseconds(next - now));
    clock_->emulator->render_into(clock_->time_s(next), image_, truth_);
    last_ns_ = next;
    std::string error;
    if (!mat_to_frame(image_, bits_, frame, &error)) return {GrabStatus::kError, error};
    frame.stamp_ns(next);
    frame.exposure_us(exposure_us_);
    return {GrabStatus::kFrame, ""};
  }

 private:
  std::shared_ptr<const EmulatorClock> clock_;
  RateLimits limits_;
  double rate_hz_;
  int bits_;
  double exposure_us_;
  bool open_ = false;
  std::int64_t last_ns_ = 0;
  cv::Mat image_;
  sim::FrameTruth truth_;
};

class EmulatorSpeed final : public SpeedSource {
 public:
  explicit EmulatorSpeed(std::shared_ptr<const EmulatorClock> clock) : clock_(std::move(clock)) {}
  std::string name() const override { return clock_->name; }
  SpeedReadout read() override {
    const auto reading = clock_->emulator->velocimeter_at(clock_->time_s(common::monotonic_ns()));
    SpeedReadout out;
    out.stamp_ns = clock_->t0_ns + reading.stamp_ns;
    out.speed_mps = reading.speed_mps;
    out.valid = reading.valid;
    if (!out.valid) out.error = "velocimeter dropout";
    return out;
  }

 private:
  std::shared_ptr<const EmulatorClock> clock_;
};

}  // namespace

std::shared_ptr<const EmulatorClock> make_emulator_clock(const EmulatorConfig& config) {
  auto clock = std::make_shared<EmulatorClock>();
  clock->emulator = std::make_shared<const sim::StripEmulator>(config.scenario, config.seed);
  clock->t0_ns = common::monotonic_ns();
  if (!config.clock_file.empty()) {
    // A time 0 kept by an earlier start of this boot (not in the future: the monotonic clock
    // starts again at each boot) is taken; otherwise this start's is kept for the next.
    std::int64_t kept = 0;
    std::ifstream in(config.clock_file);
    if (in >> kept && kept > 0 && kept <= clock->t0_ns) {
      clock->t0_ns = kept;
    } else {
      std::ofstream out(config.clock_file, std::ios::trunc);
      out << clock->t0_ns << "\n";
      if (!out.flush()) {
        throw std::runtime_error(config.clock_file + " cannot be written");
      }
    }
  }
  clock->name = "emulator:" + config.scenario.name;
  if (clock->name.size() > 64) clock->name.resize(64);
  return clock;
}

std::unique_ptr<CameraSource> make_emulator_camera(std::shared_ptr<const EmulatorClock> clock,
                                                   const CameraConfig& config) {
  return std::make_unique<EmulatorCamera>(std::move(clock), config);
}

std::unique_ptr<SpeedSource> make_emulator_speed(std::shared_ptr<const EmulatorClock> clock) {
  return std::make_unique<EmulatorSpeed>(std::move(clock));
}

}  // namespace flatsight::acquisition
