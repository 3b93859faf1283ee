// flatsight-acquisition: frames from a camera source and speed from a speed source, published on
// flatsight/frames and flatsight/speed, the frame rate following the strip speed.
#include <CLI/CLI.hpp>

#include <atomic>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>

#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "flatsight/acquisition/config.hpp"
#include "flatsight/acquisition/frame_mapping.hpp"
#include "flatsight/acquisition/service.hpp"
#include "flatsight/acquisition/sources.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/dds/health.hpp"
#include "flatsight/dds/signals.hpp"
#include "flatsight/dds/topics.hpp"

namespace acq = flatsight::acquisition;
namespace fsdds = flatsight::dds;

namespace {

/// With flow control (a playback at rate max), the wait after the extraction's endpoints matched
/// and before the first frame: Fast DDS 2.9 repairs a lost endpoint announcement at the next
/// heartbeat of its builtin endpoint writers, every 1 s.
constexpr double kFlowControlSettleS = 1.2;

class DdsOutputs final : public acq::Outputs {
 public:
  DdsOutputs(fsdds::Participant& participant, const acq::FramesConfig& frames)
      : frames_(participant, fsdds::kFramesTopic),
        speed_(participant, fsdds::kSpeedTopic),
        zlib_(frames.encoding == "zlib"),
        zlib_level_(frames.zlib_level),
        roi_top_(static_cast<std::uint32_t>(frames.roi_top)),
        roi_height_(static_cast<std::uint32_t>(frames.roi_height)) {}
  // Called by one worker (the camera's or the playback's) at a time.
  bool write_frame(const flatsight::idl::Frame& frame) override {
    const flatsight::idl::Frame* out = &frame;
    if (roi_height_ > 0 && frame.encoding() == flatsight::idl::FrameEncoding::RAW) {
      std::string error;
      if (!acq::crop_frame_rows(frame, roi_top_, roi_height_, cropped_, &error)) {
        // Not sent: a full frame in its place would hide the misconfiguration.
        if (roi_errors_++ == 0) std::fprintf(stderr, "flatsight-acquisition: error: %s\n", error.c_str());
        return false;
      }
      out = &cropped_;
    }
    if (zlib_ && out->encoding() == flatsight::idl::FrameEncoding::RAW) {
      if (acq::encode_frame_zlib(*out, zlib_level_, encoded_)) {
        out = &encoded_;
      } else {
        ++encode_failures_;
      }
    }
    frame_bytes_ += out->pixels().size();
    return frames_.write(*out);
  }
  bool write_speed(const flatsight::idl::SpeedSample& sample) override { return speed_.write(sample); }
  int frame_readers() const { return frames_.matched(); }
  int speed_readers() const { return speed_.matched(); }
  /// Bytes of pixels published (after encoding), and frames sent RAW because encoding failed.
  std::uint64_t frame_bytes() const { return frame_bytes_.load(); }
  std::uint64_t encode_failures() const { return encode_failures_.load(); }

 private:
  fsdds::Writer<fsdds::FrameTypeSupport> frames_;
  fsdds::Writer<flatsight::idl::SpeedSamplePubSubType> speed_;
  const bool zlib_;
  const int zlib_level_;
  const std::uint32_t roi_top_;
  const std::uint32_t roi_height_;
  std::uint64_t roi_errors_ = 0;  // frames.roi_* beyond the frame (logged once, frames not sent)
  flatsight::idl::Frame cropped_;  // reused, as encoded_
  flatsight::idl::Frame encoded_;  // reused: its pixel buffer keeps its capacity
  std::atomic<std::uint64_t> frame_bytes_{0};
  std::atomic<std::uint64_t> encode_failures_{0};
};

/// Frames per second measured between two health reports.
class FrameRateMeter {
 public:
  std::uint64_t update(std::uint64_t frames) {
    const std::int64_t now = flatsight::common::monotonic_ns();
    if (last_ns_ != 0 && now > last_ns_) {
      fps_ = static_cast<std::uint64_t>(static_cast<double>(frames - last_frames_) * 1e9 /
                                            static_cast<double>(now - last_ns_) + 0.5);
    }
    last_ns_ = now;
    last_frames_ = frames;
    return fps_;
  }

 private:
  std::int64_t last_ns_ = 0;
  std::uint64_t last_frames_ = 0;
  std::uint64_t fps_ = 0;
};

void publish_status(const acq::Status& s, FrameRateMeter& meter, fsdds::HealthPublisher& health) {
  const auto& c = s.counters;
  health.set_counter("frames_per_s", meter.update(c.frames));
  health.set_counter("frames", c.frames);
  health.set_counter("grab_errors", c.grab_errors);
  health.set_counter("grab_timeouts", c.grab_timeouts);
  health.set_counter("camera_lost", c.camera_lost);
  health.set_counter("connect_failures", c.connect_failures);
  health.set_counter("reconnects", c.reconnects);
  health.set_counter("camera_connected", s.camera_connected ? 1 : 0);
  health.set_counter("rate_changes", c.rate_changes);
  health.set_counter("rate_errors", c.rate_errors);
  health.set_counter("rate_mhz", static_cast<std::uint64_t>(s.rate_hz * 1000.0 + 0.5));
  health.set_counter("speed_samples", c.speed_samples);
  health.set_counter("speed_invalid", c.speed_invalid);
  health.set_counter("speed_valid", s.speed_valid ? 1 : 0);
  health.set_counter("speed_mmps",
                     s.speed_mps > 0.0 ? static_cast<std::uint64_t>(s.speed_mps * 1000.0 + 0.5) : 0);
  health.set_counter("write_failures", c.write_failures);
  if (s.playback) {
    const auto& p = s.playback_state.progress;
    health.set_counter("playback_active", s.playback_state.active ? 1 : 0);
    health.set_counter("playback_passes", p.passes);
    health.set_counter("playback_position_ms", p.position_ns / 1'000'000);
    health.set_counter("playback_duration_ms", p.duration_ns / 1'000'000);
    health.set_counter("playback_frames_undecodable", p.frames_undecodable);
    health.set_counter("playback_samples_undecodable", p.samples_undecodable);
    health.set_counter("playback_credit_timeouts", p.credit_timeouts);
    health.set_counter("playback_schedule_resets", p.schedule_resets);
  }
  health.set_state(s.state, s.message);
}

}  // namespace

int main(int argc, char** argv) {
  fsdds::TerminationSignals signals;  // first, so that every thread inherits the blocked mask

  CLI::App app{
      "flatsight-acquisition: publishes camera frames on flatsight/frames and strip speed on\n"
      "flatsight/speed; the frame rate follows the speed (rate = speed * camera.frames_per_m,\n"
      "within the camera's limits). Runs until SIGINT or SIGTERM. See docs/acquisition.md."};
  std::string config_file;
  int domain = -1;
  std::string profiles;
  double wait_for_readers_s = 0.0;
  int frame_readers = 1, speed_readers = 1;
  bool exit_when_played = false;
  app.add_option("--config", config_file, "configuration file (e.g. deploy/config/acquisition.yaml)")
      ->required();
  app.add_option("--domain", domain, "DDS domain (default: $FLATSIGHT_DOMAIN, else 0)")
      ->check(CLI::Range(0, 232));
  app.add_option("--dds-profiles", profiles,
                 "Fast DDS XML profiles (default: $FLATSIGHT_DDS_PROFILES, else Fast DDS defaults)");
  app.add_option("--wait-for-readers", wait_for_readers_s,
                 "start the camera only once flatsight/frames and flatsight/speed each have a reader, waiting "
                 "at most SECONDS (then start anyway, with a warning); 0, the default: start at once. With the "
                 "emulator the strip's head then comes after its head gap, not while nobody listens")
      ->check(CLI::Range(0.0, 600.0));
  app.add_option("--frame-readers", frame_readers,
                 "with --wait-for-readers: the readers flatsight/frames must have (default 1, the extraction)")
      ->check(CLI::Range(1, 64));
  app.add_option("--speed-readers", speed_readers,
                 "with --wait-for-readers: the readers flatsight/speed must have (default 1, the integration; "
                 "a recording with flatsight echo that must hold the first sample adds one)")
      ->check(CLI::Range(1, 64));
  app.add_flag("--exit-when-played", exit_when_played,
               "with a recording source (camera.source or speed.source 'recording', no loop): exit 0 once the "
               "recording has been played to its end (after 1 s for the last samples to reach their readers)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }

  const acq::ConfigLoad load = acq::load_config_file(config_file);
  if (!load.ok()) {
    std::fprintf(stderr, "flatsight-acquisition: %s\n", load.errors.front().c_str());
    return 2;
  }
  const acq::AcquisitionConfig& config = load.config;

  std::string error;
  fsdds::ParticipantOptions options;
  options.profiles_file = profiles;
  options.domain = domain;
  options.name = "flatsight-acquisition";
  auto participant = fsdds::Participant::create(options, &error);
  if (!participant) {
    std::fprintf(stderr, "flatsight-acquisition: %s\n", error.c_str());
    return 1;
  }

  int rc = 0;
  try {
    DdsOutputs outputs(*participant, config.frames);
    // Before the sources: the emulator's scenario time 0 is when they are made.
    if (wait_for_readers_s > 0.0) {
      std::fprintf(stderr,
                   "flatsight-acquisition: waiting up to %.1f s for %d reader(s) of flatsight/frames and %d of "
                   "flatsight/speed\n",
                   wait_for_readers_s, frame_readers, speed_readers);
      const auto until = std::chrono::steady_clock::now() +
                         std::chrono::milliseconds(static_cast<std::int64_t>(wait_for_readers_s * 1000.0));
      while ((outputs.frame_readers() < frame_readers || outputs.speed_readers() < speed_readers) &&
             std::chrono::steady_clock::now() < until) {
        if (signals.wait_for(std::chrono::milliseconds(10))) return 0;
      }
      if (outputs.frame_readers() < frame_readers || outputs.speed_readers() < speed_readers) {
        std::fprintf(stderr,
                     "flatsight-acquisition: WARNING: after %.1f s flatsight/frames has %d reader(s) and "
                     "flatsight/speed %d: starting anyway\n",
                     wait_for_readers_s, outputs.frame_readers(), outputs.speed_readers());
      }
    }
    // The sources come after the DDS entities, so that the emulator's scenario time 0 is close
    // to when frames start flowing rather than before the participant's set-up.
    acq::Sources sources = acq::make_sources(config, &error);
    if (!sources.camera && !sources.playback) {
      std::fprintf(stderr, "flatsight-acquisition: %s\n", error.c_str());
      return 2;
    }
    for (const auto& warning : sources.warnings) {
      std::fprintf(stderr, "flatsight-acquisition: WARNING: %s\n", warning.c_str());
    }
    if (exit_when_played && (!sources.playback || config.camera.recording.loop)) {
      std::fprintf(stderr, "flatsight-acquisition: --exit-when-played needs a recording source without loop\n");
      return 2;
    }
    fsdds::HealthPublisher health(*participant, "acquisition",
                                  std::chrono::milliseconds(config.health_period_ms));
    const std::string camera_name = sources.camera ? sources.camera->name() : sources.playback->name();
    const std::string speed_name = sources.speed                                   ? sources.speed->name()
                                   : sources.playback && sources.playback->plays_speed() ? sources.playback->name()
                                                                                         : "none";
    acq::AcquisitionService service(config.camera, config.speed, std::move(sources.camera),
                                    std::move(sources.speed), outputs, &health.processing(),
                                    &health.latency(), std::move(sources.playback));
    // Flow control of a playback at rate max: the extraction's strip profile of a frame is its
    // credit (one per frame it processed; a frame it skipped is acknowledged by the next one's).
    std::unique_ptr<fsdds::Reader<flatsight::idl::StripProfilePubSubType>> credits;
    std::atomic<bool> credits_stop{false};
    std::thread credits_thread;
    if (service.wants_frame_credits()) {
      credits = std::make_unique<fsdds::Reader<flatsight::idl::StripProfilePubSubType>>(
          *participant, fsdds::kStripProfilesTopic, 256);
      credits_thread = std::thread([&] {
        while (!credits_stop.load()) {
          auto item = credits->pop_for(std::chrono::milliseconds(100));
          if (item) service.acknowledge_frame(item->sample.frame_seq());
        }
      });
      // A credit written before its writer knows this reader is lost, and the frame it answers
      // then waits out credit_timeout_s: the playback starts once a writer of strip profiles (the
      // extraction) has matched.
      const auto wait_ms = std::chrono::milliseconds(static_cast<std::int64_t>(std::max(wait_for_readers_s, 10.0) * 1000.0));
      std::fprintf(stderr, "flatsight-acquisition: flow control: waiting up to %.1f s for a writer of %s\n",
                   static_cast<double>(wait_ms.count()) / 1000.0, fsdds::kStripProfilesTopic);
      const auto credits_until = std::chrono::steady_clock::now() + wait_ms;
      while (credits->matched() < 1 && std::chrono::steady_clock::now() < credits_until) {
        if (signals.wait_for(std::chrono::milliseconds(10))) break;
      }
      if (credits->matched() < 1 && !signals.signal()) {
        std::fprintf(stderr,
                     "flatsight-acquisition: WARNING: no writer of %s (the extraction) after %.1f s: frames will "
                     "wait for credits that may never come (each up to credit_timeout_s)\n",
                     fsdds::kStripProfilesTopic, static_cast<double>(wait_ms.count()) / 1000.0);
      } else if (credits->matched() >= 1) {
        // This side has matched the extraction's endpoints; its reader of frames may match this
        // writer up to one endpoint heartbeat of Fast DDS later (1 s, when the first announcement
        // was lost: docs/deployment.md, Faults), and a frame written before is lost to it. A
        // playback that must not lose one waits that long once, before its first frame.
        std::fprintf(stderr, "flatsight-acquisition: flow control: %s matched; first frame in %.1f s\n",
                     fsdds::kStripProfilesTopic, kFlowControlSettleS);
        static_cast<void>(signals.wait_for(std::chrono::milliseconds(static_cast<std::int64_t>(kFlowControlSettleS * 1000.0))));
      }
    }
    FrameRateMeter meter;
    health.on_report([&service, &meter, &outputs](fsdds::HealthPublisher& h) {
      publish_status(service.status(), meter, h);
      // Matched peers: 0 means nobody receives what is published.
      h.set_counter("frames_readers", static_cast<std::uint64_t>(outputs.frame_readers()));
      h.set_counter("speed_readers", static_cast<std::uint64_t>(outputs.speed_readers()));
      // Bytes per frame on the wire: frame_bytes / frames (pixels only, after frames.encoding).
      h.set_counter("frame_bytes", outputs.frame_bytes());
      h.set_counter("frames_encode_failures", outputs.encode_failures());
    });
    std::fprintf(stderr, "flatsight-acquisition: domain %d, camera %s, speed %s\n", participant->domain(),
                 camera_name.c_str(), speed_name.c_str());
    service.start();
    bool played = false;
    while (!signals.wait_for(std::chrono::milliseconds(exit_when_played ? 100 : 500))) {
      if (!exit_when_played) continue;
      const auto s = service.status();
      if (!s.playback_state.active) {
        played = true;
        break;
      }
    }
    if (played) {
      const auto p = service.status().playback_state.progress;
      std::fprintf(stderr, "flatsight-acquisition: %s played to its end%s\n", camera_name.c_str(),
                   p.finished ? "" : (": " + p.last_error).c_str());
      if (!p.finished) rc = 1;
      signals.wait_for(std::chrono::seconds(1));
    } else {
      std::fprintf(stderr, "flatsight-acquisition: signal %d, stopping\n", signals.signal());
    }
    service.stop();
    credits_stop = true;
    if (credits_thread.joinable()) credits_thread.join();
    const auto s = service.status();
    std::fprintf(stderr, "flatsight-acquisition: %llu frames, %llu speed samples, %llu reconnects\n",
                 static_cast<unsigned long long>(s.counters.frames),
                 static_cast<unsigned long long>(s.counters.speed_samples),
                 static_cast<unsigned long long>(s.counters.reconnects));
    if (s.playback) {
      const auto& p = s.playback_state.progress;
      std::fprintf(stderr,
                   "flatsight-acquisition: playback: %llu passes, %llu frames undecodable (skipped), %llu "
                   "credit timeouts, %llu write failures\n",
                   static_cast<unsigned long long>(p.passes), static_cast<unsigned long long>(p.frames_undecodable),
                   static_cast<unsigned long long>(p.credit_timeouts),
                   static_cast<unsigned long long>(s.counters.write_failures));
    }
    health.on_report(nullptr);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flatsight-acquisition: %s\n", e.what());
    rc = 1;
  }
  return rc;
}
