// flatsight-integration: strip profiles + speed in, flatness profiles and strip events out
// (the paper's interframe stage).
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripDataPubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "flatsight/common/clock.hpp"
#include "flatsight/pipeline/integration_settings.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/health.hpp"
#include "flatsight/dds/signals.hpp"
#include "mapping.hpp"

namespace fs = flatsight;

namespace {
// The integration's worker takes strip profiles in batches, this far apart at most.
constexpr auto kBatchPause = std::chrono::milliseconds(4);
}  // namespace

int main(int argc, char** argv) {
  fs::dds::TerminationSignals signals;
  CLI::App app{"flatsight-integration: surface reconstruction and flatness. Subscribes "
               "flatsight/strip_profiles and flatsight/speed, publishes flatsight/flatness_profiles "
               "(I-units per fibre per interval) and flatsight/strip_events (head, tail, map)."};
  std::string config_path, out_dir, profiles;
  int domain = -1;
  bool quiet = false;
  app.add_option("--config", config_path, "service configuration (YAML, see deploy/config/integration.yaml)");
  app.add_option("--out", out_dir, "directory for each strip's profiles.csv and map.png (overrides out_dir)");
  std::string calibration;
  app.add_option("--calibration", calibration,
                 "the extraction's calibration.yaml, for the laser plane's angle (overrides calibration)");
  app.add_option("--domain", domain, "DDS domain (default: $FLATSIGHT_DOMAIN, else 0)");
  app.add_option("--dds-profiles", profiles, "Fast DDS XML profiles (default: $FLATSIGHT_DDS_PROFILES)");
  app.add_flag("--quiet", quiet, "do not print a line per profile on stderr");
  CLI11_PARSE(app, argc, argv);

  fs::pipeline::IntegrationSettings settings;
  std::vector<std::string> errors;
  if (!fs::pipeline::load_integration_settings(config_path, settings, &errors)) {
    for (const auto& e : errors) std::fprintf(stderr, "flatsight-integration: %s\n", e.c_str());
    return 2;
  }
  if (!out_dir.empty()) settings.out_dir = out_dir;
  if (!calibration.empty()) settings.calibration = calibration;
  std::string message;
  const bool plane_ok = fs::pipeline::apply_laser_plane(settings, &message);
  if (!message.empty()) std::fprintf(stderr, "flatsight-integration: %s\n", message.c_str());
  if (!plane_ok) return 2;

  fs::dds::ParticipantOptions options;
  options.domain = domain;
  options.profiles_file = profiles;
  options.name = "flatsight-integration";
  std::string error;
  auto participant = fs::dds::Participant::create(options, &error);
  if (!participant) {
    std::fprintf(stderr, "flatsight-integration: %s\n", error.c_str());
    return 1;
  }
  int rc = 0;
  try {
    fs::pipeline::StripIntegrator integrator(settings.params);
    // A restart (systemd's Restart=, a crash) numbers on from the strips already on disk instead
    // of writing over strip-1's files.
    const std::uint64_t strips_before =
        fs::pipeline::highest_strip_number(settings.out_dir, settings.params.strip_id_prefix);
    integrator.continue_numbering(strips_before);
    if (strips_before > 0) {
      std::fprintf(stderr, "flatsight-integration: %s holds %s-1 to %s-%llu: the next strip is %s-%llu\n",
                   settings.out_dir.c_str(), settings.params.strip_id_prefix.c_str(),
                   settings.params.strip_id_prefix.c_str(), static_cast<unsigned long long>(strips_before),
                   settings.params.strip_id_prefix.c_str(), static_cast<unsigned long long>(strips_before + 1));
    }
    fs::pipeline::StripFiles files(settings.out_dir);
    fs::dds::HealthPublisher health(*participant, "integration");
    fs::dds::Reader<fs::idl::StripProfilePubSubType> strip_profiles(
        *participant, fs::dds::kStripProfilesTopic, 256, fs::common::OverflowPolicy::kDropNewest);
    fs::dds::Reader<fs::idl::SpeedSamplePubSubType> speed(*participant, fs::dds::kSpeedTopic, 1024,
                                                         fs::common::OverflowPolicy::kDropNewest);
    // The PLC's id of the next strip (through the hmi-bridge); transient local, so an integration
    // started after the PLC wrote it still names the strip by it.
    fs::dds::Reader<fs::idl::StripDataPubSubType> strip_data(*participant, fs::dds::kStripDataTopic, 16);
    fs::dds::Writer<fs::idl::FlatnessProfilePubSubType> flatness_out(*participant,
                                                                     fs::dds::kFlatnessProfilesTopic);
    fs::dds::Writer<fs::idl::StripEventPubSubType> events_out(*participant, fs::dds::kStripEventsTopic);
    // Counters written by the worker and read by the health thread; the integrator's own counters
    // are copied into atomics by the worker after each frame (the integrator is not thread-safe).
    std::atomic<std::uint64_t> published{0}, flagged{0}, events{0};
    std::atomic<std::uint64_t> speed_invalid{0}, speed_rejected{0}, frames_rejected{0}, spikes{0}, strips{0},
        head_restarts{0}, strip_ids_refused{0};
    // Losses: frames absent from the numbering, restarts of the frame source, stretches of strip
    // left out (holes, and their length in mm), strips joined under way.
    std::atomic<std::uint64_t> frames_missing{0}, source_restarts{0}, holes{0}, hole_mm{0}, strips_joined{0};
    auto copy_integrator_counters = [&] {
      frames_missing = integrator.integrator().frames_missing_total();
      source_restarts = integrator.integrator().source_restarts();
      holes = integrator.integrator().holes();
      hole_mm = static_cast<std::uint64_t>(std::llround(integrator.integrator().hole_m() * 1000.0));
      strips_joined = integrator.strips_joined();
      speed_invalid = integrator.speed_invalid();
      speed_rejected = integrator.integrator().speed_rejected();
      frames_rejected = integrator.integrator().frames_rejected();
      spikes = integrator.spikes_rejected();
      strips = integrator.strips();
      head_restarts = integrator.head_restarts();
    };
    health.on_report([&](fs::dds::HealthPublisher& h) {
      h.set_counter("strip_profiles_received", strip_profiles.received());
      // Matched peers: 0 means the link is not up yet (what reaches it before is lost).
      h.set_counter("strip_profiles_writers", static_cast<std::uint64_t>(strip_profiles.matched()));
      h.set_counter("speed_writers", static_cast<std::uint64_t>(speed.matched()));
      h.set_counter("strip_profiles_dropped", strip_profiles.dropped());
      h.set_counter("speed_received", speed.received());
      h.set_counter("speed_dropped", speed.dropped());
      h.set_counter("speed_invalid", speed_invalid.load());
      h.set_counter("speed_rejected", speed_rejected.load());
      h.set_counter("frames_rejected", frames_rejected.load());
      h.set_counter("fibre_spikes_rejected", spikes.load());
      h.set_counter("profiles_published", published.load());
      h.set_counter("profiles_flagged", flagged.load());
      h.set_counter("strips", strips.load());
      h.set_counter("head_restarts", head_restarts.load());
      h.set_counter("strip_events", events.load());
      h.set_counter("strip_data_received", strip_data.received());
      h.set_counter("strip_ids_refused", strip_ids_refused.load());
      h.set_counter("frames_missing", frames_missing.load());
      h.set_counter("source_restarts", source_restarts.load());
      h.set_counter("holes", holes.load());
      h.set_counter("hole_mm", hole_mm.load());
      h.set_counter("strips_joined", strips_joined.load());
    });
    health.set_state(fs::dds::ServiceState::kOk);
    std::fprintf(stderr, "flatsight-integration: running on domain %d, %d fibres, intervals of %.2f m\n",
                 participant->domain(), settings.params.layout.fibre_count,
                 settings.params.integration.interval_m);

    fs::pipeline::StripProfileData data;
    fs::flatness::FlatnessProfile profile;
    fs::pipeline::StripEventData event;
    fs::idl::FlatnessProfile profile_out;
    fs::idl::StripEvent event_out;
    auto publish_results = [&](std::int64_t received_ns) {
      while (integrator.pop_profile(profile)) {
        fs::integration::to_idl(profile, profile_out);
        flatness_out.write(profile_out);
        ++published;
        if (profile.quality.flags != 0) ++flagged;
        if (!files.profile(profile, &error)) std::fprintf(stderr, "flatsight-integration: %s\n", error.c_str());
        if (received_ns > 0) health.latency().record_us((fs::common::monotonic_ns() - received_ns) / 1000.0);
        if (!quiet) {
          std::fprintf(stderr, "%s\n", fs::pipeline::describe_profile(profile).c_str());
        }
      }
      while (integrator.pop_event(event)) {
        fs::integration::to_idl(event, event_out);
        events_out.write(event_out);
        ++events;
        if (event.kind == fs::pipeline::StripEventData::Kind::kTailOut) {
          // The map's width: configured, else the strip's mean measured width (event.width_mm).
          std::string png;
          if (!files.tail(event, settings.map_width_mm, &png, &error)) {
            std::fprintf(stderr, "flatsight-integration: map of %s: %s\n", event.strip_id.c_str(), error.c_str());
          } else if (!png.empty()) {
            std::fprintf(stderr, "flatsight-integration: map of %s in %s\n", event.strip_id.c_str(), png.c_str());
          }
          std::fprintf(stderr, "%s\n", fs::pipeline::describe_tail(event).c_str());
        } else {
          std::fprintf(stderr, "strip %s head in%s\n", event.strip_id.c_str(),
                       event.head_missed ? " (joined under way: the strip was under the laser before the first "
                                           "frame; positions count from here, profiles flagged 128)"
                                         : "");
        }
      }
    };

    auto take_strip_data = [&] {
      while (auto d = strip_data.pop_for(std::chrono::milliseconds(0))) {
        const std::string id = d->sample.strip_id().to_string();
        if (integrator.set_next_strip_id(id)) {
          std::fprintf(stderr, "flatsight-integration: the next strip is '%s' (%s, width %.1f mm, thickness %.3f mm)%s\n",
                       id.c_str(), d->sample.origin().c_str(), d->sample.width_mm(), d->sample.thickness_mm(),
                       integrator.strip_active() ? "; the strip being measured keeps its id" : "");
        } else {
          ++strip_ids_refused;
          std::fprintf(stderr,
                       "flatsight-integration: strip id '%s' from %s refused: expected 1 to 64 letters, digits, "
                       "'-', '_' or '.', not starting with '.'\n",
                       id.c_str(), d->sample.origin().c_str());
        }
      }
    };
    // Speed first, so that a frame finds the samples that bracket it.
    auto take_speed = [&] {
      while (auto s = speed.pop_for(std::chrono::milliseconds(0))) {
        integrator.add_speed(s->sample.stamp_ns(), s->sample.speed_mps(), s->sample.valid());
      }
    };
    // One strip profile; false when none came within `wait`.
    auto take_profile = [&](std::chrono::milliseconds wait) {
      auto item = strip_profiles.pop_for(wait);
      if (!item) return false;
      const auto start_ns = fs::common::monotonic_ns();
      take_strip_data();
      take_speed();
      fs::integration::from_idl(item->sample, data);
      integrator.add_profile(data);
      publish_results(item->received_ns);
      copy_integrator_counters();
      health.processing().record_us((fs::common::monotonic_ns() - start_ns) / 1000.0);
      return true;
    };
    while (!signals.requested()) {
      take_strip_data();
      take_speed();
      if (!take_profile(std::chrono::milliseconds(20))) continue;
      // Then what else has come, and a pause for the queue to fill: at high frame rates the worker
      // wakes a few hundred times a second instead of once per strip profile (each wake-up costs
      // more than integrating the profile; a flatness profile waits at most kBatchPause more).
      while (take_profile(std::chrono::milliseconds(0))) {
      }
      std::this_thread::sleep_for(kBatchPause);
    }
    // Stopping: what has already arrived is integrated too, so that nothing received is lost.
    take_speed();
    while (take_profile(std::chrono::milliseconds(0))) {
    }
    integrator.finish(fs::common::monotonic_ns());
    publish_results(0);
    health.on_report(nullptr);  // what it reads is destroyed before the publisher
    strip_profiles.close();
    speed.close();
    std::fprintf(stderr, "flatsight-integration: stopping (%llu profiles published)\n",
                 static_cast<unsigned long long>(published.load()));
  } catch (const std::exception& e) {
    // A reader or writer refused at start (DDS Security's permissions, a bad QoS profile): said,
    // and the participant is still closed, which an abort would not do.
    std::fprintf(stderr, "flatsight-integration: %s\n", e.what());
    rc = 1;
  }
  participant.reset();
  return rc;
}
