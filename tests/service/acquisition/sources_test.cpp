// The shipped sources on their own: the emulator camera and velocimeter, the OpenCV video source
// on a file written here, the Modbus source with nobody listening.
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

#include <unistd.h>

#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include <flatsight/idl/Frame.h>

#include "flatsight/acquisition/sources.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/sim/emulator.hpp"

using namespace flatsight::acquisition;
namespace idl = flatsight::idl;

namespace {
EmulatorConfig emulator_config() {
  EmulatorConfig c;
  c.scenario.name = "test";
  c.seed = 7;
  return c;
}
}  // namespace

TEST_CASE("the emulator camera renders the frame of each scheduled time, one period apart",
          "[acquisition][sources]") {
  auto clock = make_emulator_clock(emulator_config());
  CameraConfig config;
  // Low rates: a render slower than a whole period (a loaded machine) restarts the schedule,
  // which this test must not mistake for a wrong period.
  config.rate_hz = 5.0;
  auto camera = make_emulator_camera(clock, config);
  std::string error;
  REQUIRE(camera->open(&error));
  CHECK(camera->name() == "emulator:test");
  idl::Frame a, b, c;
  REQUIRE(camera->grab(a, std::chrono::seconds(1)).status == GrabStatus::kFrame);
  REQUIRE(camera->grab(b, std::chrono::seconds(1)).status == GrabStatus::kFrame);
  CHECK(b.stamp_ns() - a.stamp_ns() == 200'000'000);  // 5 Hz, exactly: the schedule, not the clock
  REQUIRE(camera->set_frame_rate(10.0, &error) == 10.0);
  REQUIRE(camera->grab(c, std::chrono::seconds(1)).status == GrabStatus::kFrame);
  CHECK(c.stamp_ns() - b.stamp_ns() == 100'000'000);  // the new rate applies to the next frame
  CHECK(c.width() == 1280);
  CHECK(c.height() == 1024);
  CHECK(c.pixel_format() == idl::PixelFormat::MONO8);
  // The pixels are the emulator's image of that instant (same scenario and seed: bit-identical).
  const auto expected = clock->emulator->render_at(clock->time_s(c.stamp_ns()));
  REQUIRE(expected.image.isContinuous());
  REQUIRE(c.pixels().size() == expected.image.total());
  CHECK(std::memcmp(c.pixels().data(), expected.image.data, c.pixels().size()) == 0);
  // Stamps are on the monotonic clock, within a render of now.
  CHECK(std::abs(flatsight::common::monotonic_ns() - c.stamp_ns()) < 1'000'000'000);
}

TEST_CASE("a 12-bit emulated camera gives MONO16 frames with 12 significant bits", "[acquisition][sources]") {
  EmulatorConfig config = emulator_config();
  config.scenario.camera.bit_depth = 12;
  auto camera = make_emulator_camera(make_emulator_clock(config), CameraConfig{});
  std::string error;
  REQUIRE(camera->open(&error));
  idl::Frame frame;
  REQUIRE(camera->grab(frame, std::chrono::seconds(1)).status == GrabStatus::kFrame);
  CHECK(frame.pixel_format() == idl::PixelFormat::MONO16);
  CHECK(frame.bits_per_pixel() == 12);
  CHECK(frame.step() == 2 * frame.width());
  std::uint16_t largest = 0;
  for (std::size_t i = 0; i + 1 < frame.pixels().size(); i += 2)
    largest = std::max<std::uint16_t>(largest, frame.pixels()[i] | (frame.pixels()[i + 1] << 8));
  CHECK(largest <= 4095);
  CHECK(largest > 255);  // the stripe uses the 12-bit range, not 8 bits in a 16-bit word
}

TEST_CASE("the emulator velocimeter reads the scenario's speed on the monotonic clock",
          "[acquisition][sources]") {
  auto clock = make_emulator_clock(emulator_config());
  auto speed = make_emulator_speed(clock);
  const auto r = speed->read();
  REQUIRE(r.valid);
  // At t ~ 0 the default scenario runs at initial_mps = 0.5 m/s; noise 0.002 + 0.1 % (1 sigma),
  // acceleration 0.5 m/s^2 over the few ms since construction: 0.02 covers both many times over.
  CHECK(r.speed_mps == Approx(0.5).margin(0.02));
  CHECK(std::abs(flatsight::common::monotonic_ns() - r.stamp_ns) < 1'000'000'000);
}

TEST_CASE("the video source plays a file at the chosen rate and loops or ends at its end",
          "[acquisition][sources][video]") {
  const std::string path = "/tmp/flatsight-acq-video-" + std::to_string(::getpid()) + ".avi";
  {
    cv::VideoWriter writer(path, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0,
                           cv::Size(64, 48), true);
    REQUIRE(writer.isOpened());
    for (int i = 0; i < 5; ++i) writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(40 * i)));
  }
  CameraConfig config;
  config.source = "video";
  config.video.device = path;
  config.rate_hz = 100.0;
  for (const bool loop : {true, false}) {
    INFO("loop " << loop);
    config.video.loop = loop;
    auto camera = make_video_camera(config);
    std::string error;
    REQUIRE(camera->open(&error));
    idl::Frame frame;
    int frames = 0;
    GrabResult last;
    for (int i = 0; i < 8; ++i) {
      last = camera->grab(frame, std::chrono::seconds(1));
      if (last.status != GrabStatus::kFrame) break;
      ++frames;
      CHECK(frame.width() == 64);
      CHECK(frame.height() == 48);
      CHECK(frame.pixel_format() == idl::PixelFormat::MONO8);
    }
    if (loop) {
      CHECK(frames == 8);
    } else {
      CHECK(frames == 5);
      CHECK(last.status == GrabStatus::kLost);
      CHECK(last.message == "end of video");
    }
  }
  std::remove(path.c_str());
}

TEST_CASE("a Modbus source with nobody listening gives invalid readings with the reason",
          "[acquisition][sources][modbus]") {
  ModbusConfig config;
  config.host = "127.0.0.1";
  config.port = 1;  // nothing listens on tcpmux on a test machine
  auto speed = make_modbus_speed(config);
  const auto r = speed->read();
  CHECK_FALSE(r.valid);
  CHECK(r.error.find("cannot connect") != std::string::npos);
  CHECK(speed->name() == "modbus:127.0.0.1:1/holding:0");
}
