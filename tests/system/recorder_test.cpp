// flatsight-recorder as a real process, fed by a real flatsight-acquisition (emulator), driven by
// `flatsight record` processes over DDS: frames and speed in the file bit-exact as published,
// refusals, per-strip files, the pre-trigger buffer, the PLC's recorder coil (flatsight-hmi-bridge
// written by mbpoll), `flatsight record play` received bit-exact, kill -9 and a full disk.
#include <catch2/catch.hpp>

#include <sys/mount.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "../support/process.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/recording/frame_codec.hpp"
#include "flatsight/recording/mcap_reader.hpp"
#include "flatsight/recording/recover.hpp"

using flatsight::testing::Process;
namespace fs = flatsight;
namespace fsys = std::filesystem;
using namespace std::chrono_literals;

namespace {

std::string source_dir() {
  const char* s = std::getenv("FLATSIGHT_SOURCE_DIR");
  return s != nullptr ? s : ".";
}
std::string profiles() { return source_dir() + "/deploy/fastdds/one_host.xml"; }
std::map<std::string, std::string> env() {
  return {{"FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain())}, {"FLATSIGHT_DDS_PROFILES", profiles()}};
}

std::string write_file(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

/// An emulator scenario (clean: frames that compress about 200 times; adverse_noise: about 1.5) at a
/// fixed rate, with its speed.
Process start_acquisition(const std::string& dir, int rate_hz = 25, const std::string& scenario = "clean") {
  const std::string config =
      write_file(dir + "/acquisition.yaml", "emulator:\n  scenario: " + source_dir() + "/deploy/scenarios/" +
                                                scenario + ".yaml\ncamera:\n  frames_per_m: 0\n  rate_hz: " +
                                                std::to_string(rate_hz) + "\nspeed:\n  source: emulator\n");
  return Process({fs::testing::bin("flatsight-acquisition"), "--config", config}, env());
}

Process start_recorder(const std::string& dir, const std::string& recordings, const std::string& extra = "") {
  // `extra` keys replace the defaults here (a YAML key may appear once).
  std::string text = "recordings_dir: " + recordings + "\n" + extra;
  if (extra.find("min_free_mb:") == std::string::npos) text += "min_free_mb: 0\n";
  if (extra.find("file:") == std::string::npos) text += "file:\n  chunk_size_kb: 1024\n";
  const std::string config = write_file(dir + "/recorder.yaml", text);
  return Process({fs::testing::bin("flatsight-recorder"), "--config", config}, env());
}

/// Runs `flatsight record ARGS`, returning its exit status; its stdout and stderr in *out.
int record(const std::vector<std::string>& args, std::string* out = nullptr, double timeout_s = 30) {
  std::vector<std::string> argv = {fs::testing::bin("flatsight"), "record"};
  argv.insert(argv.end(), args.begin(), args.end());
  Process p(argv, env());
  const int rc = p.wait(timeout_s + 10);
  if (out != nullptr) *out = p.out() + p.err();
  return rc;
}

/// Runs `flatsight recording ARGS`, returning its exit status; its stdout and stderr in *out.
int recording(const std::vector<std::string>& args, std::string* out) {
  std::vector<std::string> argv = {fs::testing::bin("flatsight"), "recording"};
  argv.insert(argv.end(), args.begin(), args.end());
  Process p(argv);
  const int rc = p.wait(120);
  *out = p.out() + p.err();
  return rc;
}

std::unique_ptr<fs::dds::Participant> participant() {
  fs::dds::ParticipantOptions o;
  o.profiles_file = profiles();
  o.domain = fs::testing::test_domain();
  o.name = "recorder_test";
  std::string error;
  auto p = fs::dds::Participant::create(o, &error);
  if (!p) FAIL("cannot create a DDS participant: " << error);
  return p;
}

/// What this test process received of the camera and the velocimeter, by seq.
struct Captured {
  std::mutex mutex;
  std::map<std::uint64_t, std::vector<std::uint8_t>> frames;  // seq -> RAW pixels
  std::map<std::uint64_t, std::vector<std::uint8_t>> speed;   // seq -> CDR bytes
};

class Capture {
 public:
  explicit Capture(fs::dds::Participant& p)
      : frames_(p, fs::dds::kFramesTopic, 256), speed_(p, fs::dds::kSpeedTopic, 1024), thread_([this] { run(); }) {}
  ~Capture() {
    stop_ = true;
    thread_.join();
  }
  Captured& data() { return data_; }
  bool wait_frames(std::size_t n, double timeout_s) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < until) {
      {
        std::lock_guard lock(data_.mutex);
        if (data_.frames.size() >= n) return true;
      }
      std::this_thread::sleep_for(20ms);
    }
    return false;
  }

 private:
  void run() {
    while (!stop_) {
      while (auto f = frames_.pop_for(5ms)) {
        std::lock_guard lock(data_.mutex);
        data_.frames[f->sample.seq()] = f->sample.pixels();
      }
      while (auto s = speed_.pop_for(0ms)) {
        std::vector<std::uint8_t> bytes;
        fs::dds::to_cdr<fs::idl::SpeedSamplePubSubType>(s->sample, bytes);
        std::lock_guard lock(data_.mutex);
        data_.speed[s->sample.seq()] = bytes;
      }
    }
  }
  Captured data_;
  fs::dds::Reader<fs::dds::FrameTypeSupport> frames_;
  fs::dds::Reader<fs::idl::SpeedSamplePubSubType> speed_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// A recording read back: frames decoded to RAW pixels by seq, speed samples' CDR bytes by seq.
struct Recorded {
  fs::recording::McapStatus status;
  std::uint64_t messages = 0;
  std::map<std::uint64_t, std::vector<std::uint8_t>> frames;
  std::map<std::uint64_t, std::vector<std::uint8_t>> speed;
  std::uint64_t first_log_ns = ~0ull;
  std::size_t undecodable = 0;
  std::map<std::string, std::string> recording_metadata;
};

Recorded read_recording(const std::string& path) {
  Recorded r;
  fs::recording::McapReader reader;
  r.status = reader.open(path);
  for (const auto& m : reader.metadata()) {
    if (m.name == "flatsight.recording") r.recording_metadata = m.entries;
  }
  reader.for_each_message([&](const fs::recording::McapMessageView& m) {
    ++r.messages;
    r.first_log_ns = std::min(r.first_log_ns, m.log_time_ns);
    const std::string& topic = reader.channels().at(m.channel_id).topic;
    if (topic == fs::dds::kFramesTopic) {
      fs::idl::Frame f;
      std::vector<std::uint8_t> raw;
      if (!fs::dds::from_cdr<fs::idl::FramePubSubType>(m.data, f)) {
        ++r.undecodable;
      } else if (f.encoding() == fs::idl::FrameEncoding::RAW) {
        r.frames[f.seq()] = f.pixels();
      } else if (fs::recording::decode_zlib(f.pixels(), static_cast<std::size_t>(f.height()) * f.step(), raw)) {
        r.frames[f.seq()] = std::move(raw);
      } else {
        ++r.undecodable;
      }
    } else if (topic == fs::dds::kSpeedTopic) {
      fs::idl::SpeedSample s;
      if (fs::dds::from_cdr<fs::idl::SpeedSamplePubSubType>(m.data, s)) {
        r.speed[s.seq()].assign(m.data.begin(), m.data.end());
      } else {
        ++r.undecodable;
      }
    }
  });
  return r;
}

std::vector<std::string> mcap_files(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& e : fsys::directory_iterator(dir, ec)) {
    if (e.path().extension() == ".mcap") out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

/// Waits for the recorder's status (transient local) to satisfy `ok`.
template <typename Pred>
std::optional<fs::idl::RecorderStatus> wait_status(fs::dds::Reader<fs::idl::RecorderStatusPubSubType>& r, Pred ok,
                                                   double timeout_s) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < until) {
    if (auto s = r.pop_for(50ms); s && ok(s->sample)) return s->sample;
  }
  return std::nullopt;
}

}  // namespace

TEST_CASE("a recording started and stopped by `flatsight record` holds the published frames and speed bit-exact",
          "[system][recorder]") {
  const std::string dir = fs::testing::temp_dir("recorder_remote");
  const std::string recordings = dir + "/recordings";
  auto p = participant();
  Capture capture(*p);
  Process acq = start_acquisition(dir);
  Process recorder = start_recorder(dir, recordings);
  REQUIRE(capture.wait_frames(3, 30));

  std::string out;
  REQUIRE(record({"start", "--name", "remote test", "--timeout", "30"}, &out) == 0);
  INFO(out);
  CHECK(out.find("recording to " + recordings + "/remote_test_") != std::string::npos);
  std::this_thread::sleep_for(2500ms);
  REQUIRE(record({"status", "--json"}, &out) == 0);
  CHECK(out.find("\"state\":\"RECORDING\"") != std::string::npos);
  REQUIRE(record({"stop"}, &out) == 0);
  CHECK(out.find("stopped: ") != std::string::npos);

  // Refused: a path outside the directory; nothing is written.
  CHECK(record({"start", "--file", "../outside.mcap"}, &out) == 1);
  CHECK(out.find("refused: file '../outside.mcap'") != std::string::npos);
  CHECK(record({"start", "--topics", "flatsight/nope"}, &out) == 1);
  CHECK(out.find("unknown topic 'flatsight/nope'") != std::string::npos);
  CHECK_FALSE(fsys::exists(dir + "/outside.mcap"));

  const auto files = mcap_files(recordings);
  REQUIRE(files.size() == 1);
  const Recorded rec = read_recording(files[0]);
  REQUIRE(rec.status.ok());
  CHECK(rec.undecodable == 0);
  CHECK(rec.recording_metadata.at("reason") == "command");
  CHECK(rec.recording_metadata.at("name") == "remote test");
  CHECK(rec.frames.size() >= 40);  // 2.5 s at 25 Hz, less the start and stop latency
  CHECK(rec.speed.size() >= 40);
  std::lock_guard lock(capture.data().mutex);
  std::size_t compared = 0;
  for (const auto& [seq, pixels] : rec.frames) {
    const auto seen = capture.data().frames.find(seq);
    if (seen == capture.data().frames.end()) continue;  // best effort: this process may have missed it
    ++compared;
    INFO("frame seq " << seq);
    CHECK((seen->second == pixels));  // bool: Catch would print both 1.3 MB vectors
  }
  CHECK(compared >= rec.frames.size() * 9 / 10);
  std::size_t speed_compared = 0;
  for (const auto& [seq, bytes] : rec.speed) {
    const auto seen = capture.data().speed.find(seq);
    if (seen == capture.data().speed.end()) continue;
    ++speed_compared;
    INFO("speed seq " << seq);
    CHECK((seen->second == bytes));
  }
  CHECK(speed_compared >= rec.speed.size() * 9 / 10);
  recorder.signal();
  CHECK(recorder.wait(20) == 0);
  acq.signal();
  acq.wait(20);
  fsys::remove_all(dir);
}

TEST_CASE("`flatsight record` says which topic no recorder listens on", "[system][recorder]") {
  std::string out;
  // Domain 230 is outside the test domains (100..229, one per test process) and within the
  // valid range (0..232): no recorder runs there. (test_domain() + 50 went past 232 for some pids
  // and the command line refused the value.)
  CHECK(record({"status", "--timeout", "1", "--domain", "230"}, &out) == 1);
  CHECK(out.find("no recorder listens on flatsight/recorder/command") != std::string::npos);
}

TEST_CASE("per-strip mode writes one file per strip named by its id, from head to tail", "[system][recorder][.modes]") {
  const std::string dir = fs::testing::temp_dir("recorder_strip");
  const std::string recordings = dir + "/recordings";
  auto p = participant();
  fs::dds::Writer<fs::idl::StripEventPubSubType> events(*p, fs::dds::kStripEventsTopic);
  fs::dds::Reader<fs::idl::RecorderStatusPubSubType> status(*p, fs::dds::kRecorderStatusTopic, 64);
  Process acq = start_acquisition(dir);
  Process recorder = start_recorder(dir, recordings, "mode: per-strip\n");
  REQUIRE(events.wait_for_readers(1, 30s));
  REQUIRE(wait_status(status, [](const fs::idl::RecorderStatus&) { return true; }, 30));
  auto event = [&](fs::idl::StripEventKind kind, const std::string& id) {
    fs::idl::StripEvent e;
    e.kind(kind);
    e.strip_id(id);
    e.stamp_ns(fs::common::monotonic_ns());
    events.write(e);
  };
  for (const std::string id : {"COIL-7", "COIL-8"}) {
    event(fs::idl::StripEventKind::HEAD_IN, id);
    // Recording, with frames in the file (the status reports them once a second).
    REQUIRE(wait_status(status, [&](const fs::idl::RecorderStatus& s) {
      return s.state() == fs::idl::RecorderState::RECORDING && s.name() == id && s.frames() >= 10;
    }, 30));
    event(fs::idl::StripEventKind::TAIL_OUT, id);
    REQUIRE(wait_status(status, [&](const fs::idl::RecorderStatus& s) {
      return s.state() == fs::idl::RecorderState::IDLE && s.name() == id;
    }, 20));
  }
  const auto files = mcap_files(recordings);
  REQUIRE(files.size() == 2);
  CHECK(fsys::path(files[0]).filename().string().rfind("COIL-7_", 0) == 0);
  CHECK(fsys::path(files[1]).filename().string().rfind("COIL-8_", 0) == 0);
  for (const auto& f : files) {
    const auto r = read_recording(f);
    CHECK(r.status.ok());
    CHECK(r.recording_metadata.at("reason") == "per-strip");
    CHECK(r.frames.size() >= 10);
  }
  recorder.signal();
  CHECK(recorder.wait(20) == 0);
  acq.signal();
  acq.wait(20);
  fsys::remove_all(dir);
}

/// Writes coil `address` (from 0) of the Modbus TCP server on 127.0.0.1:`port` with mbpoll, as a PLC.
int write_coil(int port, int address, int value) {
  Process p({"/usr/bin/mbpoll", "-m", "tcp", "-a", "1", "-t", "0", "-r", std::to_string(address + 1), "-1", "-o", "2",
             "-p", std::to_string(port), "127.0.0.1", std::to_string(value)});
  const int rc = p.wait(15);
  INFO("mbpoll: " << p.out() << p.err());
  CHECK(rc == 0);
  return rc;
}

/// Holding register `address` (from 0) read by mbpoll; nothing if it failed.
std::optional<int> read_register(int port, int address) {
  Process p({"/usr/bin/mbpoll", "-m", "tcp", "-a", "1", "-t", "4", "-r", std::to_string(address + 1), "-c", "1", "-1",
             "-o", "2", "-p", std::to_string(port), "127.0.0.1"});
  if (p.wait(15) != 0) return std::nullopt;
  std::smatch m;
  const std::string out = p.out();
  if (!std::regex_search(out, m, std::regex(R"(\[\d+\]:\s+(-?\d+))"))) return std::nullopt;
  return std::stoi(m[1]) & 0xFFFF;
}

TEST_CASE("the PLC's recorder coil, written over Modbus, starts and stops a recording that says the PLC started it",
          "[system][recorder][.plc]") {
  const std::string dir = fs::testing::temp_dir("recorder_plc");
  const std::string recordings = dir + "/recordings";
  auto p = participant();
  fs::dds::Writer<fs::idl::SpeedSamplePubSubType> speed(*p, fs::dds::kSpeedTopic);
  fs::dds::Reader<fs::idl::RecorderStatusPubSubType> status(*p, fs::dds::kRecorderStatusTopic, 64);
  Process recorder = start_recorder(dir, recordings, "topics: [flatsight/speed]\n");
  const std::string bridge_config =
      write_file(dir + "/bridge.yaml", "server:\n  port: 0\n  write_allowlist: [127.0.0.1]\n");
  Process bridge({fs::testing::bin("flatsight-hmi-bridge"), "--config", bridge_config}, env());
  int port = -1;
  const std::regex listening("Modbus server on tcp [0-9.]+:([0-9]+)");
  for (int i = 0; i < 400 && port < 0; ++i) {
    std::smatch m;
    const std::string err = bridge.err();
    if (std::regex_search(err, m, listening)) port = std::stoi(m[1]);
    std::this_thread::sleep_for(50ms);
  }
  INFO("bridge: " << bridge.err());
  REQUIRE(port > 0);
  REQUIRE(wait_status(status, [](const fs::idl::RecorderStatus&) { return true; }, 30));
  // The velocimeter, 50 samples a second, while the PLC records.
  std::atomic<bool> stop{false};
  std::thread velocimeter([&] {
    for (std::uint64_t seq = 0; !stop; ++seq) {
      fs::idl::SpeedSample s;
      s.seq(seq);
      s.stamp_ns(fs::common::monotonic_ns());
      s.speed_mps(1.5);
      s.valid(true);
      s.source("recorder_test");
      speed.write(s);
      std::this_thread::sleep_for(20ms);
    }
  });
  struct Join {
    std::atomic<bool>& stop;
    std::thread& t;
    ~Join() {
      stop = true;
      t.join();
    }
  } join{stop, velocimeter};

  // Commands are volatile: the PLC writes the coil once the bridge sees the recorder (its
  // recorder_state register, holding 5, leaves 65535), and again (0, then 1) if no start came.
  bool bridge_sees_recorder = false;
  for (int i = 0; i < 60 && !bridge_sees_recorder; ++i) {
    const auto v = read_register(port, 5);
    bridge_sees_recorder = v && *v != 65535;
    if (!bridge_sees_recorder) std::this_thread::sleep_for(500ms);
  }
  REQUIRE(bridge_sees_recorder);
  std::optional<fs::idl::RecorderStatus> started;
  for (int attempt = 0; attempt < 3 && !started; ++attempt) {
    if (attempt > 0) write_coil(port, 0, 0);
    write_coil(port, 0, 1);
    started = wait_status(status, [](const fs::idl::RecorderStatus& s) {
      return s.state() == fs::idl::RecorderState::RECORDING;
    }, 10);
  }
  REQUIRE(started);
  CHECK(started->name() == "plc");
  std::this_thread::sleep_for(1500ms);
  write_coil(port, 0, 0);
  const auto stopped = wait_status(status, [](const fs::idl::RecorderStatus& s) {
    return s.state() == fs::idl::RecorderState::IDLE && s.message().to_string().rfind("stopped: ", 0) == 0;
  }, 20);
  REQUIRE(stopped);

  const auto files = mcap_files(recordings);
  REQUIRE(files.size() == 1);
  CHECK(fsys::path(files[0]).filename().string().rfind("plc_", 0) == 0);
  const Recorded r = read_recording(files[0]);
  REQUIRE(r.status.ok());
  std::string metadata;
  for (const auto& [k, v] : r.recording_metadata) metadata += k + "=" + v + " ";
  INFO("flatsight.recording: " << metadata);
  CHECK(r.recording_metadata.at("reason") == "plc");
  CHECK(r.recording_metadata.at("started_by").rfind("plc 127.0.0.1", 0) == 0);
  CHECK(r.recording_metadata.at("command_id") != "0");
  CHECK(r.speed.size() >= 40);  // 1.5 s at 50 Hz, less the latency of the start and the stop
  bridge.signal();
  CHECK(bridge.wait(20) == 0);
  recorder.signal();
  CHECK(recorder.wait(20) == 0);
  fsys::remove_all(dir);
}

TEST_CASE("with a pre-trigger buffer the file begins N seconds before the start command", "[system][recorder][.modes]") {
  const std::string dir = fs::testing::temp_dir("recorder_pretrigger");
  const std::string recordings = dir + "/recordings";
  auto p = participant();
  Capture capture(*p);
  Process acq = start_acquisition(dir);
  Process recorder = start_recorder(dir, recordings, "pre_trigger_s: 1.5\n");
  REQUIRE(capture.wait_frames(3, 30));
  // The command from this process (a `flatsight record` process would add its own start-up time).
  fs::dds::Writer<fs::idl::RecorderCommandPubSubType> commands(*p, fs::dds::kRecorderCommandTopic);
  fs::dds::Reader<fs::idl::RecorderStatusPubSubType> status(*p, fs::dds::kRecorderStatusTopic, 64);
  REQUIRE(commands.wait_for_readers(1, 30s));
  std::this_thread::sleep_for(2500ms);  // the buffer fills
  fs::idl::RecorderCommand start;
  start.command_id(4711);
  start.action(fs::idl::RecorderAction::START_RECORDING);
  start.name("defect");
  const std::int64_t asked_ns = fs::common::wall_clock_ns();
  REQUIRE(commands.write(start));
  const auto answer = wait_status(status, [](const fs::idl::RecorderStatus& s) { return s.command_id() == 4711; }, 20);
  REQUIRE(answer);
  CHECK_FALSE(answer->command_refused());
  std::this_thread::sleep_for(500ms);
  std::string out;
  REQUIRE(record({"stop"}, &out) == 0);
  const auto files = mcap_files(recordings);
  REQUIRE(files.size() == 1);
  const auto r = read_recording(files[0]);
  REQUIRE(r.status.ok());
  INFO("file begins " << (asked_ns - static_cast<std::int64_t>(r.first_log_ns)) * 1e-9 << " s before the start");
  // 1.5 s before the command, less one frame period and the time the command took to arrive.
  CHECK(static_cast<std::int64_t>(r.first_log_ns) <= asked_ns - 1'400'000'000);
  CHECK(static_cast<std::int64_t>(r.first_log_ns) >= asked_ns - 3'000'000'000);
  CHECK(r.frames.size() >= 45);  // 1.5 s before and 0.5 s after, at 25 Hz
  // No gap: the frames' seq run without a hole from the buffer into the recording.
  CHECK(r.frames.rbegin()->first - r.frames.begin()->first + 1 == r.frames.size());
  recorder.signal();
  CHECK(recorder.wait(20) == 0);
  acq.signal();
  acq.wait(20);
  fsys::remove_all(dir);
}

/// What a playback published, as this process received it: each frame and speed sample's CDR bytes
/// by seq; each frame is answered at once with a strip profile for it (the extraction's credit).
class PlayedCapture {
 public:
  explicit PlayedCapture(fs::dds::Participant& p)
      : frames_(p, fs::dds::kFramesTopic, 256),
        speed_(p, fs::dds::kSpeedTopic, 4096),
        credits_(p, fs::dds::kStripProfilesTopic),
        thread_([this] { run(); }) {}
  ~PlayedCapture() {
    stop_ = true;
    thread_.join();
  }
  void clear() {
    std::lock_guard lock(mutex_);
    frames.clear();
    speed.clear();
    duplicates = 0;
    first_ns = last_ns = 0;
  }
  std::size_t counts(std::size_t* speed_count) {
    std::lock_guard lock(mutex_);
    *speed_count = speed.size();
    return frames.size();
  }
  std::mutex mutex_;
  std::map<std::uint64_t, std::vector<std::uint8_t>> frames, speed;
  std::size_t duplicates = 0;
  std::int64_t first_ns = 0, last_ns = 0;  // monotonic receive times of the first and last frame

 private:
  void run() {
    while (!stop_) {
      while (auto f = frames_.pop_for(2ms)) {
        fs::idl::StripProfile credit;
        credit.frame_seq(f->sample.seq());
        credit.stamp_ns(f->sample.stamp_ns());
        credits_.write(credit);
        std::vector<std::uint8_t> bytes;
        fs::dds::to_cdr<fs::dds::FrameTypeSupport>(f->sample, bytes);
        std::lock_guard lock(mutex_);
        if (!frames.emplace(f->sample.seq(), std::move(bytes)).second) ++duplicates;
        if (first_ns == 0) first_ns = f->received_ns;
        last_ns = f->received_ns;
      }
      while (auto s = speed_.pop_for(0ms)) {
        std::vector<std::uint8_t> bytes;
        fs::dds::to_cdr<fs::idl::SpeedSamplePubSubType>(s->sample, bytes);
        std::lock_guard lock(mutex_);
        if (!speed.emplace(s->sample.seq(), std::move(bytes)).second) ++duplicates;
      }
    }
  }
  fs::dds::Reader<fs::dds::FrameTypeSupport> frames_;
  fs::dds::Reader<fs::idl::SpeedSamplePubSubType> speed_;
  fs::dds::Writer<fs::idl::StripProfilePubSubType> credits_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

TEST_CASE("`flatsight record play FILE --rate max|R` publishes every frame and speed sample of the file bit-exact",
          "[system][recorder][.play]") {
  const std::string dir = fs::testing::temp_dir("recorder_play");
  const std::string recordings = dir + "/recordings";
  fsys::create_directories(recordings);
  const std::string file = recordings + "/coil.mcap";
  {
    // 60 frames of the demo's strip, every 4th stored RAW (as when compression falls behind).
    Process sim({fs::testing::bin("flatsight"), "simulate", "--scenario", source_dir() + "/deploy/scenarios/demo.yaml",
                 "--frames", "60", "--record", file, "--record-raw-every", "4"});
    INFO(sim.err());
    REQUIRE(sim.wait(120) == 0);
  }
  // What the file holds, as it is to be played: frames RAW (inflated), source "recording".
  std::map<std::uint64_t, std::vector<std::uint8_t>> want_frames, want_speed;
  std::int64_t first_stamp = 0, last_stamp = 0;
  {
    fs::recording::McapReader reader;
    REQUIRE(reader.open(file).ok());
    reader.for_each_message([&](const fs::recording::McapMessageView& m) {
      const std::string& topic = reader.channels().at(m.channel_id).topic;
      std::vector<std::uint8_t> bytes;
      if (topic == fs::dds::kFramesTopic) {
        fs::idl::Frame f;
        REQUIRE(fs::dds::from_cdr<fs::idl::FramePubSubType>(m.data, f));
        if (f.encoding() == fs::idl::FrameEncoding::ZLIB) {
          std::vector<std::uint8_t> raw;
          REQUIRE(fs::recording::decode_zlib(f.pixels(), static_cast<std::size_t>(f.height()) * f.step(), raw));
          f.pixels(std::move(raw));
          f.encoding(fs::idl::FrameEncoding::RAW);
        }
        f.source("recording");
        if (want_frames.empty()) first_stamp = f.stamp_ns();
        last_stamp = f.stamp_ns();
        fs::dds::to_cdr<fs::dds::FrameTypeSupport>(f, bytes);
        want_frames[f.seq()] = std::move(bytes);
      } else if (topic == fs::dds::kSpeedTopic) {
        fs::idl::SpeedSample sp;
        REQUIRE(fs::dds::from_cdr<fs::idl::SpeedSamplePubSubType>(m.data, sp));
        sp.source("recording");
        fs::dds::to_cdr<fs::idl::SpeedSamplePubSubType>(sp, bytes);
        want_speed[sp.seq()] = std::move(bytes);
      }
    });
  }
  REQUIRE(want_frames.size() == 60);
  REQUIRE(want_speed.size() >= 10);
  const double span_s = static_cast<double>(last_stamp - first_stamp) * 1e-9;

  auto p = participant();
  PlayedCapture played(*p);
  fs::dds::Reader<fs::idl::RecorderStatusPubSubType> status(*p, fs::dds::kRecorderStatusTopic, 64);
  Process recorder = start_recorder(dir, recordings);
  REQUIRE(wait_status(status, [](const fs::idl::RecorderStatus&) { return true; }, 30));
  for (const std::string rate : {"max", "1.5"}) {
    INFO("--rate " << rate);
    played.clear();
    std::string out;
    const auto t0 = std::chrono::steady_clock::now();
    REQUIRE(record({"play", "coil.mcap", "--rate", rate}, &out) == 0);
    INFO(out);
    CHECK(out.find("playing " + recordings + "/coil.mcap") != std::string::npos);
    if (rate == "max") CHECK(out.find("flow window 2 on flatsight/strip_profiles") != std::string::npos);
    // The playback ends: the status goes from PLAYING back to IDLE.
    REQUIRE(wait_status(status, [](const fs::idl::RecorderStatus& s) { return s.state() == fs::idl::RecorderState::PLAYING; }, 20));
    REQUIRE(wait_status(status, [](const fs::idl::RecorderStatus& s) { return s.state() == fs::idl::RecorderState::IDLE; }, 120));
    const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // The last speed samples may still be on their way (reliable).
    std::size_t speed_count = 0;
    for (int i = 0; i < 100 && (played.counts(&speed_count) < want_frames.size() || speed_count < want_speed.size()); ++i) {
      std::this_thread::sleep_for(50ms);
    }
    std::lock_guard lock(played.mutex_);
    CHECK(played.duplicates == 0);
    CHECK(played.frames.size() == want_frames.size());
    CHECK(played.speed.size() == want_speed.size());
    std::size_t frames_equal = 0, speed_equal = 0;
    for (const auto& [seq, bytes] : want_frames) {
      const auto got = played.frames.find(seq);
      if (got != played.frames.end() && got->second == bytes) ++frames_equal;
    }
    for (const auto& [seq, bytes] : want_speed) {
      const auto got = played.speed.find(seq);
      if (got != played.speed.end() && got->second == bytes) ++speed_equal;
    }
    CHECK(frames_equal == want_frames.size());
    CHECK(speed_equal == want_speed.size());
    const double frames_span_s = static_cast<double>(played.last_ns - played.first_ns) * 1e-9;
    INFO("recorded span " << span_s << " s; frames received over " << frames_span_s << " s; command to idle " << took_s
                          << " s");
    if (rate == "1.5") {
      // At 1.5 times the recorded timing: the span over 1.5 (the first frame leaves at once).
      CHECK(frames_span_s >= 0.5 * span_s / 1.5);
      CHECK(frames_span_s <= span_s / 1.5 + 1.0);
    }
  }
  recorder.signal();
  CHECK(recorder.wait(20) == 0);
  fsys::remove_all(dir);
}

TEST_CASE("after kill -9 at random moments each file passes recording check up to its last chunk and recover "
          "makes it whole",
          "[system][recorder][.faults]") {
  const std::string dir = fs::testing::temp_dir("recorder_kill");
  const std::string recordings = dir + "/recordings";
  Process acq = start_acquisition(dir, 50);
  // The seed is printed (and FLATSIGHT_TEST_SEED repeats it); bench_recorder_kill does 50 rounds.
  const char* seed_text = std::getenv("FLATSIGHT_TEST_SEED");
  const unsigned seed = seed_text != nullptr ? static_cast<unsigned>(std::stoul(seed_text)) : std::random_device{}();
  WARN("kill moments from seed " << seed << " (FLATSIGHT_TEST_SEED=" << seed << " repeats them)");
  std::mt19937 random(seed);
  std::uniform_int_distribution<int> wait_ms(300, 2000);
  for (int round = 0; round < 3; ++round) {
    Process recorder = start_recorder(dir, recordings, "file:\n  chunk_size_kb: 256\n");
    std::string out;
    REQUIRE(record({"start", "--name", "kill" + std::to_string(round)}, &out) == 0);
    const int ms = wait_ms(random);
    std::this_thread::sleep_for(std::chrono::milliseconds(ms));
    recorder.signal(SIGKILL);
    CHECK(recorder.wait(10) == 128 + SIGKILL);
    auto files = mcap_files(recordings);
    std::string file;
    for (const auto& f : files) {
      if (f.find("/kill" + std::to_string(round) + "_") != std::string::npos) file = f;
    }
    REQUIRE(!file.empty());
    INFO("round " << round << ": killed " << ms << " ms after the start; " << file);
    fs::recording::McapReader reader;
    const auto opened = reader.open(file);
    CHECK(opened.error == fs::recording::McapError::truncated);
    const std::uint64_t readable = reader.counts().message_count;
    const Recorded cut = read_recording(file);
    CHECK(cut.undecodable == 0);
    // `flatsight recording check`: damaged (exit 1) only by the cut, every message before it good.
    std::string checked;
    CHECK(recording({"check", file}, &checked) == 1);
    INFO(checked);
    CHECK(checked.find(std::to_string(readable) + " messages in ") != std::string::npos);
    CHECK(checked.find("good before the damage") != std::string::npos);
    CHECK(checked.find("does not decode") == std::string::npos);
    const std::string whole = file + ".recovered.mcap.tmp";
    REQUIRE(recording({"recover", file, whole}, &checked) == 0);
    CHECK(checked.find("kept " + std::to_string(readable) + " messages") != std::string::npos);
    CHECK(recording({"check", whole}, &checked) == 0);
    const Recorded fixed = read_recording(whole);
    CHECK(fixed.status.ok());
    CHECK(fixed.messages == readable);
    CHECK((fixed.frames == cut.frames));
    CHECK((fixed.speed == cut.speed));
    fsys::remove(whole);
  }
  acq.signal();
  acq.wait(20);
  fsys::remove_all(dir);
}

TEST_CASE("a disk filling up stops the recording cleanly with the error in the status, the file readable",
          "[system][recorder][.faults]") {
  const std::string dir = fs::testing::temp_dir("recorder_full");
  const std::string recordings = dir + "/small";
  fsys::create_directories(recordings);
  if (mount("tmpfs", recordings.c_str(), "tmpfs", 0, "size=16m") != 0) {
    WARN("cannot mount a tmpfs on " << recordings << " (not root?): disk-full test skipped");
    return;
  }
  struct Unmount {
    std::string path;
    ~Unmount() {
      if (!path.empty()) umount2(path.c_str(), MNT_DETACH);
    }
  } unmount{recordings};
  auto p = participant();
  fs::dds::Reader<fs::idl::RecorderStatusPubSubType> status(*p, fs::dds::kRecorderStatusTopic, 64);
  Process acq = start_acquisition(dir, 25, "adverse_noise");  // about 0.8 MiB per frame stored
  for (const bool with_margin : {true, false}) {
    // With min_free_mb the recorder stops while there is room for the summary (the file is whole);
    // without it the disk fills: the write fails, the file keeps every complete chunk.
    Process recorder = start_recorder(dir, recordings, with_margin ? "min_free_mb: 4\n" : "");
    std::string out;
    REQUIRE(record({"start", "--name", with_margin ? "margin" : "full"}, &out) == 0);
    INFO(out);
    const std::string name = with_margin ? "margin" : "full";
    const auto failed = wait_status(status, [&](const fs::idl::RecorderStatus& s) {
      return s.state() == fs::idl::RecorderState::FAILED && s.name() == name;
    }, 60);
    INFO(recorder.err());
    REQUIRE(failed);
    INFO(failed->last_error());
    CHECK(failed->last_error().to_string().find(with_margin ? "below min_free" : "No space left") != std::string::npos);
    const std::string file = failed->file().to_string();
    const auto r = read_recording(file);
    if (with_margin) {
      CHECK(r.status.ok());
    } else {
      CHECK((r.status.error == fs::recording::McapError::truncated || r.status.ok()));
    }
    CHECK(r.frames.size() > 5);
    CHECK(r.undecodable == 0);
    recorder.signal();
    CHECK(recorder.wait(20) == 0);
    for (const auto& f : mcap_files(recordings)) fsys::remove(f);
  }
  acq.signal();
  acq.wait(20);
  umount2(recordings.c_str(), MNT_DETACH);
  unmount.path.clear();
  fsys::remove_all(dir);
}
