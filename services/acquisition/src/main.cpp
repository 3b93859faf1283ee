// flatsight-acquisition: frames from a camera source and speed from a speed source, published on
// flatsight/frames and flatsight/speed, the frame rate following the strip speed.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include <flatsight/idl/SpeedSamplePubSubTypes.h>

#include "flatsight/acquisition/config.hpp"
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

class DdsOutputs final : public acq::Outputs {
 public:
  explicit DdsOutputs(fsdds::Participant& participant)
      : frames_(participant, fsdds::kFramesTopic), speed_(participant, fsdds::kSpeedTopic) {}
  bool write_frame(const flatsight::idl::Frame& frame) override { return frames_.write(frame); }
  bool write_speed(const flatsight::idl::SpeedSample& sample) override { return speed_.write(sample); }
  int frame_readers() const { return frames_.matched(); }
  int speed_readers() const { return speed_.matched(); }

 private:
  fsdds::Writer<fsdds::FrameTypeSupport> frames_;
  fsdds::Writer<flatsight::idl::SpeedSamplePubSubType> speed_;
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
    DdsOutputs outputs(*participant);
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
    if (!sources.camera) {
      std::fprintf(stderr, "flatsight-acquisition: %s\n", error.c_str());
      return 2;
    }
    fsdds::HealthPublisher health(*participant, "acquisition",
                                  std::chrono::milliseconds(config.health_period_ms));
    const std::string camera_name = sources.camera->name();
    const std::string speed_name = sources.speed ? sources.speed->name() : "none";
    acq::AcquisitionService service(config.camera, config.speed, std::move(sources.camera),
                                    std::move(sources.speed), outputs, &health.processing(),
                                    &health.latency());
    FrameRateMeter meter;
    health.on_report([&service, &meter, &outputs](fsdds::HealthPublisher& h) {
      publish_status(service.status(), meter, h);
      // Matched peers: 0 means nobody receives what is published.
      h.set_counter("frames_readers", static_cast<std::uint64_t>(outputs.frame_readers()));
      h.set_counter("speed_readers", static_cast<std::uint64_t>(outputs.speed_readers()));
    });
    std::fprintf(stderr, "flatsight-acquisition: domain %d, camera %s, speed %s\n", participant->domain(),
                 camera_name.c_str(), speed_name.c_str());
    service.start();
    while (!signals.wait_for(std::chrono::milliseconds(500))) {
    }
    std::fprintf(stderr, "flatsight-acquisition: signal %d, stopping\n", signals.signal());
    service.stop();
    const auto s = service.status();
    std::fprintf(stderr, "flatsight-acquisition: %llu frames, %llu speed samples, %llu reconnects\n",
                 static_cast<unsigned long long>(s.counters.frames),
                 static_cast<unsigned long long>(s.counters.speed_samples),
                 static_cast<unsigned long long>(s.counters.reconnects));
    health.on_report(nullptr);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flatsight-acquisition: %s\n", e.what());
    rc = 1;
  }
  return rc;
}
