#include "flatsight/acquisition/service.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <flatsight/idl/Frame.h>
#include <flatsight/idl/SpeedSample.h>

#include "flatsight/acquisition/rate_control.hpp"
#include "flatsight/common/clock.hpp"

namespace flatsight::acquisition {

namespace {
std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f s", s);
  return buf;
}
}  // namespace

// The sink of a playback: what the workers do with a grabbed frame or a speed reading, for
// samples that come from a recording with all their fields.
class AcquisitionService::PlaybackOutputs final : public dds::PlaybackSink {
 public:
  explicit PlaybackOutputs(AcquisitionService& service) : s_(service) {}

  bool on_frame(const idl::Frame& frame) override {
    const std::int64_t start_ns = common::monotonic_ns();
    const bool ok = s_.outputs_.write_frame(frame);
    if (s_.processing_ != nullptr) {
      s_.processing_->record_us(1e-3 * static_cast<double>(common::monotonic_ns() - start_ns));
    }
    std::lock_guard lock(s_.mutex_);
    ++s_.counters_.frames;
    if (!ok) ++s_.counters_.write_failures;
    s_.rate_hz_ = frame.rate_hz();
    return ok;
  }

  bool on_speed(const idl::SpeedSample& sample) override {
    if (sample.valid()) s_.last_valid_speed_mps_.store(sample.speed_mps());
    const bool ok = s_.outputs_.write_speed(sample);
    std::lock_guard lock(s_.mutex_);
    ++s_.counters_.speed_samples;
    if (!ok) ++s_.counters_.write_failures;
    s_.speed_seen_ = true;
    s_.speed_valid_ = sample.valid();
    if (!sample.valid()) {
      ++s_.counters_.speed_invalid;
      s_.speed_message_ = "speed from the recording: invalid when recorded";
    } else {
      s_.speed_message_.clear();
    }
    return ok;
  }

 private:
  AcquisitionService& s_;
};

AcquisitionService::AcquisitionService(const CameraConfig& camera_config, const SpeedConfig& speed_config,
                                       std::unique_ptr<CameraSource> camera,
                                       std::unique_ptr<SpeedSource> speed, Outputs& outputs,
                                       common::LatencyStats* processing, common::LatencyStats* latency,
                                       std::unique_ptr<RecordingPlayback> playback)
    : camera_config_(camera_config),
      speed_config_(speed_config),
      camera_(std::move(camera)),
      speed_(std::move(speed)),
      outputs_(outputs),
      processing_(processing),
      latency_(latency),
      last_valid_speed_mps_(std::numeric_limits<double>::quiet_NaN()),
      playback_(std::move(playback)) {
  if (playback_) playback_outputs_ = std::make_unique<PlaybackOutputs>(*this);
}

AcquisitionService::~AcquisitionService() { stop(); }

void AcquisitionService::acknowledge_frame(std::uint64_t frame_seq) {
  if (playback_) playback_->acknowledge(frame_seq);
}

bool AcquisitionService::wants_frame_credits() const { return playback_ && playback_->wants_credits(); }

void AcquisitionService::start() {
  // The first construction of a generated IDL type registers its type object with Fast DDS'
  // TypeObjectFactory, which is not safe to do from two threads at once (fastddsgen -typeobject,
  // Fast DDS 2.9: seen crashing when the two workers made their first Frame and SpeedSample
  // together). Register both here, on one thread, before the workers start.
  { const idl::Frame frame; const idl::SpeedSample sample; }
  if (camera_) camera_thread_ = std::thread([this] { camera_loop(); });
  if (speed_) speed_thread_ = std::thread([this] { speed_loop(); });
  if (playback_) {
    if (playback_->plays_frames()) {
      std::lock_guard lock(mutex_);
      camera_connected_ = true;  // the recording is the camera: there while it plays
      ever_connected_ = true;
    }
    playback_->start(*playback_outputs_);
  }
}

void AcquisitionService::stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  if (playback_) {
    playback_->stop();
    playback_->join();
  }
  if (camera_thread_.joinable()) camera_thread_.join();
  if (speed_thread_.joinable()) speed_thread_.join();
}

bool AcquisitionService::sleep_unless_stopped(double seconds) {
  std::unique_lock lock(mutex_);
  wake_.wait_for(lock, std::chrono::duration<double>(seconds), [this] { return stopping_; });
  return !stopping_;
}

double AcquisitionService::wanted_rate(const RateLimits& limits) const {
  const double speed = last_valid_speed_mps_.load();
  // Until a first valid speed, and whenever frames_per_m is 0, the fixed rate; while the speed
  // source is failing, the rate of its last valid reading is held (the strip rarely changes speed
  // quickly, and guessing would be worse).
  if (camera_config_.frames_per_m <= 0.0 || !std::isfinite(speed)) {
    return std::clamp(camera_config_.rate_hz, limits.min_hz, limits.max_hz);
  }
  return frame_rate_for_speed(speed, camera_config_.frames_per_m, limits);
}

void AcquisitionService::set_camera_message(const std::string& message) {
  std::lock_guard lock(mutex_);
  camera_message_ = message;
}

void AcquisitionService::camera_loop() {
  const std::string name = camera_->name();
  Backoff backoff(camera_config_.reconnect_initial_s, camera_config_.reconnect_max_s);
  idl::Frame frame;  // reused: its pixel buffer keeps its capacity between frames
  std::uint64_t seq = 0;
  bool connected = false;
  RateLimits limits;
  double applied_hz = 0.0;
  std::int64_t last_frame_ns = 0;
  const auto timeout = std::chrono::milliseconds(camera_config_.grab_timeout_ms);
  const auto lost_after_ns = static_cast<std::int64_t>(camera_config_.lost_after_s * 1e9);

  auto lose = [&](const std::string& why) {
    {
      std::lock_guard lock(mutex_);
      ++counters_.camera_lost;
      camera_connected_ = false;
      camera_message_ = "camera " + name + " lost: " + why;
    }
    std::fprintf(stderr, "flatsight-acquisition: camera %s lost: %s\n", name.c_str(), why.c_str());
    camera_->close();
    connected = false;
    applied_hz = 0.0;
  };

  while (true) {
    {
      std::lock_guard lock(mutex_);
      if (stopping_) break;
    }
    if (!connected) {
      std::string error;
      if (camera_->open(&error)) {
        connected = true;
        backoff.reset();
        limits = camera_->rate_limits();
        last_frame_ns = common::monotonic_ns();
        std::fprintf(stderr, "flatsight-acquisition: camera %s connected, rate %.3g..%.3g Hz\n", name.c_str(),
                     limits.min_hz, limits.max_hz);
        std::lock_guard lock(mutex_);
        if (ever_connected_) ++counters_.reconnects;
        ever_connected_ = true;
        camera_connected_ = true;
        camera_message_.clear();
      } else {
        const double delay = backoff.next_s();
        {
          std::lock_guard lock(mutex_);
          ++counters_.connect_failures;
          camera_message_ = "camera " + name + " not available (" + error + "); attempt " +
                            std::to_string(backoff.attempts()) + ", next in " + seconds_text(delay);
        }
        if (!sleep_unless_stopped(delay)) break;
        continue;
      }
    }

    const double wanted = wanted_rate(limits);
    if (rate_change_needed(applied_hz, wanted, camera_config_.rate_tolerance)) {
      std::string error;
      const double now_hz = camera_->set_frame_rate(wanted, &error);
      std::lock_guard lock(mutex_);
      if (now_hz > 0.0) {
        applied_hz = now_hz;
        rate_hz_ = now_hz;
        ++counters_.rate_changes;
      } else {
        ++counters_.rate_errors;
        applied_hz = wanted;  // not retried until the wanted rate moves on
      }
    }

    const GrabResult result = camera_->grab(frame, timeout);
    const std::int64_t grabbed_ns = common::monotonic_ns();
    switch (result.status) {
      case GrabStatus::kFrame: {
        frame.seq(seq++);
        frame.rate_hz(applied_hz);
        frame.source(name);
        const bool ok = outputs_.write_frame(frame);
        const std::int64_t done_ns = common::monotonic_ns();
        if (processing_ != nullptr) processing_->record_us(1e-3 * static_cast<double>(done_ns - grabbed_ns));
        if (latency_ != nullptr) latency_->record_us(1e-3 * static_cast<double>(done_ns - frame.stamp_ns()));
        last_frame_ns = grabbed_ns;
        std::lock_guard lock(mutex_);
        ++counters_.frames;
        if (!ok) ++counters_.write_failures;
        break;
      }
      case GrabStatus::kTimeout: {
        {
          std::lock_guard lock(mutex_);
          ++counters_.grab_timeouts;
        }
        if (grabbed_ns - last_frame_ns > lost_after_ns) {
          lose("no frame for " + seconds_text(1e-9 * static_cast<double>(grabbed_ns - last_frame_ns)));
        }
        break;
      }
      case GrabStatus::kError: {
        std::lock_guard lock(mutex_);
        ++counters_.grab_errors;
        break;
      }
      case GrabStatus::kLost:
        lose(result.message);
        break;
    }
  }
  camera_->close();
}

void AcquisitionService::speed_loop() {
  const std::string name = speed_->name();
  const auto period_ns = static_cast<std::int64_t>(1e9 / speed_config_.poll_hz);
  idl::SpeedSample sample;
  sample.source(name);
  std::uint64_t seq = 0;
  std::int64_t next_ns = common::monotonic_ns();
  while (true) {
    const SpeedReadout r = speed_->read();
    sample.seq(seq++);
    sample.stamp_ns(r.stamp_ns);
    sample.valid(r.valid);
    sample.speed_mps(r.valid ? r.speed_mps : 0.0);
    if (r.valid) last_valid_speed_mps_.store(r.speed_mps);
    const bool ok = outputs_.write_speed(sample);
    {
      std::lock_guard lock(mutex_);
      ++counters_.speed_samples;
      if (!ok) ++counters_.write_failures;
      // Transitions only (never per sample): an operator reading the log sees when and why.
      if (r.valid != speed_valid_ || !speed_seen_) {
        if (r.valid) {
          std::fprintf(stderr, "flatsight-acquisition: speed %s answering\n", name.c_str());
        } else {
          std::fprintf(stderr, "flatsight-acquisition: speed %s invalid: %s\n", name.c_str(), r.error.c_str());
        }
      }
      speed_seen_ = true;
      speed_valid_ = r.valid;
      if (!r.valid) {
        ++counters_.speed_invalid;
        speed_message_ = "speed " + name + ": " + r.error;
      } else {
        speed_message_.clear();
      }
    }
    next_ns += period_ns;
    const std::int64_t now = common::monotonic_ns();
    if (next_ns < now) next_ns = now;  // a slow source (timeouts) is not caught up in a burst
    if (!sleep_unless_stopped(1e-9 * static_cast<double>(next_ns - now))) break;
  }
}

Status AcquisitionService::status() const {
  Status s;
  std::lock_guard lock(mutex_);
  s.counters = counters_;
  s.camera_connected = camera_connected_;
  s.rate_hz = rate_hz_;
  s.speed_mps = last_valid_speed_mps_.load();
  s.speed_valid = speed_valid_;
  std::string message = camera_message_;
  if (!speed_message_.empty()) message += (message.empty() ? "" : "; ") + speed_message_;
  if (playback_) {
    s.playback = true;
    s.playback_state = playback_->state();
    const auto& p = s.playback_state.progress;
    std::string played;
    if (s.playback_state.failed) {
      played = "playback of " + playback_->name() + " failed: " + p.last_error;
    } else if (!s.playback_state.active && p.finished) {
      played = "playback of " + playback_->name() + " ended: " + std::to_string(p.frames) + " frames, " +
               std::to_string(p.speed_samples) + " speed samples";
    }
    if (p.credit_timeouts > 0) {
      played += (played.empty() ? "" : "; ") + std::to_string(p.credit_timeouts) +
                " frames published without their strip profile's credit (flow control timed out)";
    }
    if (p.frames_undecodable > 0) {
      played += (played.empty() ? "" : "; ") + std::to_string(p.frames_undecodable) +
                " recorded frames did not decode (skipped): " + p.last_error;
    }
    if (!played.empty()) message += (message.empty() ? "" : "; ") + played;
  }
  s.message = message;
  if (playback_ && s.playback_state.failed) {
    s.state = dds::ServiceState::kError;
  } else if (!camera_connected_) {
    s.state = ever_connected_ || counters_.connect_failures > 0 ? dds::ServiceState::kError
                                                                : dds::ServiceState::kStarting;
  } else if (speed_seen_ && !speed_valid_) {
    s.state = dds::ServiceState::kWarning;
  } else if (playback_ && (s.playback_state.progress.frames_undecodable > 0 ||
                           s.playback_state.progress.credit_timeouts > 0)) {
    s.state = dds::ServiceState::kWarning;
  } else if (counters_.frames == 0) {
    s.state = dds::ServiceState::kStarting;
  } else {
    s.state = dds::ServiceState::kOk;
  }
  return s;
}

}  // namespace flatsight::acquisition
