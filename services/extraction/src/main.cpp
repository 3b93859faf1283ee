// flatsight-extraction: frames in, strip profiles out (the paper's intraframe stage).
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "flatsight/common/clock.hpp"
#include "flatsight/common/config.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/dds/health.hpp"
#include "flatsight/dds/signals.hpp"
#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/stripe/config.hpp"
#include "mapping.hpp"
#include "settings.hpp"

namespace {

// The 1 ms latency goal: a frame received to its profile published within 1 ms. Profiles slower
// than that are counted over the whole run, beside the windowed percentiles of health.
constexpr double kLatencyGoalUs = 1000.0;

}  // namespace

int main(int argc, char** argv) {
  namespace fs = flatsight;
  fs::dds::TerminationSignals signals;

  CLI::App app{"flatsight-extraction: laser stripe extraction. Subscribes flatsight/frames, publishes "
               "flatsight/strip_profiles (heights across the strip in mm, with validity and edges)."};
  std::string config_path;
  fs::extraction::Settings settings;
  int domain = -1;
  std::string profiles;
  app.add_option("--config", config_path, "service configuration (YAML, see deploy/config/extraction.yaml)");
  app.add_option("--calibration", settings.calibration, "calibration.yaml (overrides the configuration)");
  app.add_option("--domain", domain, "DDS domain (default: $FLATSIGHT_DOMAIN, else 0)");
  app.add_option("--dds-profiles", profiles, "Fast DDS XML profiles (default: $FLATSIGHT_DDS_PROFILES)");
  CLI11_PARSE(app, argc, argv);

  const std::string calibration_override = settings.calibration;
  std::vector<std::string> config_errors;
  if (!fs::extraction::load_settings(config_path, calibration_override, settings, config_errors)) {
    for (const auto& e : config_errors) std::fprintf(stderr, "flatsight-extraction: %s\n", e.c_str());
    return 2;
  }

  fs::pipeline::FrameProcessorParams params;
  std::string error;
  if (!fs::extraction::frame_processor_params(settings, params, &error)) {
    std::fprintf(stderr, "flatsight-extraction: %s\n", error.c_str());
    return 2;
  }
  fs::geometry::LaserPlaneLut lut;
  try {
    lut = fs::geometry::LaserPlaneLut::build(fs::geometry::read_calibration(settings.calibration).model);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flatsight-extraction: %s\n", e.what());
    return 2;
  }
  fs::pipeline::FrameProcessor processor(params, std::move(lut));

  fs::dds::ParticipantOptions options;
  options.domain = domain;
  options.profiles_file = profiles;
  options.name = "flatsight-extraction";
  auto participant = fs::dds::Participant::create(options, &error);
  if (!participant) {
    std::fprintf(stderr, "flatsight-extraction: %s\n", error.c_str());
    return 1;
  }
  int rc = 0;
  try {
    fs::dds::HealthPublisher health(*participant, "extraction");
    fs::dds::Reader<fs::dds::FrameTypeSupport> frames(*participant, fs::dds::kFramesTopic,
                                                      static_cast<std::size_t>(settings.queue_depth));
    fs::dds::Writer<fs::idl::StripProfilePubSubType> profiles_out(*participant,
                                                                  fs::dds::kStripProfilesTopic);
    {
      // Every frame the queue can hold, the one being worked on and the one being taken: made and
      // touched now, so that the resident memory is at its bound from the start, not growing by a
      // frame at each burst after a stall (8-bit frames of the calibration's size).
      fs::dds::FrameTypeSupport::type prototype;
      prototype.pixels().assign(static_cast<std::size_t>(processor.lut().width()) *
                                    static_cast<std::size_t>(processor.lut().height()),
                                std::uint8_t{0});
      frames.fill_spares(prototype, static_cast<std::size_t>(settings.queue_depth) + 2);
    }
    // Counters written by the worker and read by the health thread.
    std::atomic<std::uint64_t> published{0}, bad_frames{0}, no_strip{0}, rejected{0}, late{0};
    constexpr int kDefects = static_cast<int>(fs::extraction::FrameDefect::kSaturated) + 1;
    std::array<std::atomic<std::uint64_t>, kDefects> defects{};
    health.on_report([&](fs::dds::HealthPublisher& h) {
      h.set_counter("frames_received", frames.received());
      // Matched peers: 0 means the link is not up yet (what reaches it before is lost).
      h.set_counter("frames_writers", static_cast<std::uint64_t>(frames.matched()));
      h.set_counter("strip_profiles_readers", static_cast<std::uint64_t>(profiles_out.matched()));
      h.set_counter("frames_dropped", frames.dropped());
      h.set_counter("frames_dropped_queue", frames.queue_dropped());
      h.set_counter("frames_lost_dds", frames.dds_lost());
      h.set_counter("profiles_published", published.load());
      h.set_counter("frames_unusable", bad_frames.load());
      h.set_counter("frames_without_strip", no_strip.load());
      h.set_counter("frames_rejected", rejected.load());
      h.set_counter("profiles_over_1ms", late.load());
      // The health type carries p50/p99 only; the maxima over the same window go as counters.
      const auto max_us = [](const fs::common::LatencyStats& stats) {
        return static_cast<std::uint64_t>(std::llround(stats.summary().max_us));
      };
      h.set_counter("processing_max_us", max_us(h.processing()));
      h.set_counter("latency_max_us", max_us(h.latency()));
      for (int d = 1; d < kDefects; ++d) {
        const auto n = defects[static_cast<std::size_t>(d)].load();
        if (n > 0) {
          h.set_counter(std::string("frames_") +
                            fs::extraction::to_string(static_cast<fs::extraction::FrameDefect>(d)),
                        n);
        }
      }
    });
    health.set_state(fs::dds::ServiceState::kOk);
    std::fprintf(stderr, "flatsight-extraction: running on domain %d with %s\n", participant->domain(),
                 settings.calibration.c_str());

    std::vector<std::uint8_t> storage;
    cv::Mat image;
    fs::pipeline::StripProfileData profile;
    fs::idl::StripProfile sample;
    while (!signals.requested()) {
      auto item = frames.pop_for(std::chrono::milliseconds(100));
      if (!item) continue;
      const auto start_ns = fs::common::monotonic_ns();
      const auto defect = fs::extraction::decode_frame(item->sample, processor.lut().width(),
                                                        processor.lut().height(), storage, image);
      if (defect != fs::extraction::FrameDefect::kNone) {
        ++bad_frames;
        ++defects[static_cast<std::size_t>(defect)];
        frames.recycle(std::move(*item));
        continue;
      }
      const bool processed =
          processor.process(image, item->sample.seq(), item->sample.stamp_ns(), profile);
      const auto received_ns = item->received_ns;
      frames.recycle(std::move(*item));  // the image is not used past this point
      if (!processed) {
        ++bad_frames;
        ++rejected;
        continue;
      }
      if (!profile.strip_present) ++no_strip;
      const auto done_ns = fs::common::monotonic_ns();
      profile.processing_us = static_cast<float>((done_ns - start_ns) / 1000.0);
      fs::extraction::to_idl(profile, sample);
      profiles_out.write(sample);
      ++published;
      health.processing().record_us((done_ns - start_ns) / 1000.0);
      const double latency_us = (fs::common::monotonic_ns() - received_ns) / 1000.0;
      health.latency().record_us(latency_us);
      if (latency_us > kLatencyGoalUs) ++late;
    }
    health.on_report(nullptr);  // what it reads is destroyed before the publisher
    frames.close();
    std::fprintf(stderr, "flatsight-extraction: stopping (%llu profiles published, %llu frames unusable)\n",
                 static_cast<unsigned long long>(published.load()),
                 static_cast<unsigned long long>(bad_frames.load()));
  } catch (const std::exception& e) {
    // A reader or writer refused at start (DDS Security's permissions, a bad QoS profile): said,
    // and the participant is still closed, which an abort would not do.
    std::fprintf(stderr, "flatsight-extraction: %s\n", e.what());
    rc = 1;
  }
  participant.reset();
  return rc;
}
