// bench_recorder: recording alone. Emulator frames (1280 x 1024, 8 bit, rendered once before the
// run) and speed samples published over DDS at rising frame rates into a real flatsight-recorder
// process, one recording per rate; per rate: frames published, frames in the file, dropped (the
// recorder's count), frames stored zlib and RAW, compression ratio, file size, load. JSON out.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>

#include "../../tests/support/process.hpp"
#include "../../tests/system/health_counters.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/recording/mcap_reader.hpp"
#include "../services/service_bench_support.hpp"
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
  int publisher_rt_priority = 20;
  int direct_io = 0;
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
  app.add_option("--direct-io", o.direct_io, "the recorder's file.direct_io (1: O_DIRECT, 0: through the page cache)")
      ->check(CLI::Range(0, 1))
      ->capture_default_str();
  app.add_option("--publisher-rt-priority", o.publisher_rt_priority,
                 "SCHED_FIFO priority of this publisher, as flatsight-acquisition.service runs the camera's publisher "
                 "(0: normal scheduling; the recorder always runs at normal scheduling, started before)")
      ->check(CLI::Range(0, 99))
      ->capture_default_str();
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
                        << "\nqueue:\n  dds_frames: " << o.dds_frames << "\nfile:\n  direct_io: " << (o.direct_io ? "true" : "false")
                        << "\n";
  const std::map<std::string, std::string> env = {{"FLATSIGHT_DOMAIN", std::to_string(o.domain)},
                                                  {"FLATSIGHT_DDS_PROFILES", o.profiles}};
  fs::testing::Process recorder({o.recorder, "--config", config}, env);
  // After the recorder is started (it keeps normal scheduling), before the participant (its threads
  // inherit the policy): the frames leave on time, as the acquisition's would.
  if (o.publisher_rt_priority > 0 && !fs::bench::set_fifo_priority(o.publisher_rt_priority, "bench_recorder")) return 2;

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
  fs::dds::Reader<fs::idl::HealthPubSubType> health_in(*participant, fs::dds::kHealthTopic, 256);
  std::map<std::string, std::int64_t> health;
  // The recorder's health counters, once a report newer than now has come (period 1 s).
  auto health_now = [&] {
    fs::testing::read_health(health_in, health);
    health.clear();
    const auto until = std::chrono::steady_clock::now() + 3s;
    while (std::chrono::steady_clock::now() < until && health.count("recorder/dropped") == 0) {
      std::this_thread::sleep_for(50ms);
      fs::testing::read_health(health_in, health);
    }
    return health;
  };
  const std::vector<std::string> where = {"dropped_dds_lost", "frames_seq_missing", "dropped_dds_queue", "dropped_serialise", "dropped_queue",
                                          "frames_raw_behind", "frames_raw_taken", "buffers_allocated", "handover_max_us"};
  const double memcpy_s = fs::bench::memcpy_seconds(frames.front().pixels().size());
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
  // A camera publishes before any recording starts: 1 s of frames at the first rate while the
  // recorder is idle (it takes them, records none), so that the first rate measured is not its start-up.
  {
    const auto t0 = std::chrono::steady_clock::now();
    const double rate = o.rates.front();
    for (int i = 0; i < static_cast<int>(rate); ++i) {
      std::this_thread::sleep_until(t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                             std::chrono::duration<double>(i / rate)));
      auto& f = frames[seq % frames.size()];
      f.seq(seq++);
      f.stamp_ns(fs::common::monotonic_ns());
      frame_out.write(f);
    }
  }
  for (const double rate : o.rates) {
    std::filesystem::remove_all(recordings);
    std::filesystem::create_directories(recordings);
    const auto started = command(fs::idl::RecorderAction::START_RECORDING, "bench_" + std::to_string(static_cast<int>(rate)));
    const auto health_before = health_now();
    const double cpu_before = fs::bench::cpu_seconds(recorder.pid());
    const std::uint64_t dropped_before = started.dropped();
    const std::uint64_t raw_before = started.frames_raw(), zlib_before = started.frames_zlib();
    const auto period = std::chrono::duration<double>(1.0 / rate);
    const auto t0 = std::chrono::steady_clock::now();
    const std::uint64_t first_seq = seq;
    std::uint64_t published = 0, refused = 0, late_8_periods = 0;
    double late_max_s = 0.0;
    std::uint64_t speed_seq = 0;
    auto next_speed = t0;
    while (std::chrono::steady_clock::now() - t0 < std::chrono::duration<double>(o.seconds)) {
      const auto due = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * static_cast<double>(published));
      std::this_thread::sleep_until(due);
      // The publisher's own stalls: a frame due long ago leaves with those after it in a burst,
      // faster than any reader takes them (a burst beyond the writer's history is lost in DDS).
      const double late_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - due).count();
      late_max_s = std::max(late_max_s, late_s);
      if (late_s * rate >= 8.0) ++late_8_periods;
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
    std::this_thread::sleep_for(1100ms);  // a health report after the stop
    const auto health_after = health_now();
    json split = json::object();
    for (const auto& w : where) {
      const std::string key = "recorder/" + w;
      const auto a = health_after.count(key) ? health_after.at(key) : 0;
      const auto b = health_before.count(key) ? health_before.at(key) : 0;
      split[w] = w == "handover_max_us" ? a : a - b;  // a maximum since the recorder started
    }
    fs::recording::McapReader reader;
    const auto opened = reader.open(stopped.file().to_string());
    std::uint64_t in_file = 0;
    std::uint16_t frames_channel = 0;
    for (const auto& [id, ch] : reader.channels()) {
      if (ch.topic == fs::dds::kFramesTopic) {
        frames_channel = id;
        in_file = reader.counts().channel_message_counts.count(id) ? reader.counts().channel_message_counts.at(id) : 0;
      }
    }
    // When the frames missing from the file were published (ms after the first): bursts or scattered.
    std::set<std::uint64_t> seqs;
    reader.for_each_message([&](const fs::recording::McapMessageView& m) {
      if (m.channel_id != frames_channel || m.data.size() < 12) return;
      std::uint64_t v = 0;
      for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(m.data[4 + i]) << (8 * i);  // seq, little endian
      seqs.insert(v);
    });
    json missing_at_ms = json::array();
    for (std::uint64_t q = first_seq; q < first_seq + published && missing_at_ms.size() < 64; ++q) {
      if (seqs.count(q) == 0) missing_at_ms.push_back(std::round(static_cast<double>(q - first_seq) * 1e3 / rate));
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
                {"where", split},
                {"missing_at_ms", missing_at_ms},
                {"publisher_late_max_ms", late_max_s * 1e3},
                {"frames_published_8_periods_late", late_8_periods},
                {"recorder_cpu_cores", cpu / elapsed},
                {"recorder_cpu_ms_per_frame", in_file > 0 ? 1e3 * cpu / static_cast<double>(in_file) : 0.0},
                {"recorder_cpu_per_frame_x_memcpy", in_file > 0 ? cpu / static_cast<double>(in_file) / memcpy_s : 0.0},
                {"load_average", fs::bench::load_average()}};
    std::fprintf(stderr, "bench_recorder: %s\n", run.dump().c_str());
    runs.push_back(run);
  }
  std::filesystem::remove_all(recordings);
  const json report = {{"bench", "bench_recorder"},
                       {"scenario", o.scenario},
                       {"frame", {{"width", frames.front().width()}, {"height", frames.front().height()}, {"bits", 8}}},
                       {"distinct_frames", frames.size()},
                       {"memcpy_us", memcpy_s * 1e6},
                       {"workers", o.workers},
                       {"publisher_rt_priority", o.publisher_rt_priority},
                       {"direct_io", o.direct_io != 0},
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
