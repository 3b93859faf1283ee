// The extraction service over DDS: emulator frames in, strip profiles out; bad frames mixed in are
// counted in health and skipped, never a crash.
#include <catch2/catch.hpp>

#include <filesystem>
#include <thread>

#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/sim/emulator.hpp"
#include "process.hpp"

namespace fs = flatsight;
using fs::testing::Process;

namespace {

std::string source_dir() {
  const char* s = std::getenv("FLATSIGHT_SOURCE_DIR");
  return s != nullptr ? s : ".";
}

std::map<std::string, std::string> env() {
  return {{"FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain())},
          {"FLATSIGHT_DDS_PROFILES", source_dir() + "/deploy/fastdds/one_host.xml"}};
}

fs::idl::Frame to_frame(const cv::Mat& image, std::uint64_t seq) {
  fs::idl::Frame f;
  f.seq(seq);
  f.stamp_ns(static_cast<std::int64_t>(seq) * 25'000'000);
  f.width(static_cast<std::uint32_t>(image.cols));
  f.height(static_cast<std::uint32_t>(image.rows));
  f.step(static_cast<std::uint32_t>(image.step[0]));
  f.bits_per_pixel(8);
  f.pixel_format(fs::idl::PixelFormat::MONO8);
  f.encoding(fs::idl::FrameEncoding::RAW);
  f.rate_hz(40);
  f.source("test");
  f.pixels(std::vector<std::uint8_t>(image.data, image.data + image.total()));
  return f;
}

std::uint64_t counter(const fs::idl::Health& h, const std::string& name) {
  for (std::size_t i = 0; i < h.counter_names().size(); ++i) {
    if (h.counter_names()[i].to_string() == name) return h.counter_values()[i];
  }
  return 0;
}

}  // namespace

TEST_CASE("the extraction service turns frames into strip profiles and skips bad frames", "[system][extraction]") {
  const std::string dir = fs::testing::temp_dir("flatsight-extraction");
  const std::string scenario = source_dir() + "/deploy/scenarios/clean.yaml";
  Process simulate({fs::testing::bin("flatsight"), "simulate", "--scenario", scenario, "--frames", "1",
                    "--out", dir + "/sim"});
  REQUIRE(simulate.wait(120) == 0);
  REQUIRE(std::filesystem::exists(dir + "/sim/calibration.yaml"));

  Process service({fs::testing::bin("flatsight-extraction"), "--calibration", dir + "/sim/calibration.yaml"}, env());

  setenv("FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain()).c_str(), 1);
  setenv("FLATSIGHT_DDS_PROFILES", (source_dir() + "/deploy/fastdds/one_host.xml").c_str(), 1);
  std::string error;
  auto participant = fs::dds::Participant::create({}, &error);
  REQUIRE(participant);
  fs::dds::Writer<fs::dds::FrameTypeSupport> frames(*participant, fs::dds::kFramesTopic);
  fs::dds::Reader<fs::idl::StripProfilePubSubType> profiles(*participant, fs::dds::kStripProfilesTopic, 256);
  fs::dds::Reader<fs::idl::HealthPubSubType> health(*participant, fs::dds::kHealthTopic, 256);
  INFO(service.err());
  REQUIRE(frames.wait_for_readers(1, std::chrono::seconds(60)));
  REQUIRE(profiles.wait_for_writers(1, std::chrono::seconds(30)));

  const auto load = fs::sim::load_scenario_file(scenario);
  REQUIRE(load.ok());
  const fs::sim::StripEmulator emulator(load.scenario, 3);
  std::uint64_t seq = 0;
  int good = 0;
  for (int i = 0; i < 10; ++i) {
    const double t = 2.0 + 0.025 * i;  // the strip is under the laser by then
    const auto frame = emulator.render_at(t);
    frames.write(to_frame(frame.image, seq++));
    ++good;
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
  }
  const auto sample = emulator.render_at(2.5);
  auto wrong_size = to_frame(sample.image(cv::Rect(0, 0, 640, 512)).clone(), seq++);
  auto truncated = to_frame(sample.image, seq++);
  truncated.pixels().resize(truncated.pixels().size() / 2);
  auto bad_zlib = to_frame(sample.image, seq++);
  bad_zlib.encoding(fs::idl::FrameEncoding::ZLIB);
  cv::Mat white(sample.image.size(), CV_8UC1, cv::Scalar(255));
  auto saturated = to_frame(white, seq++);
  for (auto* f : {&wrong_size, &truncated, &bad_zlib, &saturated}) {
    frames.write(*f);
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
  }
  const auto last = emulator.render_at(3.0);
  frames.write(to_frame(last.image, seq++));
  ++good;

  int received = 0, with_strip = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (received < good && std::chrono::steady_clock::now() < until) {
    auto p = profiles.pop_for(std::chrono::milliseconds(100));
    if (!p) continue;
    ++received;
    if (p->sample.strip_present()) ++with_strip;
    CHECK(p->sample.x_mm().size() == static_cast<std::size_t>(sample.image.cols));
  }
  CHECK(received == good);
  CHECK(with_strip >= good - 4);  // the edge tracker needs a frame or two to lock on

  // Health reports the four bad frames, each under its reason.
  std::uint64_t unusable = 0;
  const auto health_until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (std::chrono::steady_clock::now() < health_until && unusable < 4) {
    auto h = health.pop_for(std::chrono::milliseconds(200));
    if (!h || h->sample.service().to_string() != "extraction") continue;
    unusable = counter(h->sample, "frames_unusable");
    if (unusable >= 4) {
      CHECK(counter(h->sample, "frames_wrong_size") == 1);
      CHECK(counter(h->sample, "frames_truncated") == 2);
      CHECK(counter(h->sample, "frames_saturated") == 1);
    }
  }
  CHECK(unusable == 4);
  CHECK(service.running());
  service.signal(SIGTERM);
  CHECK(service.wait(20) == 0);
}

TEST_CASE("the extraction service refuses a missing calibration with a clear message", "[system][extraction]") {
  Process service({fs::testing::bin("flatsight-extraction"), "--calibration", "/nonexistent/calibration.yaml"}, env());
  CHECK(service.wait(30) == 2);
  CHECK(service.err().find("/nonexistent/calibration.yaml") != std::string::npos);
}
