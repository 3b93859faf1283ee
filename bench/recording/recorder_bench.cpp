// bench_recorder: recording alone. Emulator frames (1280 x 1024, 8 bit, rendered once before the
// run) and speed samples published over DDS at rising frame rates into a real flatsight-recorder
// process, one recording per rate; per rate: frames published, frames in the file, dropped (the
// recorder's count), frames stored zlib and RAW, compression ratio, file size, load. JSON out.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>

#include "../../tests/support/process.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/recording/mcap_reader.hpp"
#include "bench_support.hpp"

namespace fs = flatsight;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

struct Options {
  std::string recorder = std::string(FLATSIGHT_BIN_DIR_DEFAULT) + "/flatsight-recorder";
  std::string scenario = std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/scenarios/adverse_all.yaml";
  std::string profiles = std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/fastdds/one_host.xml";
  std::vector<double> rates = {200, 300, 400, 500};
  double seconds = 4.0;
  int frames = 16;
  int workers = 2;
  int dds_frames = 16;
  int domain = -1;
  std::string out;
  std::string work_dir;
};

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"bench_recorder: frames published at rising rates into a real flatsight-recorder process (recording "
               "alone); JSON report per rate: frames in the file, dropped, zlib and RAW counts, ratio, CPU"};
  app.add_option("--recorder", o.recorder, "the flatsight-recorder binary")->capture_default_str();
  app.add_option("--scenario", o.scenario, "emulator scenario of the frames")->capture_default_str();
  app.add_option("--rates", o.rates, "frame rates to publish, frames/s")->capture_default_str();
  app.add_option("--seconds", o.seconds, "seconds per rate")->check(CLI::Range(0.5, 600.0))->capture_default_str();
  app.add_option("--frames", o.frames, "distinct frames rendered (published in turn)")->capture_default_str();
  app.add_option("--workers", o.workers, "the recorder's compression.workers")->capture_default_str();
  app.add_option("--dds-frames", o.dds_frames, "the recorder's queue.dds_frames (its DDS reader's frame queue)")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  app.add_option("--domain", o.domain, "DDS domain (default: 150 + pid % 50)");
  app.add_option("--out", o.out, "write the JSON report here (default: stdout)");
  app.add_option("--work-dir", o.work_dir, "where the recordings go (default: a new /tmp dir); removed per rate");
  CLI11_PARSE(app, argc, argv);
  if (o.domain < 0) o.domain = 150 + static_cast<int>(getpid() % 50);
  if (o.work_dir.empty()) o.work_dir = fs::testing::temp_dir("bench_recorder");

  std::fprintf(stderr, "bench_recorder: rendering %d frames of %s\n", o.frames, o.scenario.c_str());
  auto frames = fs::bench::render_frames(o.scenario, o.frames, "bench_recorder");
  const std::string recordings = o.work_dir + "/recordings";
  const std::string config = o.work_dir + "/recorder.yaml";
  std::ofstream(config) << "recordings_dir: " << recordings << "\nmin_free_mb: 0\ncompression:\n  workers: " << o.workers
                        << "\nqueue:\n  dds_frames: " << o.dds_frames << "\n";
  const std::map<std::string, std::string> env = {{"FLATSIGHT_DOMAIN", std::to_string(o.domain)},
                                                  {"FLATSIGHT_DDS_PROFILES", o.profiles}};
  fs::testing::Process recorder({o.recorder, "--config", config}, env);

  fs::dds::ParticipantOptions po;
  po.profiles_file = o.profiles;
  po.domain = o.domain;
  po.name = "bench_recorder";
  std::string error;
  auto participant = fs::dds::Participant::create(po, &error);
  if (!participant) {
    std::fprintf(stderr, "bench_recorder: %s\n", error.c_str());
    return 1;
  }
  fs::dds::Writer<fs::dds::FrameTypeSupport> frame_out(*participant, fs::dds::kFramesTopic);
  fs::dds::Writer<fs::idl::SpeedSamplePubSubType> speed_out(*participant, fs::dds::kSpeedTopic);
  fs::dds::Writer<fs::idl::RecorderCommandPubSubType> command_out(*participant, fs::dds::kRecorderCommandTopic);
  fs::dds::Reader<fs::idl::RecorderStatusPubSubType> status_in(*participant, fs::dds::kRecorderStatusTopic, 256);
  if (!command_out.wait_for_readers(1, 30s) || !frame_out.wait_for_readers(1, 30s) ||
      !speed_out.wait_for_readers(1, 30s)) {
    std::fprintf(stderr, "bench_recorder: the recorder did not come up: %s\n", recorder.err().c_str());
    return 1;
  }
  std::uint64_t command_id = static_cast<std::uint64_t>(getpid()) << 32;
  auto command = [&](fs::idl::RecorderAction action, const std::string& name) {
    fs::idl::RecorderCommand c;
    c.command_id(++command_id);
    c.action(action);
    c.name(name);
    c.origin("bench_recorder");
    command_out.write(c);
    const auto until = std::chrono::steady_clock::now() + 60s;
    while (std::chrono::steady_clock::now() < until) {
      auto s = status_in.pop_for(50ms);
      if (s && s->sample.command_id() == c.command_id()) return s->sample;
    }
    std::fprintf(stderr, "bench_recorder: no answer to command %llu\n", static_cast<unsigned long long>(c.command_id()));
    std::exit(1);
  };

  json runs = json::array();
  std::uint64_t seq = 0;
  for (const double rate : o.rates) {
    std::filesystem::remove_all(recordings);
    std::filesystem::create_directories(recordings);
    const auto started = command(fs::idl::RecorderAction::START_RECORDING, "bench_" + std::to_string(static_cast<int>(rate)));
    const double cpu_before = fs::bench::cpu_seconds(recorder.pid());
    const std::uint64_t dropped_before = started.dropped();
    const std::uint64_t raw_before = started.frames_raw(), zlib_before = started.frames_zlib();
    const auto period = std::chrono::duration<double>(1.0 / rate);
    const auto t0 = std::chrono::steady_clock::now();
    std::uint64_t published = 0, refused = 0;
    std::uint64_t speed_seq = 0;
    auto next_speed = t0;
    while (std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(o.seconds)) {
      const auto due = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * static_cast<double>(published));
      std::this_thread::sleep_until(due);
      auto& f = frames[seq % frames.size()];
      f.seq(seq++);
      f.stamp_ns(fs::common::monotonic_ns());
      f.rate_hz(rate);
      if (frame_out.write(f)) {
        ++published;
      } else {
        ++refused;
        ++published;
      }
      if (std::chrono::steady_clock::now() >= next_speed) {
        fs::idl::SpeedSample s;
        s.seq(speed_seq++);
        s.stamp_ns(fs::common::monotonic_ns());
        s.speed_mps(2.0);
        s.valid(true);
        s.source("bench");
        speed_out.write(s);
        next_speed += 20ms;
      }
    }
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::this_thread::sleep_for(300ms);  // the last frames reach the recorder
    const auto stopped = command(fs::idl::RecorderAction::STOP_RECORDING, "");
    const double cpu = fs::bench::cpu_seconds(recorder.pid()) - cpu_before;
    fs::recording::McapReader reader;
    const auto opened = reader.open(stopped.file().to_string());
    std::uint64_t in_file = 0;
    for (const auto& [id, ch] : reader.channels()) {
      if (ch.topic == fs::dds::kFramesTopic) in_file = reader.counts().channel_message_counts.count(id) ? reader.counts().channel_message_counts.at(id) : 0;
    }
    const std::uint64_t raw = stopped.frames_raw() - raw_before, zlib = stopped.frames_zlib() - zlib_before;
    json run = {{"rate_hz", rate},
                {"seconds", elapsed},
                {"frames_published", published},
                {"frames_refused_by_dds", refused},
                {"frames_in_file", in_file},
                {"recorded_fps", static_cast<double>(in_file) / elapsed},
                {"dropped", stopped.dropped() - dropped_before},
                {"lost_in_transport", published > in_file + (stopped.dropped() - dropped_before) ? published - in_file - (stopped.dropped() - dropped_before) : 0},
                {"frames_zlib", zlib},
                {"frames_raw", raw},
                {"raw_share", zlib + raw > 0 ? static_cast<double>(raw) / static_cast<double>(zlib + raw) : 0.0},
                {"compression_ratio", stopped.compression_ratio()},
                {"file_bytes", stopped.bytes()},
                {"file_valid", opened.ok()},
                {"recorder_cpu_cores", cpu / elapsed},
                {"load_average", fs::bench::load_average()}};
    std::fprintf(stderr, "bench_recorder: %s\n", run.dump().c_str());
    runs.push_back(run);
  }
  std::filesystem::remove_all(recordings);
  const json report = {{"bench", "bench_recorder"},
                       {"scenario", o.scenario},
                       {"frame", {{"width", frames.front().width()}, {"height", frames.front().height()}, {"bits", 8}}},
                       {"distinct_frames", frames.size()},
                       {"workers", o.workers},
                       {"dds_frames", o.dds_frames},
                       {"cores", std::thread::hardware_concurrency()},
                       {"runs", runs}};
  recorder.signal();
  recorder.wait(60);
  if (o.out.empty()) {
    std::printf("%s\n", report.dump(2).c_str());
  } else {
    std::ofstream(o.out) << report.dump(2) << "\n";
  }
  return 0;
}
