// flatsight-integration: strip profiles + speed in, flatness profiles and strip events out
// (the paper's interframe stage).
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <CLI/CLI.hpp>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "flatsight/common/clock.hpp"
#include "flatsight/common/config.hpp"
#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/health.hpp"
#include "flatsight/dds/signals.hpp"
#include "mapping.hpp"

namespace {

namespace fs = flatsight;

struct Settings {
  fs::pipeline::StripIntegratorParams params;
  std::string calibration;  // the extraction's calibration.yaml: its laser plane's angle
  std::string out_dir;
  double map_width_mm = 0.0;  // 0: the strip's measured width
};

bool load_settings(const std::string& path, Settings& s) {
  auto config = path.empty() ? fs::common::Config::empty("(defaults)") : fs::common::Config::load_file(path);
  if (!config.error()) {
    auto& p = s.params;
    const int fibres = static_cast<int>(config.integer("fibres", p.layout.fibre_count, 1, 1024));
    p.layout.fibre_count = fibres;
    p.integration.fibre_count = fibres;
    p.layout.edge_margin_mm = config.number("edge_margin_mm", p.layout.edge_margin_mm, 0, 500);
    p.integration.interval_m = config.number("interval_m", p.integration.interval_m, 0.05, 1000);
    p.integration.overlap = config.number("overlap", p.integration.overlap, 0, 0.95);
    const std::string reference = config.choice("reference", "mean", {"shortest", "centre", "mean"});
    fs::flatness::parse_reference(reference, &p.integration.reference);
    p.integration.max_gap_m = config.number("max_gap_m", p.integration.max_gap_m, 0.001, 100);
    p.head_frames = static_cast<int>(config.integer("head_frames", p.head_frames, 1, 1000));
    p.head_width_tolerance_mm = config.number("head_width_tolerance_mm", p.head_width_tolerance_mm, 0.1, 500);
    p.tail_frames = static_cast<int>(config.integer("tail_frames", p.tail_frames, 1, 1000));
    p.strip_id_prefix = config.string("strip_id_prefix", p.strip_id_prefix);
    p.despike_mm = config.number("despike_mm", p.despike_mm, 0, 1000);
    s.calibration = config.string("calibration", s.calibration);
    s.out_dir = config.string("out_dir", s.out_dir);
    s.map_width_mm = config.number("map_width_mm", s.map_width_mm, 0, 5000);
    config.reject_unknown_keys();
    std::string error;
    if (config.errors().empty() && !p.validate(&error)) config.fail("(integration)", "valid parameters", error);
  }
  for (const auto& e : config.errors()) std::fprintf(stderr, "flatsight-integration: %s\n", e.c_str());
  return config.errors().empty();
}

// The strip's files: DIR/<strip>/profiles.csv (one row per fibre per interval) and map.csv/png.
class StripFiles {
 public:
  explicit StripFiles(std::string dir) : dir_(std::move(dir)) {}
  void profile(const fs::flatness::FlatnessProfile& p) {
    if (dir_.empty()) return;
    if (p.strip_id != strip_) {
      strip_ = p.strip_id;
      const auto d = std::filesystem::path(dir_) / strip_;
      std::filesystem::create_directories(d);
      csv_.close();
      csv_.open(d / "profiles.csv");
      fs::flatness::write_profiles_csv_header(csv_);
    }
    fs::flatness::write_profiles_csv_rows(csv_, p);
    csv_.flush();
  }
  void tail(const fs::pipeline::StripEventData& e, double width_mm) {
    if (dir_.empty() || e.map.rows() == 0) return;
    const auto d = std::filesystem::path(dir_) / e.strip_id;
    std::filesystem::create_directories(d);
    fs::flatness::MapRenderParams render;
    render.width_mm = width_mm > 0 ? width_mm : (e.width_mm > 0 ? e.width_mm : 1500.0);
    std::string error;
    if (!fs::flatness::render_map_png(e.map, render, (d / "map.png").string(), &error)) {
      std::fprintf(stderr, "flatsight-integration: map of %s: %s\n", e.strip_id.c_str(), error.c_str());
    } else {
      std::fprintf(stderr, "flatsight-integration: map of %s in %s\n", e.strip_id.c_str(),
                   (d / "map.png").c_str());
    }
  }

 private:
  std::string dir_;
  std::string strip_;
  std::ofstream csv_;
};

// The material under the laser line lies z tan(a) behind the line's foot: eq. (9) needs the angle
// a of the laser plane, from the same calibration file as the extraction's.
bool apply_laser_plane(Settings& s) {
  if (s.calibration.empty()) {
    std::fprintf(stderr, "flatsight-integration: WARNING: no calibration given: the laser plane is taken "
                         "as vertical (no correction of the material position)\n");
    s.params.integration.laser_tan = 0.0;
    return true;
  }
  try {
    const auto file = fs::geometry::read_calibration(s.calibration);
    if (!file.has_laser_plane) {
      std::fprintf(stderr, "flatsight-integration: %s: has no laser plane (an intrinsic-only calibration)\n",
                   s.calibration.c_str());
      return false;
    }
    s.params.integration.laser_tan = file.model.laser_plane().tan_angle();
    std::fprintf(stderr, "flatsight-integration: laser plane at %.3f degrees from the vertical (%s)\n",
                 file.model.laser_plane().angle_deg, s.calibration.c_str());
    return true;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flatsight-integration: %s\n", e.what());
    return false;
  }
}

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

  Settings settings;
  if (!load_settings(config_path, settings)) return 2;
  if (!out_dir.empty()) settings.out_dir = out_dir;
  if (!calibration.empty()) settings.calibration = calibration;
  if (!apply_laser_plane(settings)) return 2;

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
  {
    fs::pipeline::StripIntegrator integrator(settings.params);
    StripFiles files(settings.out_dir);
    fs::dds::HealthPublisher health(*participant, "integration");
    fs::dds::Reader<fs::idl::StripProfilePubSubType> strip_profiles(
        *participant, fs::dds::kStripProfilesTopic, 256, fs::common::OverflowPolicy::kDropNewest);
    fs::dds::Reader<fs::idl::SpeedSamplePubSubType> speed(*participant, fs::dds::kSpeedTopic, 1024,
                                                         fs::common::OverflowPolicy::kDropNewest);
    fs::dds::Writer<fs::idl::FlatnessProfilePubSubType> flatness_out(*participant,
                                                                     fs::dds::kFlatnessProfilesTopic);
    fs::dds::Writer<fs::idl::StripEventPubSubType> events_out(*participant, fs::dds::kStripEventsTopic);
    // Counters written by the worker and read by the health thread; the integrator's own counters
    // are copied into atomics by the worker after each frame (the integrator is not thread-safe).
    std::atomic<std::uint64_t> published{0}, flagged{0}, events{0};
    std::atomic<std::uint64_t> speed_invalid{0}, speed_rejected{0}, frames_rejected{0}, spikes{0}, strips{0},
        head_restarts{0};
    auto copy_integrator_counters = [&] {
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
        files.profile(profile);
        if (received_ns > 0) health.latency().record_us((fs::common::monotonic_ns() - received_ns) / 1000.0);
        if (!quiet) {
          std::fprintf(stderr, "profile strip=%s interval=%u %.1f-%.1f m defect=%s max=%.1f I quality=%s%s\n",
                       profile.strip_id.c_str(), profile.interval, profile.start_m, profile.end_m,
                       fs::flatness::to_string(profile.defect), profile.max_iunits,
                       profile.quality.usable ? "ok" : "unusable",
                       profile.quality.flags != 0 ? (" flags=" + std::to_string(profile.quality.flags)).c_str() : "");
        }
      }
      while (integrator.pop_event(event)) {
        fs::integration::to_idl(event, event_out);
        events_out.write(event_out);
        ++events;
        if (event.kind == fs::pipeline::StripEventData::Kind::kTailOut) {
          // The map's width: configured, else the strip's mean measured width (event.width_mm).
          files.tail(event, settings.map_width_mm);
          std::fprintf(stderr, "strip %s tail out: %.1f m, %u intervals, mean |I| %.2f, max %.1f I\n",
                       event.strip_id.c_str(), event.length_m, event.intervals, event.mean_abs_iunits,
                       event.max_iunits);
        } else {
          std::fprintf(stderr, "strip %s head in\n", event.strip_id.c_str());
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
      take_speed();
      fs::integration::from_idl(item->sample, data);
      integrator.add_profile(data);
      publish_results(item->received_ns);
      copy_integrator_counters();
      health.processing().record_us((fs::common::monotonic_ns() - start_ns) / 1000.0);
      return true;
    };
    while (!signals.requested()) {
      take_speed();
      take_profile(std::chrono::milliseconds(20));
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
  }
  participant.reset();
  return 0;
}
