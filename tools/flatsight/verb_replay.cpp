// flatsight replay: a recording through the whole chain off line (libs/pipeline, no DDS): frames and
// speed -> the extraction service's processing -> the integration service's -> per strip
// DIR/<strip>/profiles.csv and map.png, as the live services write them. Each sample takes the live
// path: CDR bytes -> the topic type -> the services' own conversions and library code, so the same
// recording gives the live run's profiles bit for bit. A recording of strip profiles (no frames)
// replays from the integration stage; `flatsight integrate --recording` is that stage alone.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <flatsight/idl/FramePubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripDataPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include <nlohmann/json.hpp>

#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/topics.hpp"
#include "flatsight/pipeline/integration_settings.hpp"
#include "flatsight/recording/mcap_reader.hpp"
#include "flatsight/recording/mcap_writer.hpp"
#include "emulated_recording.hpp"
#include "frame_stage.hpp"
#include "mapping.hpp"
#include "replay.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {

namespace fsys = std::filesystem;

std::string metadata_entry(const recording::McapReader& r, const std::string& name, const std::string& key) {
  for (const auto& m : r.metadata()) {
    if (m.name != name) continue;
    const auto it = m.entries.find(key);
    if (it != m.entries.end()) return it->second;
  }
  return {};
}

bool has_metadata(const recording::McapReader& r, const std::string& name) {
  for (const auto& m : r.metadata()) {
    if (m.name == name && m.entries.count("text") != 0) return true;
  }
  return false;
}

// A file given, else the text stored in the recording written to a file of the work directory,
// else none. `used` says which, for the user.
std::string choose_file(const std::string& given, const recording::McapReader& r, const std::string& meta,
                        const fsys::path& work, const std::string& fallback, std::string& used) {
  if (!given.empty()) {
    used = given + " (given)";
    return given;
  }
  if (has_metadata(r, meta)) {
    const std::string name = metadata_entry(r, meta, "file");
    const fsys::path out = work / (meta + ".yaml");
    std::ofstream f(out);
    f << metadata_entry(r, meta, "text");
    f.close();
    if (!f) throw std::runtime_error(out.string() + ": cannot write");
    used = "the recording's " + meta + " (" + (name.empty() ? "no file name" : name) + ")";
    return out.string();
  }
  used = fallback;
  return {};
}

class Progress {
 public:
  Progress(std::uint64_t total, bool enabled) : total_(total), enabled_(enabled && ::isatty(2) != 0) {
    start_ = std::chrono::steady_clock::now();
  }
  void update(std::uint64_t done) {
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    if (done != total_ && now - last_ < std::chrono::milliseconds(200)) return;
    last_ = now;
    const double s = std::chrono::duration<double>(now - start_).count();
    const double rate = s > 0 ? static_cast<double>(done) / s : 0.0;
    const double eta = rate > 0 ? static_cast<double>(total_ - std::min(done, total_)) / rate : 0.0;
    constexpr int kWidth = 30;
    const int filled = total_ == 0 ? kWidth : static_cast<int>(kWidth * static_cast<double>(done) / static_cast<double>(total_));
    std::string bar(static_cast<std::size_t>(std::min(filled, kWidth)), '#');
    bar.resize(kWidth, ' ');
    std::fprintf(stderr, "\r[%s] %llu/%llu frames  %.1f frames/s  ETA %.0f s ", bar.c_str(),
                 static_cast<unsigned long long>(done), static_cast<unsigned long long>(total_), rate, eta);
    if (done >= total_) std::fprintf(stderr, "\n");
  }
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::uint64_t total_;
  bool enabled_;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace

int run_replay(const ReplayOptions& o) {
  const char* me = o.integrate_only ? "flatsight integrate" : "flatsight replay";
  recording::McapReader reader;
  const recording::McapStatus st = reader.open(o.recording);
  if (!reader.has_header()) {
    std::fprintf(stderr, "%s: %s\n", me, st.message.c_str());
    return 2;
  }
  if (!st.ok()) {
    std::fprintf(stderr, "%s: WARNING: %s: replaying the %llu messages before the damage\n", me, st.message.c_str(),
                 static_cast<unsigned long long>(reader.counts().message_count));
  }
  std::map<std::uint16_t, std::string> topic_of;
  std::uint64_t frame_total = 0, profile_total = 0;
  for (const auto& [id, c] : reader.channels()) {
    if (c.message_encoding != "cdr") continue;
    topic_of[id] = c.topic;
    const auto n = reader.counts().channel_message_counts.count(id) ? reader.counts().channel_message_counts.at(id) : 0;
    if (c.topic == dds::kFramesTopic) frame_total += n;
    if (c.topic == dds::kStripProfilesTopic) profile_total += n;
  }
  // Frames present: the whole chain (recorded strip profiles are the live run's output, not
  // input). Otherwise strip profiles from the integration stage.
  const bool from_frames = !o.integrate_only && frame_total > 0;
  if (!from_frames && profile_total == 0) {
    std::fprintf(stderr, "%s: %s: no %s%s to replay\n", me, o.recording.c_str(),
                 o.integrate_only ? "" : "flatsight/frames and no ", dds::kStripProfilesTopic);
    return 2;
  }

  const fsys::path work = fsys::temp_directory_path() / ("flatsight-replay-" + std::to_string(::getpid()));
  fsys::create_directories(work);
  struct Cleanup {
    fsys::path p;
    ~Cleanup() {
      std::error_code ec;
      fsys::remove_all(p, ec);
    }
  } cleanup{work};

  std::string cal_used, ext_used, int_used;
  const std::string calibration =
      choose_file(o.calibration, reader, "flatsight.calibration", work, "", cal_used);
  const std::string extraction_config =
      o.integrate_only ? std::string()
                       : choose_file(o.extraction_config, reader, "flatsight.config.extraction", work,
                                     "the built-in defaults (as deploy/config/extraction.yaml)", ext_used);
  const std::string integration_config =
      choose_file(o.integration_config, reader, "flatsight.config.integration", work,
                  "the built-in defaults (as deploy/config/integration.yaml)", int_used);

  // Integration: the service's configuration, with the calibration of the run for its laser plane.
  pipeline::IntegrationSettings isettings;
  std::vector<std::string> errors;
  if (!pipeline::load_integration_settings(integration_config, isettings, &errors)) {
    for (const auto& e : errors) std::fprintf(stderr, "%s: %s\n", me, e.c_str());
    return 2;
  }
  if (!calibration.empty()) isettings.calibration = calibration;
  if (cal_used.empty()) {
    cal_used = isettings.calibration.empty() ? std::string("none") : isettings.calibration + " (of the configuration)";
  }
  isettings.out_dir = o.out;
  std::string message;
  const bool plane_ok = pipeline::apply_laser_plane(isettings, &message);
  if (!message.empty()) std::fprintf(stderr, "%s: %s\n", me, message.c_str());
  if (!plane_ok) return 2;

  // Extraction: the service's configuration and calibration.
  std::unique_ptr<FrameStage> stage;
  if (from_frames) {
    std::string error;
    stage = FrameStage::create(extraction_config, isettings.calibration, &error);
    if (!stage) {
      std::fprintf(stderr, "%s: %s\n", me, error.c_str());
      if (isettings.calibration.empty()) {
        std::fprintf(stderr, "%s: the recording holds no calibration: give --calibration FILE\n", me);
      }
      return 2;
    }
  }
  std::fprintf(stderr, "%s: %s from %s; calibration: %s%s%s; integration configuration: %s\n", me,
               o.recording.c_str(), from_frames ? "frames" : "strip profiles", cal_used.c_str(),
               from_frames ? "; extraction configuration: " : "", from_frames ? ext_used.c_str() : "",
               int_used.c_str());

  bool failed = false;
  // The extraction stage's output, recorded as the recorder records these topics.
  recording::McapWriter stage_out;
  std::uint16_t out_profiles = 0, out_speed = 0, out_strip_data = 0;
  std::uint32_t out_profile_seq = 0, out_speed_seq = 0, out_strip_data_seq = 0;
  if (!o.strip_profiles_out.empty()) {
    if (!from_frames) {
      std::fprintf(stderr, "%s: --strip-profiles-out needs a recording with frames\n", me);
      return 2;
    }
    if (fsys::exists(o.strip_profiles_out) && fsys::equivalent(o.strip_profiles_out, o.recording)) {
      std::fprintf(stderr, "%s: %s: --strip-profiles-out is the recording itself\n", me, o.strip_profiles_out.c_str());
      return 2;
    }
    const recording::McapStatus ws = stage_out.open(o.strip_profiles_out);
    if (!ws.ok()) {
      std::fprintf(stderr, "%s: %s\n", me, ws.message.c_str());
      return 2;
    }
    out_profiles = add_topic_channel(stage_out, dds::kStripProfilesTopic);
    out_speed = add_topic_channel(stage_out, dds::kSpeedTopic);
    out_strip_data = add_topic_channel(stage_out, dds::kStripDataTopic);
    for (const auto& m : reader.metadata()) stage_out.add_metadata(m.name, m.entries);
  }
  auto stage_write = [&](std::uint16_t channel, std::uint32_t& seq, const recording::McapMessageView& m,
                         std::span<const std::uint8_t> bytes) {
    if (!stage_out.is_open() || channel == 0) return;
    const recording::McapStatus ws = stage_out.write(channel, seq++, m.log_time_ns, m.publish_time_ns, bytes);
    if (!ws.ok() && !failed) {
      std::fprintf(stderr, "%s: %s\n", me, ws.message.c_str());
      failed = true;
    }
  };
  std::vector<std::uint8_t> cdr;

  pipeline::StripIntegrator integrator(isettings.params);
  pipeline::StripFiles files(isettings.out_dir);
  ReplaySummary sum;
  idl::Frame frame;
  idl::SpeedSample speed;
  idl::StripProfile profile_sample;
  idl::StripData strip_data;
  pipeline::StripProfileData data;
  flatness::FlatnessProfile profile;
  pipeline::StripEventData event;
  std::string error;
  std::int64_t last_stamp = 0;
  std::map<std::string, std::uint64_t> defects;
  Progress progress(from_frames ? frame_total : profile_total, o.progress);

  auto drain = [&] {
    while (integrator.pop_profile(profile)) {
      ++sum.profiles;
      if (!files.profile(profile, &error)) {
        std::fprintf(stderr, "%s: %s\n", me, error.c_str());
        failed = true;
      }
      if (o.verbose) std::printf("%s\n", pipeline::describe_profile(profile).c_str());
    }
    while (integrator.pop_event(event)) {
      if (event.kind != pipeline::StripEventData::Kind::kTailOut) continue;
      std::string png;
      if (!files.tail(event, isettings.map_width_mm, &png, &error)) {
        std::fprintf(stderr, "%s: map of %s: %s\n", me, event.strip_id.c_str(), error.c_str());
        failed = true;
      }
      sum.strips.push_back({event.strip_id, event.length_m, event.intervals, event.max_iunits, png});
      if (!o.json) {
        std::printf("%s%s%s\n", pipeline::describe_tail(event).c_str(), png.empty() ? "" : ", map in ", png.c_str());
      }
    }
  };
  // Strip profiles go to the integrator as the service takes them: strip data and speed that
  // arrived first, then the profile. The frame's profile goes through its topic type, as live.
  auto integrate = [&](const idl::StripProfile& sample) {
    integration::from_idl(sample, data);
    integrator.add_profile(data);
    last_stamp = data.stamp_ns;
    drain();
  };

  const recording::McapStatus reread = reader.for_each_message([&](const recording::McapMessageView& m) {
    const auto t = topic_of.find(m.channel_id);
    if (t == topic_of.end()) return;
    const std::string& topic = t->second;
    if (topic == dds::kSpeedTopic) {
      if (!dds::from_cdr<idl::SpeedSamplePubSubType>(m.data, speed)) {
        ++sum.bad_messages;
        return;
      }
      ++sum.speed_samples;
      stage_write(out_speed, out_speed_seq, m, m.data);
      integrator.add_speed(speed.stamp_ns(), speed.speed_mps(), speed.valid());
    } else if (topic == dds::kStripDataTopic) {
      if (!dds::from_cdr<idl::StripDataPubSubType>(m.data, strip_data)) {
        ++sum.bad_messages;
        return;
      }
      stage_write(out_strip_data, out_strip_data_seq, m, m.data);
      if (!integrator.set_next_strip_id(strip_data.strip_id().to_string())) ++sum.strip_ids_refused;
    } else if (from_frames && topic == dds::kFramesTopic) {
      ++sum.frames;
      progress.update(sum.frames);
      if (!dds::from_cdr<idl::FramePubSubType>(m.data, frame)) {
        ++sum.bad_messages;
        ++defects["not_a_frame"];
        return;
      }
      if (const char* defect = stage->process(frame, profile_sample)) {
        ++sum.frames_unusable;
        ++defects[defect];
        return;
      }
      if (stage_out.is_open()) {
        if (dds::to_cdr<idl::StripProfilePubSubType>(profile_sample, cdr)) {
          recording::McapMessageView at = m;
          at.publish_time_ns = static_cast<std::uint64_t>(profile_sample.stamp_ns());
          stage_write(out_profiles, out_profile_seq, at, cdr);
        } else {
          ++sum.bad_messages;
        }
      }
      integrate(profile_sample);
    } else if (!from_frames && topic == dds::kStripProfilesTopic) {
      ++sum.frames;
      progress.update(sum.frames);
      if (!dds::from_cdr<idl::StripProfilePubSubType>(m.data, profile_sample)) {
        ++sum.bad_messages;
        return;
      }
      integrate(profile_sample);
    }
  });
  integrator.finish(last_stamp);
  drain();
  if (stage_out.is_open()) {
    const recording::McapStatus ws = stage_out.close();
    if (!ws.ok()) {
      std::fprintf(stderr, "%s: %s\n", me, ws.message.c_str());
      failed = true;
    }
  }
  sum.seconds = progress.seconds();
  if (!reread.ok()) {
    std::fprintf(stderr, "%s: %s\n", me, reread.message.c_str());
    return 1;
  }
  std::string defect_text;
  for (const auto& [k, n] : defects) defect_text += " " + k + "=" + std::to_string(n);
  if (o.json) {
    nlohmann::json strips = nlohmann::json::array();
    for (const auto& s : sum.strips) {
      strips.push_back({{"strip_id", s.id}, {"length_m", s.length_m}, {"intervals", s.intervals},
                        {"max_iunits", s.max_iunits}, {"map", s.map}});
    }
    nlohmann::json j = {{"recording", o.recording},
                        {"out", o.out},
                        {"from", from_frames ? "frames" : "strip_profiles"},
                        {"calibration", cal_used},
                        {"extraction_config", from_frames ? ext_used : std::string()},
                        {"integration_config", int_used},
                        {"frames", sum.frames},
                        {"frames_unusable", sum.frames_unusable},
                        {"bad_messages", sum.bad_messages},
                        {"speed_samples", sum.speed_samples},
                        {"flatness_profiles", sum.profiles},
                        {"strips", strips},
                        {"seconds", sum.seconds},
                        {"frames_per_s", sum.seconds > 0 ? static_cast<double>(sum.frames) / sum.seconds : 0.0},
                        {"recording_damaged", !st.ok()}};
    std::printf("%s\n", j.dump(2).c_str());
  }
  std::fprintf(stderr,
               "%s: %llu %s, %llu speed samples in %.2f s (%.1f/s): %llu flatness profiles, %zu strips in %s; "
               "%llu frames unusable%s%s, %llu messages not decodable, %llu speed readings invalid\n",
               me, static_cast<unsigned long long>(sum.frames), from_frames ? "frames" : "strip profiles",
               static_cast<unsigned long long>(sum.speed_samples), sum.seconds,
               sum.seconds > 0 ? static_cast<double>(sum.frames) / sum.seconds : 0.0,
               static_cast<unsigned long long>(sum.profiles), sum.strips.size(), o.out.c_str(),
               static_cast<unsigned long long>(sum.frames_unusable), defect_text.empty() ? "" : " (",
               defect_text.empty() ? "" : (defect_text.substr(1) + ")").c_str(),
               static_cast<unsigned long long>(sum.bad_messages),
               static_cast<unsigned long long>(integrator.speed_invalid()));
  if (failed) return 1;
  return 0;
}

void add_replay_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand(
      "replay",
      "A recording through the whole chain off line (no DDS): frames and speed through the extraction\n"
      "and integration services' configuration and library code, to DIR/<strip>/profiles.csv and map.png\n"
      "as the live services write them; deterministic, as fast as the CPU allows. A recording of strip\n"
      "profiles (no frames) replays from the integration stage. The calibration and configurations\n"
      "default to those stored in the recording, else to the built-in defaults; it says which it used.");
  auto o = std::make_shared<ReplayOptions>();
  verb->add_option("FILE", o->recording, "recording (.mcap)")->required()->check(CLI::ExistingFile);
  verb->add_option("--extraction-config", o->extraction_config, "the extraction service's configuration")
      ->check(CLI::ExistingFile);
  verb->add_option("--integration-config", o->integration_config, "the integration service's configuration")
      ->check(CLI::ExistingFile);
  verb->add_option("--calibration", o->calibration, "calibration.yaml (for extraction and the laser plane)")
      ->check(CLI::ExistingFile);
  verb->add_option("--out", o->out, "directory for each strip's profiles.csv and map.png")->required();
  verb->add_option("--strip-profiles-out", o->strip_profiles_out,
                   "also record the extraction stage's strip profiles, with the speed and strip data, into "
                   "this MCAP file (for `flatsight integrate --recording`)");
  verb->add_flag("--json", o->json, "print a JSON summary on stdout instead of a line per strip");
  verb->add_flag("--verbose", o->verbose, "print a line per flatness profile");
  verb->callback([o, &exit_code] {
    try {
      exit_code = run_replay(*o);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "flatsight replay: %s\n", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace flatsight::tools
