// The `recording` camera and speed sources: configuration, opening errors, and the service
// publishing a recording's frames and speed into fake outputs.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <flatsight/idl/Frame.h>
#include <flatsight/idl/SpeedSample.h>

#include "flatsight/acquisition/config.hpp"
#include "flatsight/acquisition/service.hpp"
#include "flatsight/acquisition/sources.hpp"
#include "flatsight/common/config.hpp"
#include "recording_files.hpp"

using namespace flatsight::acquisition;
namespace idl = flatsight::idl;
namespace fs = std::filesystem;
using flatsight::common::Config;
using flatsight::testing::make_test_frame;
using flatsight::testing::make_test_speed;
using flatsight::testing::RecordingFile;

namespace {

std::string temp_dir() {
  const fs::path dir = fs::temp_directory_path() / ("flatsight_acq_rec_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir.string();
}

ConfigLoad load(const std::string& text) { return load_config(Config::load_string(text, "acq.yaml"), temp_dir()); }

/// `frames` frames 10 ms apart, each followed by a speed sample (unless `with_speed` is false).
void write_file(const std::string& name, int frames, bool with_frames = true, bool with_speed = true) {
  RecordingFile file;
  REQUIRE(file.open(temp_dir() + "/" + name));
  for (int i = 0; i < frames; ++i) {
    const std::int64_t stamp = 1'000'000'000 + i * 10'000'000;
    if (with_frames) REQUIRE(file.frame(make_test_frame(static_cast<std::uint64_t>(i), stamp), 1000u + i));
    if (with_speed) REQUIRE(file.speed(make_test_speed(static_cast<std::uint64_t>(i), stamp + 1, 2.0), 1001u + i));
  }
  REQUIRE(file.close());
}

class FakeOutputs final : public Outputs {
 public:
  bool write_frame(const idl::Frame& frame) override {
    std::lock_guard lock(mutex);
    order += 'f';
    frames.push_back(frame);
    return true;
  }
  bool write_speed(const idl::SpeedSample& sample) override {
    std::lock_guard lock(mutex);
    order += 's';
    speeds.push_back(sample);
    return true;
  }
  std::mutex mutex;
  std::string order;
  std::vector<idl::Frame> frames;
  std::vector<idl::SpeedSample> speeds;
};

Status wait_until_played(AcquisitionService& service) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  Status s = service.status();
  while (s.playback_state.active && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    s = service.status();
  }
  return s;
}

}  // namespace

TEST_CASE("recording sources are configured by file, rate, loop and flow control", "[acquisition][recording]") {
  const auto c = load(
      "camera:\n  source: recording\n  recording:\n    file: coil.mcap\n    rate: max\n    loop: true\n"
      "    flow_window: 3\nspeed:\n  source: recording\n");
  REQUIRE(c.ok());
  CHECK(c.config.camera.recording.file == temp_dir() + "/coil.mcap");
  CHECK(c.config.camera.recording.max);
  CHECK(c.config.camera.recording.loop);
  CHECK(c.config.camera.recording.flow_window == 3);
  CHECK(c.config.speed.recording_file == c.config.camera.recording.file);  // the camera's file

  const auto rate = load("camera:\n  source: recording\n  recording:\n    file: a.mcap\n    rate: 2.5\n");
  REQUIRE(rate.ok());
  CHECK(rate.config.camera.recording.rate == 2.5);
  CHECK_FALSE(rate.config.camera.recording.max);
}

TEST_CASE("recording source configuration errors name the file and the key", "[acquisition][recording]") {
  auto c = load("camera:\n  source: recording\n");
  REQUIRE_FALSE(c.ok());
  CHECK(c.errors.front() ==
        "acq.yaml: key 'camera.recording.file': expected a recording file (MCAP) for camera.source 'recording', "
        "got none");
  c = load("camera:\n  source: recording\n  recording:\n    file: a.mcap\n    rate: fast\n");
  REQUIRE_FALSE(c.ok());
  CHECK(c.errors.front() == "acq.yaml: key 'camera.recording.rate': expected a rate factor > 0 or 'max', got 'fast'");
  c = load("camera:\n  recording:\n    file: a.mcap\n    rate: -2\n");
  REQUIRE_FALSE(c.ok());
  CHECK(c.errors.front().find("'camera.recording.rate'") != std::string::npos);
  c = load("speed:\n  source: recording\n");
  REQUIRE_FALSE(c.ok());
  CHECK(c.errors.front().find("acq.yaml: key 'speed.recording.file'") == 0);
}

TEST_CASE("a recording that cannot be played is refused naming the key and the file", "[acquisition][recording]") {
  auto c = load("camera:\n  source: recording\n  recording:\n    file: missing.mcap\nspeed:\n  source: none\n");
  REQUIRE(c.ok());
  std::string error;
  Sources s = make_sources(c.config, &error);
  CHECK_FALSE(s.playback);
  CHECK_FALSE(s.camera);
  CHECK(error == "acq.yaml: key 'camera.recording.file': " + temp_dir() + "/missing.mcap: cannot open: " +
                     "No such file or directory");

  write_file("frames_only.mcap", 3, true, false);
  c = load("camera:\n  source: recording\n  recording:\n    file: frames_only.mcap\nspeed:\n  source: recording\n");
  REQUIRE(c.ok());
  s = make_sources(c.config, &error);
  CHECK_FALSE(s.playback);
  CHECK(error == "acq.yaml: key 'camera.recording.file': " + temp_dir() + "/frames_only.mcap: no message on " +
                     "flatsight/speed");
}

TEST_CASE("the service publishes a recording's frames and speed in their recorded order", "[acquisition][recording]") {
  write_file("both.mcap", 20);
  const auto c = load("camera:\n  source: recording\n  recording:\n    file: both.mcap\n    rate: max\n"
                      "    flow_window: 0\nspeed:\n  source: recording\n");
  REQUIRE(c.ok());
  std::string error;
  Sources sources = make_sources(c.config, &error);
  REQUIRE(sources.playback);
  CHECK_FALSE(sources.camera);
  CHECK_FALSE(sources.speed);
  CHECK(sources.playback->name() == "recording:both.mcap");
  FakeOutputs outputs;
  AcquisitionService service(c.config.camera, c.config.speed, nullptr, nullptr, outputs, nullptr, nullptr,
                             std::move(sources.playback));
  service.start();
  const Status s = wait_until_played(service);
  service.stop();
  CHECK_FALSE(s.playback_state.active);
  std::string expected;
  for (int i = 0; i < 20; ++i) expected += "fs";
  CHECK(outputs.order == expected);
  for (std::size_t i = 0; i < outputs.frames.size(); ++i) {
    idl::Frame want = make_test_frame(i, 1'000'000'000 + static_cast<std::int64_t>(i) * 10'000'000);
    want.source("recording");
    CHECK(outputs.frames[i] == want);
  }
  CHECK(outputs.speeds[3].source() == "recording");
  CHECK(outputs.speeds[3].seq() == 3);
  CHECK(s.counters.frames == 20);
  CHECK(s.counters.speed_samples == 20);
  CHECK(s.camera_connected);
  CHECK(s.state == flatsight::dds::ServiceState::kOk);
  CHECK(s.message == "playback of recording:both.mcap ended: 20 frames, 20 speed samples");
  CHECK(s.speed_mps == 2.0);
}

TEST_CASE("camera and speed may play from two recordings, and a truncated one plays with a warning",
          "[acquisition][recording]") {
  write_file("frames.mcap", 30, true, false);
  write_file("speed.mcap", 30, false, true);
  fs::resize_file(temp_dir() + "/speed.mcap", fs::file_size(temp_dir() + "/speed.mcap") - 40);
  const auto c = load("camera:\n  source: recording\n  recording:\n    file: frames.mcap\n    rate: 4\n"
                      "speed:\n  source: recording\n  recording:\n    file: speed.mcap\n");
  REQUIRE(c.ok());
  std::string error;
  Sources sources = make_sources(c.config, &error);
  REQUIRE(sources.playback);
  REQUIRE(sources.warnings.size() == 1);
  CHECK(sources.warnings[0].find(temp_dir() + "/speed.mcap: offset ") == 0);
  CHECK(sources.warnings[0].find("last complete chunk") != std::string::npos);
  FakeOutputs outputs;
  AcquisitionService service(c.config.camera, c.config.speed, nullptr, nullptr, outputs, nullptr, nullptr,
                             std::move(sources.playback));
  service.start();
  const Status s = wait_until_played(service);
  service.stop();
  CHECK(outputs.frames.size() == 30);
  // The cut took the end of the summary: the one chunk with every speed sample is whole.
  CHECK(outputs.speeds.size() == 30);
  CHECK(s.counters.frames == 30);
}

TEST_CASE("with frames.encoding zlib a recording's zlib frames are published as stored, without a region of "
          "interest only",
          "[acquisition][recording]") {
  write_file("zlib.mcap", 5);
  auto play = [](const std::string& frames_section) {
    const auto c = load("camera:\n  source: recording\n  recording:\n    file: zlib.mcap\n    rate: max\n"
                        "    flow_window: 0\nspeed:\n  source: recording\nframes:\n" +
                        frames_section);
    REQUIRE(c.ok());
    std::string error;
    Sources sources = make_sources(c.config, &error);
    REQUIRE(sources.playback);
    auto outputs = std::make_unique<FakeOutputs>();
    AcquisitionService service(c.config.camera, c.config.speed, nullptr, nullptr, *outputs, nullptr, nullptr,
                               std::move(sources.playback));
    service.start();
    wait_until_played(service);
    service.stop();
    return outputs;
  };
  const auto stored = play("  encoding: zlib\n");
  REQUIRE(stored->frames.size() == 5);
  for (std::size_t i = 0; i < stored->frames.size(); ++i) {
    const idl::Frame want = make_test_frame(i, 1'000'000'000 + static_cast<std::int64_t>(i) * 10'000'000);
    const idl::Frame& got = stored->frames[i];
    REQUIRE(got.encoding() == idl::FrameEncoding::ZLIB);
    std::vector<std::uint8_t> inflated;
    REQUIRE(flatsight::recording::decode_zlib(got.pixels(), want.pixels().size(), inflated));
    CHECK(inflated == want.pixels());
    CHECK(got.seq() == want.seq());
    CHECK(got.stamp_ns() == want.stamp_ns());
  }
  // A region of interest needs the rows: the player inflates (the shell's frame mapping crops).
  const auto cropped = play("  encoding: zlib\n  roi_top: 0\n  roi_height: 4\n");
  REQUIRE(cropped->frames.size() == 5);
  CHECK(cropped->frames[0].encoding() == idl::FrameEncoding::RAW);
  const auto raw = play("  encoding: raw\n");
  REQUIRE(raw->frames.size() == 5);
  CHECK(raw->frames[0].encoding() == idl::FrameEncoding::RAW);
}
