// flatsight integrate: the integration service's processing, off line, on strip profiles and
// speed recorded with `flatsight echo` (one JSON object per line): the same configuration, the
// same library code (libs/pipeline StripIntegrator) and the same strip files as the live service.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flatsight/pipeline/integration_settings.hpp"
#include "flatsight/pipeline/strip_integrator.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {

using nlohmann::json;

/// A field of one JSON line, with the file, line and field named in every error.
class Line {
 public:
  Line(const std::string& file, std::size_t number, const json& object)
      : file_(file), number_(number), object_(object) {}

  const json& field(const char* key) const {
    const auto it = object_.find(key);
    if (it == object_.end()) fail(key, "present");
    return *it;
  }
  /// A number; null (how echo writes a value that is not a number) is NaN.
  double number(const char* key) const {
    const json& v = field(key);
    if (v.is_null()) return std::numeric_limits<double>::quiet_NaN();
    if (!v.is_number()) fail(key, "a number");
    return v.get<double>();
  }
  template <typename T>
  T integer(const char* key) const {
    const json& v = field(key);
    if (!v.is_number_integer()) fail(key, "an integer");
    return v.get<T>();
  }
  bool boolean(const char* key) const {
    const json& v = field(key);
    if (!v.is_boolean()) fail(key, "true or false");
    return v.get<bool>();
  }
  std::vector<float> floats(const char* key) const {
    const json& v = field(key);
    if (!v.is_array()) fail(key, "an array of numbers");
    std::vector<float> out;
    out.reserve(v.size());
    for (const auto& x : v) {
      if (x.is_null()) {
        out.push_back(std::numeric_limits<float>::quiet_NaN());
      } else if (x.is_number()) {
        out.push_back(static_cast<float>(x.get<double>()));
      } else {
        fail(key, "an array of numbers");
      }
    }
    return out;
  }
  std::vector<std::uint8_t> bytes(const char* key) const {
    const json& v = field(key);
    if (!v.is_array()) fail(key, "an array of integers 0-255");
    std::vector<std::uint8_t> out;
    out.reserve(v.size());
    for (const auto& x : v) {
      if (!x.is_number_integer() || x.get<std::int64_t>() < 0 || x.get<std::int64_t>() > 255) {
        fail(key, "an array of integers 0-255");
      }
      out.push_back(static_cast<std::uint8_t>(x.get<int>()));
    }
    return out;
  }

  [[noreturn]] void fail(const char* key, const char* expected) const {
    throw std::runtime_error(file_ + ":" + std::to_string(number_) + ": field '" + key + "': expected " + expected);
  }

 private:
  const std::string& file_;
  std::size_t number_;
  const json& object_;
};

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
  while (next_object(in, file, number, object)) {
    const Line line(file, number, object);
    gaps.add(line.integer<std::uint64_t>("seq"), number);
    out.push_back({line.integer<std::int64_t>("stamp_ns"), line.number("speed_mps"), line.boolean("valid")});
  }
  gaps.report(file, "seq");
  return out;
}

void read_profile(const Line& line, pipeline::StripProfileData& d) {
  d.frame_seq = line.integer<std::uint64_t>("frame_seq");
  d.stamp_ns = line.integer<std::int64_t>("stamp_ns");
  d.x_mm = line.floats("x_mm");
  d.z_mm = line.floats("z_mm");
  d.valid = line.bytes("valid");
  if (d.x_mm.size() != d.valid.size() || d.z_mm.size() != d.valid.size()) {
    line.fail("valid", "as many entries as x_mm and z_mm");
  }
  d.strip_present = line.boolean("strip_present");
  d.left_edge_mm = static_cast<float>(line.number("left_edge_mm"));
  d.right_edge_mm = static_cast<float>(line.number("right_edge_mm"));
  d.quality = static_cast<float>(line.number("quality"));
  d.columns_found = line.integer<std::uint32_t>("columns_found");
  d.gaps_filled = line.integer<std::uint32_t>("gaps_filled");
  d.splines_removed = line.integer<std::uint32_t>("splines_removed");
  d.residual_px = static_cast<float>(line.number("residual_px"));
  d.processing_us = static_cast<float>(line.number("processing_us"));
}

struct Options {
  std::string strip_profiles, speed, config, calibration, out;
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
  while (next_object(in, o.strip_profiles, line_number, object)) {
    read_profile(Line(o.strip_profiles, line_number, object), data);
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
      "service writes them. A recording of a live run gives that run's profiles, bit for bit.");
  auto o = std::make_shared<Options>();
  verb->add_option("--strip-profiles", o->strip_profiles, "strip profiles, JSON lines (flatsight echo)")
      ->required();
  verb->add_option("--speed", o->speed, "speed samples, JSON lines (flatsight echo)")->required();
  verb->add_option("--config", o->config, "the integration service's configuration (deploy/config/integration.yaml)");
  verb->add_option("--calibration", o->calibration,
                   "the extraction's calibration.yaml, for the laser plane's angle (overrides calibration)");
  verb->add_option("--out", o->out, "directory for each strip's profiles.csv and map.png (overrides out_dir)");
  verb->add_flag("--quiet", o->quiet, "print only the strips' summaries, not a line per profile");
  verb->callback([o, &exit_code] {
    try {
      exit_code = run(*o);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "flatsight integrate: %s\n", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace flatsight::tools
