// bench_recorder_kill: SIGKILL a real flatsight-recorder at random moments of a recording and check
// what it leaves. Emulator frames (rendered once) and speed samples are published over DDS the
// whole time; each round starts a recorder, starts a recording (with rotation by size, so that some
// kills land while a part is closed and the next opened), waits a random time, kills it with
// SIGKILL, and then, for every file of the round:
//   - `flatsight recording check FILE`: a closed part must pass (exit 0); the part being written
//     must fail only as truncated (its last record cut short), every frame before it good;
//   - `flatsight recording recover FILE OUT` and `flatsight recording check OUT`: exit 0, and OUT
//     holds exactly the messages McapReader reads from FILE before the cut (same channel, sequence,
//     times and bytes, in order).
// The seed is printed and in the JSON; `--seed S` repeats the same kill moments. JSON out.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <random>
#include <regex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>

#include "../../tests/support/process.hpp"
#include "bench_support.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/recording/mcap_reader.hpp"

namespace fs = flatsight;
namespace fsys = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

struct Options {
  std::string bin_dir = FLATSIGHT_BIN_DIR_DEFAULT;
  std::string scenario = std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/scenarios/adverse_all.yaml";
  std::string profiles;  // empty: UDPv4 only (see --dds-profiles)
  int rounds = 50;
  std::uint64_t seed = 0;  // 0: from std::random_device
  double rate = 100.0;
  int min_ms = 0;
  int max_ms = 3000;
  int chunk_kb = 1024;
  double rotate_mb = 40.0;
  int frames = 16;
  int domain = -1;
  bool keep_failed = false;
  std::string out;
  std::string work_dir;
};

/// A message as read: enough to tell two files' messages apart (its bytes by size and hash).
struct Message {
  std::string topic;
  std::uint32_t sequence = 0;
  std::uint64_t log_ns = 0, publish_ns = 0;
  std::size_t size = 0;
  std::size_t hash = 0;
  bool operator==(const Message&) const = default;
};

struct Read {
  fs::recording::McapStatus status;
  bool complete = false;
  std::uint64_t chunks = 0;
  std::vector<Message> messages;
  std::uint64_t frames = 0;
};

Read read_all(const std::string& path) {
  Read r;
  fs::recording::McapReader reader;
  r.status = reader.open(path);
  r.complete = reader.complete();
  r.chunks = reader.counts().chunk_count;
  reader.for_each_message([&](const fs::recording::McapMessageView& m) {
    Message out;
    out.topic = reader.channels().at(m.channel_id).topic;
    out.sequence = m.sequence;
    out.log_ns = m.log_time_ns;
    out.publish_ns = m.publish_time_ns;
    out.size = m.data.size();
    out.hash = std::hash<std::string_view>{}(
        std::string_view(reinterpret_cast<const char*>(m.data.data()), m.data.size()));
    if (out.topic == fs::dds::kFramesTopic) ++r.frames;
    r.messages.push_back(std::move(out));
  });
  return r;
}

struct Run {
  int rc = -1;
  std::string out, err;
};

Run run(const std::vector<std::string>& argv, double timeout_s = 300) {
  fs::testing::Process p(argv);
  Run r;
  r.rc = p.wait(timeout_s);
  r.out = p.out();
  r.err = p.err();
  return r;
}

/// The part number of a recorder file name (1 for the first, N for `_partN`).
int part_of(const std::string& path) {
  static const std::regex part("_part([0-9]+)\\.mcap$");
  std::smatch m;
  return std::regex_search(path, m, part) ? std::stoi(m[1]) : 1;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"bench_recorder_kill: SIGKILL a real flatsight-recorder at random moments of a recording; every file "
               "must pass `flatsight recording check` up to its last complete chunk and `flatsight recording recover` "
               "must make it whole with every message read before the cut. JSON report per round and in total."};
  app.add_option("--bin-dir", o.bin_dir, "where flatsight and flatsight-recorder are")->capture_default_str();
  app.add_option("--scenario", o.scenario, "emulator scenario of the frames")->capture_default_str();
  app.add_option("--rounds", o.rounds, "recordings killed")->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--seed", o.seed, "seed of the kill moments (0: a random one, printed)")->capture_default_str();
  app.add_option("--rate", o.rate, "frames published per second")->check(CLI::Range(1.0, 1000.0))->capture_default_str();
  app.add_option("--min-ms", o.min_ms, "earliest kill, ms after the start was answered")
      ->check(CLI::Range(0, 600000))
      ->capture_default_str();
  app.add_option("--max-ms", o.max_ms, "latest kill, ms after the start was answered")
      ->check(CLI::Range(0, 600000))
      ->capture_default_str();
  app.add_option("--chunk-kb", o.chunk_kb, "the recorder's file.chunk_size_kb")->check(CLI::Range(4, 1 << 20))->capture_default_str();
  app.add_option("--rotate-mb", o.rotate_mb, "the recorder's rotate.max_mb (0: no rotation)")
      ->check(CLI::Range(0.0, 1e6))
      ->capture_default_str();
  app.add_option("--frames", o.frames, "distinct frames rendered (published in turn)")->capture_default_str();
  app.add_option("--domain", o.domain, "DDS domain (default: 150 + pid % 50)");
  app.add_option("--dds-profiles", o.profiles,
                 "Fast DDS XML profiles of this process and the recorder (default: UDPv4 only, written into the "
                 "work directory: a participant killed while it holds a lock of Fast DDS's shared-memory transport "
                 "makes the other processes on that segment abort)");
  app.add_flag("--keep-failed", o.keep_failed, "keep the files of a round that failed (in the work directory)");
  app.add_option("--out", o.out, "write the JSON report here (default: stdout)");
  app.add_option("--work-dir", o.work_dir, "where the recordings go (default: a new /tmp dir)");
  CLI11_PARSE(app, argc, argv);
  if (o.max_ms < o.min_ms) {
    std::fprintf(stderr, "bench_recorder_kill: --max-ms %d is below --min-ms %d\n", o.max_ms, o.min_ms);
    return 2;
  }
  if (o.domain < 0) o.domain = 150 + static_cast<int>(getpid() % 50);
  if (o.work_dir.empty()) o.work_dir = fs::testing::temp_dir("bench_recorder_kill");
  if (o.seed == 0) o.seed = (static_cast<std::uint64_t>(std::random_device{}()) << 32) | std::random_device{}();
  std::fprintf(stderr, "bench_recorder_kill: seed %llu (--seed %llu repeats these kill moments)\n",
               static_cast<unsigned long long>(o.seed), static_cast<unsigned long long>(o.seed));
  std::mt19937_64 random(o.seed);
  std::uniform_int_distribution<int> delay_ms(o.min_ms, o.max_ms);

  std::fprintf(stderr, "bench_recorder_kill: rendering %d frames of %s\n", o.frames, o.scenario.c_str());
  auto frames = fs::bench::render_frames(o.scenario, o.frames, "bench_recorder_kill");
  const std::string recordings = o.work_dir + "/recordings";
  const std::string config = o.work_dir + "/recorder.yaml";
  {
    std::ofstream c(config);
    c << "recordings_dir: " << recordings << "\nmin_free_mb: 0\nfile:\n  chunk_size_kb: " << o.chunk_kb << "\n";
    if (o.rotate_mb > 0) c << "rotate:\n  max_mb: " << o.rotate_mb << "\n";
  }
  if (o.profiles.empty()) {
    o.profiles = o.work_dir + "/udp_only.xml";
    std::ofstream(o.profiles)
        << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
           "<dds xmlns=\"http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles\">\n  <profiles>\n"
           "    <transport_descriptors>\n      <transport_descriptor>\n        <transport_id>udp</transport_id>\n"
           "        <type>UDPv4</type>\n        <sendBufferSize>4194304</sendBufferSize>\n"
           "        <receiveBufferSize>4194304</receiveBufferSize>\n      </transport_descriptor>\n"
           "    </transport_descriptors>\n"
           "    <participant profile_name=\"udp_only\" is_default_profile=\"true\">\n      <rtps>\n"
           "        <userTransports><transport_id>udp</transport_id></userTransports>\n"
           "        <useBuiltinTransports>false</useBuiltinTransports>\n      </rtps>\n    </participant>\n"
           "  </profiles>\n</dds>\n";
  }
  const std::map<std::string, std::string> env = {{"FLATSIGHT_DOMAIN", std::to_string(o.domain)},
                                                  {"FLATSIGHT_DDS_PROFILES", o.profiles}};

  fs::dds::ParticipantOptions po;
  po.profiles_file = o.profiles;
  po.domain = o.domain;
  po.name = "bench_recorder_kill";
  std::string error;
  auto participant = fs::dds::Participant::create(po, &error);
  if (!participant) {
    std::fprintf(stderr, "bench_recorder_kill: %s\n", error.c_str());
    return 1;
  }
  fs::dds::Writer<fs::dds::FrameTypeSupport> frame_out(*participant, fs::dds::kFramesTopic);
  fs::dds::Writer<fs::idl::SpeedSamplePubSubType> speed_out(*participant, fs::dds::kSpeedTopic);
  fs::dds::Writer<fs::idl::RecorderCommandPubSubType> command_out(*participant, fs::dds::kRecorderCommandTopic);
  fs::dds::Reader<fs::idl::RecorderStatusPubSubType> status_in(*participant, fs::dds::kRecorderStatusTopic, 256);

  // The camera and the velocimeter, the whole time.
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> published{0};
  std::thread publisher([&] {
    const auto period = std::chrono::duration<double>(1.0 / o.rate);
    const auto t0 = std::chrono::steady_clock::now();
    auto next_speed = t0;
    std::uint64_t seq = 0, speed_seq = 0;
    while (!stop) {
      std::this_thread::sleep_until(t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                             period * static_cast<double>(seq)));
      auto& f = frames[seq % frames.size()];
      f.seq(seq++);
      f.stamp_ns(fs::common::monotonic_ns());
      f.rate_hz(o.rate);
      frame_out.write(f);
      ++published;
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
  });

  const std::string flatsight = o.bin_dir + "/flatsight";
  std::uint64_t command_id = static_cast<std::uint64_t>(getpid()) << 32;
  json rounds = json::array();
  int passed = 0;
  std::uint64_t files_total = 0, truncated_total = 0, messages_total = 0, frames_total = 0;
  std::vector<double> lost_tail_kib;
  for (int round = 0; round < o.rounds; ++round) {
    const int wait_ms = delay_ms(random);
    fsys::remove_all(recordings);
    fsys::create_directories(recordings);
    while (status_in.pop_for(0ms)) {
    }
    fs::testing::Process recorder({o.bin_dir + "/flatsight-recorder", "--config", config}, env);
    // The start is sent again (with a new id) every 3 s until one is answered: the command
    // reader may match after the status writer, and a loaded machine may answer late. An
    // "already recording" answer to a later one means an earlier one started the recording.
    fs::idl::RecorderCommand c;
    c.action(fs::idl::RecorderAction::START_RECORDING);
    c.name("kill" + std::to_string(round));
    c.origin("bench_recorder_kill");
    std::optional<fs::idl::RecorderStatus> answer;
    std::vector<std::uint64_t> sent;
    const auto until = std::chrono::steady_clock::now() + 60s;
    auto last_sent = std::chrono::steady_clock::now() - 1h;
    while (!answer && std::chrono::steady_clock::now() < until && recorder.running()) {
      if (std::chrono::steady_clock::now() - last_sent >= 3s) {
        c.command_id(++command_id);
        command_out.write(c);
        sent.push_back(c.command_id());
        last_sent = std::chrono::steady_clock::now();
      }
      auto s = status_in.pop_for(50ms);
      if (!s || std::find(sent.begin(), sent.end(), s->sample.command_id()) == sent.end()) continue;
      if (!s->sample.command_refused() || s->sample.message().to_string().rfind("already recording", 0) == 0) {
        answer = s->sample;
        answer->command_refused(false);
      } else {
        answer = s->sample;
      }
    }
    if (!answer || answer->command_refused()) {
      std::fprintf(stderr, "bench_recorder_kill: round %d: the recorder did not start recording: %s\n%s\n", round,
                   answer ? answer->message().c_str() : "no answer", recorder.err().c_str());
      stop = true;
      publisher.join();
      return 1;
    }
    const std::uint64_t published_at_start = published.load();
    std::this_thread::sleep_for(std::chrono::milliseconds(wait_ms));
    recorder.signal(SIGKILL);
    const std::uint64_t published_while = published.load() - published_at_start;
    const int exit_status = recorder.wait(30);

    std::vector<std::string> files;
    for (const auto& e : fsys::directory_iterator(recordings)) {
      if (e.path().extension() == ".mcap") files.push_back(e.path().string());
    }
    std::sort(files.begin(), files.end(), [](const std::string& a, const std::string& b) { return part_of(a) < part_of(b); });
    json file_reports = json::array();
    bool ok = exit_status == 128 + SIGKILL && !files.empty();
    std::uint64_t round_messages = 0, round_frames = 0;
    std::vector<std::string> why;
    if (exit_status != 128 + SIGKILL) why.push_back("the recorder's exit status is " + std::to_string(exit_status));
    if (files.empty()) why.push_back("no file");
    for (std::size_t i = 0; i < files.size(); ++i) {
      const std::string& file = files[i];
      const bool last = i + 1 == files.size();
      const Read cut = read_all(file);
      const Run check = run({flatsight, "recording", "check", file});
      json fr = {{"file", fsys::path(file).filename().string()},
                 {"part", part_of(file)},
                 {"bytes", fsys::file_size(file)},
                 {"complete", cut.complete},
                 {"status", fs::recording::to_string(cut.status.error)},
                 {"error_offset", cut.status.offset},
                 {"readable_messages", cut.messages.size()},
                 {"readable_frames", cut.frames},
                 {"chunks", cut.chunks},
                 {"check_rc", check.rc}};
      round_messages += cut.messages.size();
      round_frames += cut.frames;
      ++files_total;
      if (cut.status.ok()) {
        // A closed part: whole, and `recording check` says so.
        if (check.rc != 0) {
          ok = false;
          why.push_back(file + ": complete, but recording check exits " + std::to_string(check.rc) + ": " + check.err);
        }
      } else {
        ++truncated_total;
        // The part being written: only its last record may be cut short, and only the last part.
        const bool only_truncated = cut.status.error == fs::recording::McapError::truncated;
        const bool check_says_truncated = check.rc == 1 && check.err.find("good before the damage") != std::string::npos &&
                                          check.err.find("does not decode") == std::string::npos &&
                                          check.err.find("CRC mismatch") == std::string::npos;
        const std::uint64_t tail = fsys::file_size(file) - cut.status.offset;
        fr["tail_bytes_after_last_complete_record"] = tail;
        lost_tail_kib.push_back(static_cast<double>(tail) / 1024.0);
        if (!only_truncated) why.push_back(file + ": " + cut.status.message);
        if (!check_says_truncated) why.push_back(file + ": recording check: exit " + std::to_string(check.rc) + ": " + check.err);
        if (!last) why.push_back(file + ": a part before the last one is not closed");
        const std::string whole = o.work_dir + "/recovered.mcap";
        fsys::remove(whole);
        const Run recover = run({flatsight, "recording", "recover", file, whole});
        const Run recheck = run({flatsight, "recording", "check", whole});
        const Read fixed = read_all(whole);
        const bool identical = fixed.messages == cut.messages;
        fr["recover_rc"] = recover.rc;
        fr["recovered_check_rc"] = recheck.rc;
        fr["recovered_messages"] = fixed.messages.size();
        fr["recovered_identical"] = identical;
        if (recover.rc != 0) why.push_back(file + ": recording recover exits " + std::to_string(recover.rc) + ": " + recover.err);
        if (recheck.rc != 0) why.push_back(whole + ": recording check exits " + std::to_string(recheck.rc) + ": " + recheck.err);
        if (!fixed.status.ok() || !fixed.complete) why.push_back(whole + ": " + fixed.status.message);
        if (!identical) {
          why.push_back(whole + ": " + std::to_string(fixed.messages.size()) + " messages, not the " +
                        std::to_string(cut.messages.size()) + " read before the cut");
        }
        ok = ok && only_truncated && check_says_truncated && last && recover.rc == 0 && recheck.rc == 0 &&
             fixed.status.ok() && fixed.complete && identical;
        fsys::remove(whole);
      }
      file_reports.push_back(fr);
    }
    if (ok) ++passed;
    messages_total += round_messages;
    frames_total += round_frames;
    json r = {{"round", round},
              {"kill_ms_after_start", wait_ms},
              {"frames_published_while_recording", published_while},
              {"frames_readable", round_frames},
              {"messages_readable", round_messages},
              {"files", file_reports},
              {"pass", ok},
              {"load_average", fs::bench::load_average()}};
    if (!why.empty()) r["problems"] = why;
    std::fprintf(stderr, "bench_recorder_kill: round %d: killed %d ms after the start: %zu file(s), %llu frames readable "
                 "of %llu published: %s\n", round, wait_ms, files.size(), static_cast<unsigned long long>(round_frames),
                 static_cast<unsigned long long>(published_while), ok ? "pass" : "FAIL");
    for (const auto& w : why) std::fprintf(stderr, "  %s\n", w.c_str());
    rounds.push_back(r);
    if (!ok && o.keep_failed) {
      fsys::rename(recordings, o.work_dir + "/failed_round_" + std::to_string(round));
    }
  }
  stop = true;
  publisher.join();
  fsys::remove_all(recordings);
  std::sort(lost_tail_kib.begin(), lost_tail_kib.end());
  const json report = {
      {"bench", "bench_recorder_kill"},
      {"seed", o.seed},
      {"scenario", o.scenario},
      {"frame", {{"width", frames.front().width()}, {"height", frames.front().height()}, {"bits", 8}}},
      {"rate_hz", o.rate},
      {"kill_ms_range", {o.min_ms, o.max_ms}},
      {"chunk_kb", o.chunk_kb},
      {"rotate_mb", o.rotate_mb},
      {"dds_profiles", o.profiles},
      {"cores", std::thread::hardware_concurrency()},
      {"rounds_run", o.rounds},
      {"rounds_passed", passed},
      {"files", files_total},
      {"files_truncated", truncated_total},
      {"messages_readable", messages_total},
      {"frames_readable", frames_total},
      {"tail_kib_after_last_complete_record",
       lost_tail_kib.empty() ? json(nullptr)
                             : json{{"min", lost_tail_kib.front()},
                                    {"median", lost_tail_kib[lost_tail_kib.size() / 2]},
                                    {"max", lost_tail_kib.back()}}},
      {"rounds", rounds}};
  if (o.out.empty()) {
    std::printf("%s\n", report.dump(2).c_str());
  } else {
    std::ofstream(o.out) << report.dump(2) << "\n";
  }
  std::fprintf(stderr, "bench_recorder_kill: %d of %d rounds passed (seed %llu)\n", passed, o.rounds,
               static_cast<unsigned long long>(o.seed));
  return passed == o.rounds ? 0 : 1;
}
