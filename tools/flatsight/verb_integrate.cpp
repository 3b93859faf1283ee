// flatsight integrate: the integration service's processing, off line, on strip profiles and
// speed recorded with `flatsight echo` (one JSON object per line): the same configuration, the
// same library code (libs/pipeline StripIntegrator) and the same strip files as the live service.
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flatsight/dds/json.hpp"
#include "flatsight/pipeline/integration_settings.hpp"
#include "flatsight/pipeline/strip_integrator.hpp"
#include "mapping.hpp"
#include "replay.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {

using nlohmann::json;

/// Reads the next JSON object of `in`; false at the end. Blank lines are skipped.
bool next_object(std::istream& in, const std::string& file, std::size_t& number, json& out) {
  std::string text;
  while (std::getline(in, text)) {
    ++number;
    if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      out = json::parse(text);
    } catch (const json::parse_error& e) {
      throw std::runtime_error(file + ":" + std::to_string(number) + ": not a JSON object (" + e.what() + ")");
    }
    if (!out.is_object()) throw std::runtime_error(file + ":" + std::to_string(number) + ": not a JSON object");
    return true;
  }
  return false;
}

/// Gaps in a recording's sequence numbers: samples lost upstream (frames the extraction never got:
/// live saw the same gap) or by the recording (its reader joined late or fell behind: the replay
/// cannot give the live run's profiles there). Reported, not fatal.
struct SeqGaps {
  bool have = false;
  std::uint64_t last = 0, missing = 0;
  std::size_t count = 0, first_line = 0;
  void add(std::uint64_t seq, std::size_t line) {
    if (have && seq != last + 1) {
      if (count++ == 0) first_line = line;
      if (seq > last) missing += seq - last - 1;
    }
    have = true;
    last = seq;
  }
  void report(const std::string& file, const char* field) const {
    if (count == 0) return;
    std::fprintf(stderr,
                 "flatsight integrate: WARNING: %s: %zu gap(s) in %s (first at line %zu, %llu missing): samples "
                 "lost before the recording saw them, or by it (then the profiles there may differ from the "
                 "live run's)\n",
                 file.c_str(), count, field, first_line, static_cast<unsigned long long>(missing));
  }
};

struct SpeedReading {
  std::int64_t stamp_ns;
  double speed_mps;
  bool valid;
};

std::vector<SpeedReading> read_speed(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file + ": cannot be read");
  std::vector<SpeedReading> out;
  std::size_t number = 0;
  json object;
  SeqGaps gaps;
  idl::SpeedSample sample;
  std::string error;
  while (next_object(in, file, number, object)) {
    if (!dds::from_json(object, sample, &error)) throw std::runtime_error(file + ":" + std::to_string(number) + ": " + error);
    gaps.add(sample.seq(), number);
    out.push_back({sample.stamp_ns(), sample.speed_mps(), sample.valid()});
  }
  gaps.report(file, "seq");
  return out;
}

struct Options {
  std::string strip_profiles, speed, config, calibration, out, recording;
  bool quiet = false;
};

int run(const Options& o) {
  pipeline::IntegrationSettings settings;
  std::vector<std::string> errors;
  if (!pipeline::load_integration_settings(o.config, settings, &errors)) {
    for (const auto& e : errors) std::fprintf(stderr, "flatsight integrate: %s\n", e.c_str());
    return 2;
  }
  if (!o.calibration.empty()) settings.calibration = o.calibration;
  if (!o.out.empty()) settings.out_dir = o.out;
  if (settings.out_dir.empty()) {
    std::fprintf(stderr, "flatsight integrate: no output directory: give --out DIR (or out_dir in --config)\n");
    return 2;
  }
  std::string message;
  const bool plane_ok = pipeline::apply_laser_plane(settings, &message);
  if (!message.empty()) std::fprintf(stderr, "flatsight integrate: %s\n", message.c_str());
  if (!plane_ok) return 2;

  const std::vector<SpeedReading> speed = read_speed(o.speed);
  std::ifstream in(o.strip_profiles);
  if (!in) throw std::runtime_error(o.strip_profiles + ": cannot be read");

  pipeline::StripIntegrator integrator(settings.params);
  pipeline::StripFiles files(settings.out_dir);
  pipeline::StripProfileData data;
  flatness::FlatnessProfile profile;
  pipeline::StripEventData event;
  std::size_t next_speed = 0, frames = 0, profiles = 0, line_number = 0;
  std::int64_t last_stamp = 0;
  std::string error;
  auto drain = [&] {
    while (integrator.pop_profile(profile)) {
      ++profiles;
      if (!files.profile(profile, &error)) throw std::runtime_error(error);
      if (!o.quiet) {
        std::printf("%s\n", pipeline::describe_profile(profile).c_str());
      }
    }
    while (integrator.pop_event(event)) {
      if (event.kind != pipeline::StripEventData::Kind::kTailOut) {
        if (!o.quiet) std::printf("strip %s head in\n", event.strip_id.c_str());
        continue;
      }
      std::string png;
      if (!files.tail(event, settings.map_width_mm, &png, &error)) {
        throw std::runtime_error("map of " + event.strip_id + ": " + error);
      }
      std::printf("%s%s%s\n", pipeline::describe_tail(event).c_str(), png.empty() ? "" : ", map in ", png.c_str());
    }
  };
  json object;
  SeqGaps gaps;
  idl::StripProfile sample;
  while (next_object(in, o.strip_profiles, line_number, object)) {
    // The service's conversion from the topic type: the replay takes the live path.
    if (!dds::from_json(object, sample, &error)) {
      throw std::runtime_error(o.strip_profiles + ":" + std::to_string(line_number) + ": " + error);
    }
    integration::from_idl(sample, data);
    gaps.add(data.frame_seq, line_number);
    // Speed up to the frame's time first, as the service takes what has arrived before each
    // frame (the integrator waits for the samples that bracket a frame either way).
    while (next_speed < speed.size() && speed[next_speed].stamp_ns <= data.stamp_ns) {
      const auto& s = speed[next_speed++];
      integrator.add_speed(s.stamp_ns, s.speed_mps, s.valid);
    }
    integrator.add_profile(data);
    last_stamp = data.stamp_ns;
    drain();
    if (++frames % 2000 == 0) std::fprintf(stderr, "flatsight integrate: %zu strip profiles\n", frames);
  }
  while (next_speed < speed.size()) {
    const auto& s = speed[next_speed++];
    integrator.add_speed(s.stamp_ns, s.speed_mps, s.valid);
    drain();
  }
  integrator.finish(last_stamp);
  drain();
  gaps.report(o.strip_profiles, "frame_seq");
  std::fprintf(stderr,
               "flatsight integrate: %zu strip profiles, %zu speed samples: %zu flatness profiles in %s; %llu "
               "speed readings invalid, %llu frames rejected, %llu fibre spikes rejected\n",
               frames, speed.size(), profiles, settings.out_dir.c_str(),
               static_cast<unsigned long long>(integrator.speed_invalid()),
               static_cast<unsigned long long>(integrator.integrator().frames_rejected()),
               static_cast<unsigned long long>(integrator.spikes_rejected()));
  if (frames == 0) {
    std::fprintf(stderr, "flatsight integrate: %s: no strip profile\n", o.strip_profiles.c_str());
    return 1;
  }
  return 0;
}

}  // namespace

void add_integrate_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand(
      "integrate",
      "The integration service off line: strip profiles and speed recorded with `flatsight echo\n"
      "flatsight/strip_profiles` and `flatsight echo flatsight/speed` (one JSON object per line) through\n"
      "the service's configuration and library code, to DIR/<strip>/profiles.csv and map.png as the\n"
      "service writes them. A recording of a live run gives that run's profiles, bit for bit.\n"
      "With --recording, an MCAP recording of those topics instead (see flatsight replay).");
  auto o = std::make_shared<Options>();
  auto* profiles = verb->add_option("--strip-profiles", o->strip_profiles, "strip profiles, JSON lines (flatsight echo)");
  auto* speed = verb->add_option("--speed", o->speed, "speed samples, JSON lines (flatsight echo)");
  auto* recording = verb->add_option(
      "--recording", o->recording,
      "instead of --strip-profiles and --speed: an MCAP recording of flatsight/strip_profiles and\n"
      "flatsight/speed (the recorder's, or `flatsight replay --strip-profiles-out`)");
  recording->excludes(profiles)->excludes(speed);
  verb->add_option("--config", o->config, "the integration service's configuration (deploy/config/integration.yaml)");
  verb->add_option("--calibration", o->calibration,
                   "the extraction's calibration.yaml, for the laser plane's angle (overrides calibration)");
  verb->add_option("--out", o->out, "directory for each strip's profiles.csv and map.png (overrides out_dir)");
  verb->add_flag("--quiet", o->quiet, "print only the strips' summaries, not a line per profile");
  verb->callback([o, &exit_code] {
    try {
      if (!o->recording.empty()) {
        ReplayOptions r;
        r.recording = o->recording;
        r.integration_config = o->config;
        r.calibration = o->calibration;
        r.out = o->out;
        r.verbose = !o->quiet;
        r.integrate_only = true;
        if (r.out.empty()) {
          std::fprintf(stderr, "flatsight integrate: --recording needs --out DIR\n");
          exit_code = 2;
          return;
        }
        exit_code = run_replay(r);
        return;
      }
      if (o->strip_profiles.empty() || o->speed.empty()) {
        std::fprintf(stderr, "flatsight integrate: give --strip-profiles and --speed (JSON lines), or --recording\n");
        exit_code = 2;
        return;
      }
      exit_code = run(*o);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "flatsight integrate: %s\n", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace flatsight::tools
