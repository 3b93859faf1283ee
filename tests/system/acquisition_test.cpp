// flatsight-acquisition as a real process: frames and speed received over DDS by this process,
// from the emulator, from the Aravis GigE Vision fake camera and with a Modbus TCP peer.
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>

#include "../support/process.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"

using flatsight::testing::Process;
namespace fsdds = flatsight::dds;
namespace idl = flatsight::idl;

namespace {

std::string source_dir() {
  const char* s = std::getenv("FLATSIGHT_SOURCE_DIR");
  return s != nullptr ? s : ".";
}
std::string profiles() { return source_dir() + "/deploy/fastdds/one_host.xml"; }

std::map<std::string, std::string> env() {
  return {{"FLATSIGHT_DOMAIN", std::to_string(flatsight::testing::test_domain())},
          {"FLATSIGHT_DDS_PROFILES", profiles()}};
}

std::unique_ptr<fsdds::Participant> participant() {
  fsdds::ParticipantOptions options;
  options.profiles_file = profiles();
  options.domain = flatsight::testing::test_domain();
  options.name = "acquisition_test";
  std::string error;
  auto p = fsdds::Participant::create(options, &error);
  if (!p) FAIL("cannot create a DDS participant: " << error);
  return p;
}

std::string write_file(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = dir + "/" + name;
  std::ofstream(path) << text;
  return path;
}

/// The emulator's clean scenario at a fixed 25 Hz, with its speed.
std::string clean_25hz_config(const std::string& dir) {
  return write_file(dir, "acquisition.yaml",
                    "emulator:\n  scenario: " + source_dir() + "/deploy/scenarios/clean.yaml\ncamera:\n"
                    "  frames_per_m: 0\n  rate_hz: 25\nspeed:\n  source: emulator\n");
}

/// A scenario that accelerates from 0.25 to 2.5 m/s in 4.5 s (the clean scenario otherwise).
std::string ramp_scenario(const std::string& dir) {
  return write_file(dir, "ramp.yaml",
                    "name: ramp\nspeed:\n  initial_mps: 0.25\n  max_mps: 2.5\n  accel_mps2: 0.5\n"
                    "  hold_s: 120\nvelocimeter:\n  noise_mps: 0.0\n  noise_rel: 0.0\n");
}

Process start_acquisition(const std::string& config) {
  return Process({flatsight::testing::bin("flatsight-acquisition"), "--config", config}, env());
}

/// Stops the service with SIGTERM and expects an orderly exit 0.
void stop_cleanly(Process& p) {
  p.signal(SIGTERM);
  const int rc = p.wait(20);
  INFO("acquisition stderr: " << p.err());
  CHECK(rc == 0);
}

struct FrameInfo {
  std::uint64_t seq;
  std::int64_t stamp_ns;
  std::int64_t received_ns;
  double rate_hz;
  std::uint32_t width, height;
  std::size_t bytes;
  std::string source;
  int bits = 0;
};

std::vector<FrameInfo> collect_frames(fsdds::Reader<fsdds::FrameTypeSupport>& reader, std::size_t count,
                                      double timeout_s) {
  std::vector<FrameInfo> frames;
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (frames.size() < count && std::chrono::steady_clock::now() < until) {
    auto item = reader.pop_for(std::chrono::milliseconds(100));
    if (!item) continue;
    const auto& f = item->sample;
    FrameInfo info;
    info.seq = f.seq();
    info.stamp_ns = f.stamp_ns();
    info.received_ns = item->received_ns;
    info.rate_hz = f.rate_hz();
    info.width = f.width();
    info.height = f.height();
    info.bytes = f.pixels().size();
    info.source = f.source().to_string();
    info.bits = f.bits_per_pixel();
    frames.push_back(info);
  }
  return frames;
}

void check_rising(const std::vector<FrameInfo>& frames) {
  for (std::size_t i = 1; i < frames.size(); ++i) {
    INFO("frame " << i);
    REQUIRE(frames[i].seq > frames[i - 1].seq);
    REQUIRE(frames[i].stamp_ns > frames[i - 1].stamp_ns);
  }
}

double percentile_ms(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(p / 100.0 * v.size())))];
}

/// The latest health report of the acquisition service, waiting up to `timeout_s`.
std::optional<idl::Health> health_where(fsdds::Reader<idl::HealthPubSubType>& reader, double timeout_s,
                                        const std::function<bool(const idl::Health&)>& pred) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < until) {
    auto item = reader.pop_for(std::chrono::milliseconds(100));
    if (item && item->sample.service().to_string() == "acquisition" && pred(item->sample)) return item->sample;
  }
  return std::nullopt;
}

/// A counter of a health report; -1 when the report does not have it (the first report of a
/// service comes before its counters are set).
std::int64_t counter(const idl::Health& h, const std::string& name) {
  for (std::size_t i = 0; i < h.counter_names().size(); ++i)
    if (h.counter_names()[i].to_string() == name) return static_cast<std::int64_t>(h.counter_values()[i]);
  return -1;
}

/// True if nothing is bound to UDP 127.0.0.1:3956 (the GigE Vision control port). The fake camera
/// binds it with SO_REUSEADDR, so a second fake camera (one left running) would share the port
/// and answer for ours after we kill it: the tests refuse to run then rather than pass or fail
/// by accident.
bool gvcp_port_free() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return false;
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(3956);
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const bool free = ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
  ::close(fd);
  return free;
}

}  // namespace

TEST_CASE("emulator frames arrive over DDS in another process with rising sequence numbers",
          "[acquisition][system]") {
  const std::string dir = flatsight::testing::temp_dir("acq-emulator");
  const std::string config = clean_25hz_config(dir);
  auto p = participant();
  fsdds::Reader<fsdds::FrameTypeSupport> frames(*p, fsdds::kFramesTopic, 16);
  fsdds::Reader<idl::SpeedSamplePubSubType> speed(*p, fsdds::kSpeedTopic, 256);
  fsdds::Reader<idl::HealthPubSubType> health(*p, fsdds::kHealthTopic, 64);
  Process acq = start_acquisition(config);
  REQUIRE(frames.wait_for_writers(1, std::chrono::seconds(20)));
  const auto got = collect_frames(frames, 50, 20);
  INFO("acquisition stderr: " << acq.err());
  REQUIRE(got.size() == 50);
  check_rising(got);
  CHECK(got.front().source == "emulator:clean");
  CHECK(got.front().width == 1280);
  CHECK(got.front().height == 1024);
  CHECK(got.front().bytes == 1280u * 1024u);
  CHECK(got.front().rate_hz == Approx(25.0));
  // Stamps follow the schedule of the 25 Hz rate (the emulator renders at exactly these times).
  const double mean_interval_ms =
      1e-6 * static_cast<double>(got.back().stamp_ns - got.front().stamp_ns) / (got.size() - 1);
  CHECK(mean_interval_ms == Approx(40.0).epsilon(0.1));  // 10 %: a late render restarts the schedule
  std::vector<double> latency_ms;
  for (const auto& f : got) latency_ms.push_back(1e-6 * static_cast<double>(f.received_ns - f.stamp_ns));
  std::printf("emulator 1280x1024 @25 Hz: latency exposure->received p50 %.2f ms p99 %.2f ms, "
              "mean interval %.2f ms, seq gaps %llu\n",
              percentile_ms(latency_ms, 50), percentile_ms(latency_ms, 99), mean_interval_ms,
              static_cast<unsigned long long>(got.back().seq - got.front().seq + 1 - got.size()));
  // Speed samples flow too, on the same clock.
  auto s = speed.pop_for(std::chrono::seconds(5));
  REQUIRE(s);
  CHECK(s->sample.source().to_string() == "emulator:clean");
  CHECK(std::abs(s->sample.stamp_ns() - flatsight::common::monotonic_ns()) < 5'000'000'000LL);
  // Health: OK, the measured frame rate, and the service's own timings.
  auto report = health_where(health, 5, [](const idl::Health& h) {
    return h.state() == idl::HealthState::OK && counter(h, "frames") > 50;
  });
  REQUIRE(report);
  CHECK(counter(*report, "frames_per_s") >= 22);  // 25 Hz over a ~1 s report period, +-1 frame
  CHECK(counter(*report, "frames_per_s") <= 28);
  CHECK(counter(*report, "rate_mhz") == 25000);
  std::printf("health: frames_per_s %lld, processing p50 %.0f us p99 %.0f us, latency p50 %.0f us p99 %.0f us\n",
              static_cast<long long>(counter(*report, "frames_per_s")), report->processing_p50_us(),
              report->processing_p99_us(), report->latency_p50_us(), report->latency_p99_us());
  stop_cleanly(acq);
}

TEST_CASE("with --wait-for-readers the camera starts once frames and speed have readers, and they get frame 0",
          "[acquisition][system]") {
  const std::string dir = flatsight::testing::temp_dir("acq-wait");
  const std::string config = clean_25hz_config(dir);
  Process acq({flatsight::testing::bin("flatsight-acquisition"), "--config", config, "--wait-for-readers", "60"},
              env());
  // Nobody reads yet: it waits (at 25 Hz, 2 s would be 50 frames lost without the option).
  std::this_thread::sleep_for(std::chrono::seconds(2));
  REQUIRE(acq.running());
  CHECK(acq.err().find("waiting up to 60.0 s for 1 reader(s) of flatsight/frames and 1 of flatsight/speed") != std::string::npos);
  auto p = participant();
  fsdds::Reader<fsdds::FrameTypeSupport> frames(*p, fsdds::kFramesTopic, 16);
  fsdds::Reader<idl::HealthPubSubType> health(*p, fsdds::kHealthTopic, 64);
  // Frames alone are not enough: the speed has no reader yet.
  std::this_thread::sleep_for(std::chrono::seconds(1));
  CHECK(frames.received() == 0);
  fsdds::Reader<idl::SpeedSamplePubSubType> speed(*p, fsdds::kSpeedTopic, 256);
  const auto got = collect_frames(frames, 10, 20);
  INFO("acquisition stderr: " << acq.err());
  REQUIRE(got.size() == 10);
  // The first frames (the writer matches our reader a few ms before our reader matches it back,
  // and frames are best effort): without the wait, the 3 s above at 25 Hz would be 75 lost.
  CHECK(got.front().seq <= 5);
  check_rising(got);
  auto s = speed.pop_for(std::chrono::seconds(5));
  REQUIRE(s);
  CHECK(s->sample.seq() <= 5);
  // Health names the matched readers (this process's).
  auto report = health_where(health, 5, [](const idl::Health& h) { return counter(h, "frames_readers") >= 0; });
  REQUIRE(report);
  CHECK(counter(*report, "frames_readers") == 1);
  CHECK(counter(*report, "speed_readers") == 1);
  stop_cleanly(acq);
}

TEST_CASE("with --wait-for-readers and no reader the camera starts after the wait, with a warning",
          "[acquisition][system]") {
  const std::string dir = flatsight::testing::temp_dir("acq-wait-timeout");
  const std::string config = clean_25hz_config(dir);
  Process acq({flatsight::testing::bin("flatsight-acquisition"), "--config", config, "--wait-for-readers", "1"},
              env());
  auto p = participant();
  fsdds::Reader<idl::HealthPubSubType> health(*p, fsdds::kHealthTopic, 64);
  // The health publisher comes with the camera, after the wait: frames are counted, none read.
  auto report = health_where(health, 20, [](const idl::Health& h) { return counter(h, "frames") > 10; });
  INFO("acquisition stderr: " << acq.err());
  REQUIRE(report);
  CHECK(counter(*report, "frames_readers") == 0);
  CHECK(acq.err().find("WARNING: after 1.0 s flatsight/frames has 0 reader(s) and flatsight/speed 0: "
                       "starting anyway") != std::string::npos);
  stop_cleanly(acq);
}

TEST_CASE("the frame rate follows the emulated strip speed", "[acquisition][system]") {
  const std::string dir = flatsight::testing::temp_dir("acq-ramp");
  const std::string config = write_file(dir, "acquisition.yaml",
                                        "emulator:\n  scenario: " + ramp_scenario(dir) +
                                            "\ncamera:\n  frames_per_m: 20\n  rate_hz: 5\n  min_rate_hz: 5\n"
                                            "  max_rate_hz: 100\nspeed:\n  poll_hz: 50\n");
  auto p = participant();
  fsdds::Reader<fsdds::FrameTypeSupport> frames(*p, fsdds::kFramesTopic, 16);
  Process acq = start_acquisition(config);
  REQUIRE(frames.wait_for_writers(1, std::chrono::seconds(20)));
  // Until the rate reaches 50 Hz: the speed rises 0.25 -> 2.5 m/s in 4.5 s, the rate 5 -> 50 Hz.
  // The reader matches a second or two into the ramp; its first frames are well below 40 Hz
  // unless discovery took over 3 s.
  std::vector<FrameInfo> got;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until) {
    auto more = collect_frames(frames, 1, 1);
    if (more.empty()) continue;
    got.push_back(more.front());
    if (got.back().rate_hz > 49.0 && got.size() > 20) break;
  }
  INFO("acquisition stderr: " << acq.err());
  REQUIRE(got.size() > 20);
  check_rising(got);
  const double first_rate = got.front().rate_hz;
  const double last_rate = got.back().rate_hz;
  std::printf("rate follows speed: first frame %.1f Hz, last %.1f Hz, %zu frames\n", first_rate,
              last_rate, got.size());
  CHECK(last_rate == Approx(50.0).epsilon(0.03));  // 2.5 m/s * 20 /m; 2 % rate tolerance + ripple
  CHECK(first_rate < 0.8 * last_rate);
  // The frames really come at the rate they carry: the stamp interval before the last frame.
  const auto& a = got[got.size() - 6];
  const auto& b = got.back();
  const double interval_s = 1e-9 * static_cast<double>(b.stamp_ns - a.stamp_ns) / static_cast<double>(b.seq - a.seq);
  CHECK(interval_s == Approx(1.0 / 50.0).epsilon(0.15));  // a rate step within the window moves it
  stop_cleanly(acq);
}

TEST_CASE("frames from the Aravis fake camera arrive, and a killed camera is reconnected",
          "[acquisition][system][aravis]") {
  const std::string fake = "/usr/bin/arv-fake-gv-camera-0.8";
  if (access(fake.c_str(), X_OK) != 0) {
    WARN("arv-fake-gv-camera-0.8 not installed (Debian aravis-tools): skipped");
    return;
  }
  if (!gvcp_port_free()) FAIL("UDP 127.0.0.1:3956 is already taken (another fake camera left running?)");
  const std::string dir = flatsight::testing::temp_dir("acq-aravis");
  const std::string config = write_file(
      dir, "acquisition.yaml",
      "camera:\n  source: aravis\n  frames_per_m: 0\n  rate_hz: 20\n  lost_after_s: 1.0\n"
      "  grab_timeout_ms: 200\n  reconnect_initial_s: 0.2\n  reconnect_max_s: 1.0\n"
      "  aravis:\n    device: 127.0.0.1\n    pixel_format: Mono8\nspeed:\n  source: none\n"
      "health:\n  period_ms: 200\n");
  auto p = participant();
  fsdds::Reader<fsdds::FrameTypeSupport> frames(*p, fsdds::kFramesTopic, 16);
  fsdds::Reader<idl::HealthPubSubType> health(*p, fsdds::kHealthTopic, 64);
  auto camera = std::make_unique<Process>(std::vector<std::string>{fake, "-i", "127.0.0.1"});
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  Process acq = start_acquisition(config);
  REQUIRE(frames.wait_for_writers(1, std::chrono::seconds(20)));
  const auto first = collect_frames(frames, 20, 20);
  INFO("acquisition stderr: " << acq.err());
  REQUIRE(first.size() == 20);
  check_rising(first);
  CHECK(first.front().source == "aravis:127.0.0.1");
  CHECK(first.front().width > 0);
  CHECK(first.front().bytes == std::size_t(first.front().width) * first.front().height);
  CHECK(first.back().rate_hz == Approx(20.0).epsilon(0.01));  // read back from the camera
  const double interval_ms = 1e-6 * static_cast<double>(first.back().stamp_ns - first[5].stamp_ns) /
                             static_cast<double>(first.back().seq - first[5].seq);
  std::printf("aravis fake camera %ux%u: mean interval %.2f ms at 20 Hz set\n", first.front().width,
              first.front().height, interval_ms);
  CHECK(interval_ms == Approx(50.0).epsilon(0.2));  // the fake camera paces by its frame rate register

  camera->signal(SIGKILL);
  camera->wait(5);
  // The report after the loss (the reader still holds reports from before the first connection,
  // which have camera_connected 0 too).
  auto down = health_where(health, 10, [](const idl::Health& h) {
    return counter(h, "camera_connected") == 0 && counter(h, "camera_lost") >= 1;
  });
  if (!down) FAIL("no health report with camera_connected 0; acquisition stderr: " << acq.err());
  CHECK(down->state() == idl::HealthState::ERROR);
  CHECK(down->message().to_string().find("aravis:127.0.0.1") != std::string::npos);
  while (frames.pop_for(std::chrono::milliseconds(0))) {
  }
  REQUIRE(gvcp_port_free());
  camera = std::make_unique<Process>(std::vector<std::string>{fake, "-i", "127.0.0.1"});
  const auto again = collect_frames(frames, 10, 20);
  if (again.size() != 10) FAIL("frames did not resume; acquisition stderr: " << acq.err());
  CHECK(again.front().seq > first.back().seq);  // the service's counter keeps rising
  check_rising(again);
  auto up = health_where(health, 5, [](const idl::Health& h) { return counter(h, "reconnects") > 0; });
  REQUIRE(up);
  CHECK(counter(*up, "camera_lost") >= 1);
  CHECK(counter(*up, "camera_connected") == 1);
  stop_cleanly(acq);
  camera->signal(SIGTERM);
  camera->wait(5);
}

TEST_CASE("the Aravis camera's frame rate is set from the emulated speed", "[acquisition][system][aravis]") {
  const std::string fake = "/usr/bin/arv-fake-gv-camera-0.8";
  if (access(fake.c_str(), X_OK) != 0) {
    WARN("arv-fake-gv-camera-0.8 not installed (Debian aravis-tools): skipped");
    return;
  }
  if (!gvcp_port_free()) FAIL("UDP 127.0.0.1:3956 is already taken (another fake camera left running?)");
  const std::string dir = flatsight::testing::temp_dir("acq-aravis-rate");
  const std::string config = write_file(
      dir, "acquisition.yaml",
      "emulator:\n  scenario: " + ramp_scenario(dir) + "\ncamera:\n  source: aravis\n  frames_per_m: 20\n  rate_hz: 5\n"
      "  aravis:\n    device: 127.0.0.1\n    pixel_format: Mono16\nspeed:\n  source: emulator\n");
  auto p = participant();
  fsdds::Reader<fsdds::FrameTypeSupport> frames(*p, fsdds::kFramesTopic, 16);
  Process camera({fake, "-i", "127.0.0.1"});
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  Process acq = start_acquisition(config);
  REQUIRE(frames.wait_for_writers(1, std::chrono::seconds(20)));
  std::vector<FrameInfo> got;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < until) {
    auto more = collect_frames(frames, 1, 1);
    if (more.empty()) continue;
    got.push_back(more.front());
    if (got.back().rate_hz > 49.0 && got.size() > 20) break;
  }
  INFO("acquisition stderr: " << acq.err());
  REQUIRE(got.size() > 20);
  check_rising(got);
  std::printf("aravis rate follows speed: first frame %.1f Hz, last %.1f Hz, %zu frames\n",
              got.front().rate_hz, got.back().rate_hz, got.size());
  CHECK(got.back().bits == 16);  // Mono16 set through GenICam, mapped to MONO16
  CHECK(got.back().bytes == 2u * got.back().width * got.back().height);
  CHECK(got.back().rate_hz == Approx(50.0).epsilon(0.03));  // read back from the camera
  CHECK(got.front().rate_hz < 0.8 * got.back().rate_hz);
  const auto& a = got[got.size() - 6];
  const auto& b = got.back();
  const double interval_s = 1e-9 * static_cast<double>(b.stamp_ns - a.stamp_ns) / static_cast<double>(b.seq - a.seq);
  CHECK(interval_s == Approx(1.0 / 50.0).epsilon(0.2));  // the fake camera runs at the rate set
  stop_cleanly(acq);
  camera.signal(SIGTERM);
  camera.wait(5);
}

TEST_CASE("the speed comes from a Modbus TCP peer and turns invalid when the peer stops",
          "[acquisition][system][modbus]") {
  // The peer holds 1500 mm/s in holding register 7; 0.001 m/s per count.
  Process peer({"/usr/bin/python3", source_dir() + "/tests/system/peers/modbus_speed_peer.py", "--port", "0",
                "--set", "7=1500"});
  std::string port;
  for (int i = 0; i < 100 && port.empty(); ++i) {
    const std::string out = peer.out();
    if (out.rfind("PORT ", 0) == 0) port = out.substr(5, out.find('\n') - 5);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  INFO("peer stderr: " << peer.err());
  REQUIRE_FALSE(port.empty());
  const std::string dir = flatsight::testing::temp_dir("acq-modbus");
  const std::string config = write_file(
      dir, "acquisition.yaml",
      "emulator:\n  scenario: " + source_dir() + "/deploy/scenarios/clean.yaml\ncamera:\n  frames_per_m: 20\n"
      "speed:\n  source: modbus\n  poll_hz: 20\n  modbus:\n    port: " + port +
      "\n    address: 7\n    scale: 0.001\n    timeout_ms: 200\nhealth:\n  period_ms: 200\n");
  auto p = participant();
  fsdds::Reader<idl::SpeedSamplePubSubType> speed(*p, fsdds::kSpeedTopic, 256);
  fsdds::Reader<fsdds::FrameTypeSupport> frames(*p, fsdds::kFramesTopic, 4);
  fsdds::Reader<idl::HealthPubSubType> health(*p, fsdds::kHealthTopic, 64);
  Process acq = start_acquisition(config);
  INFO("acquisition stderr: " << acq.err());
  REQUIRE(speed.wait_for_writers(1, std::chrono::seconds(20)));
  int valid = 0;
  std::string source;
  for (int i = 0; i < 200 && valid < 10; ++i) {
    auto s = speed.pop_for(std::chrono::milliseconds(100));
    if (!s) continue;
    source = s->sample.source().to_string();
    if (s->sample.valid()) {
      ++valid;
      CHECK(s->sample.speed_mps() == Approx(1.5));
    }
  }
  REQUIRE(valid == 10);
  CHECK(source == "modbus:127.0.0.1:" + port + "/holding:7");
  // 1.5 m/s * 20 frames/m: the camera runs at 30 Hz.
  std::optional<double> rate;
  for (int i = 0; i < 50; ++i) {
    auto f = frames.pop_for(std::chrono::milliseconds(100));
    if (f && std::abs(f->sample.rate_hz() - 30.0) < 0.01) {
      rate = f->sample.rate_hz();
      break;
    }
  }
  CHECK(rate.has_value());

  // Frozen peer: the connection stays up but nothing answers -> timeouts.
  peer.signal(SIGSTOP);
  while (speed.pop_for(std::chrono::milliseconds(0))) {
  }
  auto warn = health_where(health, 10, [](const idl::Health& h) { return h.state() == idl::HealthState::WARNING; });
  REQUIRE(warn);
  CHECK(warn->message().to_string().find("modbus:127.0.0.1:" + port) != std::string::npos);
  CHECK(counter(*warn, "speed_invalid") > 0);
  // Gone peer: connection refused. Every sample from now on is invalid, none repeats 1.5.
  peer.signal(SIGKILL);
  peer.wait(5);
  while (speed.pop_for(std::chrono::milliseconds(0))) {
  }
  int invalid = 0;
  for (int i = 0; i < 100 && invalid < 10; ++i) {
    auto s = speed.pop_for(std::chrono::milliseconds(100));
    if (!s) continue;
    REQUIRE_FALSE(s->sample.valid());
    ++invalid;
  }
  CHECK(invalid == 10);
  stop_cleanly(acq);
}

TEST_CASE("a configuration error stops the service with one line naming the key", "[acquisition][system]") {
  const std::string dir = flatsight::testing::temp_dir("acq-bad");
  const std::string config = write_file(dir, "bad.yaml", "camera:\n  max_rate_hz: -3\n");
  Process acq = start_acquisition(config);
  CHECK(acq.wait(20) == 2);
  const std::string err = acq.err();
  CHECK(err.find("bad.yaml") != std::string::npos);
  CHECK(err.find("'camera.max_rate_hz'") != std::string::npos);
  CHECK(std::count(err.begin(), err.end(), '\n') == 1);

  Process missing({flatsight::testing::bin("flatsight-acquisition"), "--config", dir + "/absent.yaml"}, env());
  CHECK(missing.wait(20) == 2);
  CHECK(missing.err().find("absent.yaml") != std::string::npos);

  Process help({flatsight::testing::bin("flatsight-acquisition"), "--help"}, env());
  CHECK(help.wait(20) == 0);
  CHECK(help.out().find("--config") != std::string::npos);
}
