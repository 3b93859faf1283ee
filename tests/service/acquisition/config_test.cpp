#include <catch2/catch.hpp>

#include <cstdlib>
#include <string>

#include "flatsight/acquisition/config.hpp"
#include "flatsight/common/config.hpp"

using namespace flatsight::acquisition;
using flatsight::common::Config;

namespace {
ConfigLoad load(const std::string& text) {
  return load_config(Config::load_string(text, "acq.yaml"), "");
}
std::string source_dir() {
  const char* dir = std::getenv("FLATSIGHT_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}
}  // namespace

TEST_CASE("an empty configuration gives the documented defaults", "[acquisition][config]") {
  const auto c = load("{}");
  REQUIRE(c.ok());
  CHECK(c.config.camera.source == "emulator");
  CHECK(c.config.camera.frames_per_m == 20.0);
  CHECK(c.config.camera.min_rate_hz == 5.0);
  CHECK(c.config.camera.max_rate_hz == 250.0);
  CHECK(c.config.speed.source == "emulator");
  CHECK(c.config.speed.modbus.port == 502);
}

TEST_CASE("a wrong value is reported with the file and the key", "[acquisition][config]") {
  const auto c = load("camera:\n  source: firewire\n");
  REQUIRE_FALSE(c.ok());
  CHECK(c.errors.front().find("acq.yaml") != std::string::npos);
  CHECK(c.errors.front().find("'camera.source'") != std::string::npos);
  CHECK(c.errors.front().find("firewire") != std::string::npos);

  const auto port = load("speed:\n  modbus:\n    port: 70000\n");
  REQUIRE_FALSE(port.ok());
  CHECK(port.errors.front().find("'speed.modbus.port'") != std::string::npos);
}

TEST_CASE("a misspelt key is an error, not ignored", "[acquisition][config]") {
  const auto c = load("camera:\n  frames_per_metre: 30\n");
  REQUIRE_FALSE(c.ok());
  CHECK(c.errors.front().find("camera.frames_per_metre") != std::string::npos);
}

TEST_CASE("rate limits in the wrong order are refused naming the key", "[acquisition][config]") {
  const auto c = load("camera:\n  min_rate_hz: 100\n  max_rate_hz: 50\n");
  REQUIRE_FALSE(c.ok());
  CHECK(c.errors.front().find("'camera.min_rate_hz'") != std::string::npos);
}

TEST_CASE("a scenario that cannot be read is reported under emulator.scenario", "[acquisition][config]") {
  const auto c = load("emulator:\n  scenario: /nonexistent/scenario.yaml\n");
  REQUIRE_FALSE(c.ok());
  CHECK(c.errors.front().find("'emulator.scenario'") != std::string::npos);
  CHECK(c.errors.front().find("/nonexistent/scenario.yaml") != std::string::npos);
}

TEST_CASE("the shipped example configuration is valid and its scenario path resolves",
          "[acquisition][config]") {
  const auto c = load_config_file(source_dir() + "/deploy/config/acquisition.yaml");
  INFO((c.errors.empty() ? std::string() : c.errors.front()));
  REQUIRE(c.ok());
  CHECK(c.config.emulator.scenario.name == "clean");
}

TEST_CASE("frames are sent raw unless frames.encoding asks for zlib, and a wrong encoding names the key",
          "[acquisition][config]") {
  CHECK(load("{}").config.frames.encoding == "raw");
  const auto zlib = load("frames:\n  encoding: zlib\n  zlib_level: 2\n");
  REQUIRE(zlib.ok());
  CHECK(zlib.config.frames.encoding == "zlib");
  CHECK(zlib.config.frames.zlib_level == 2);
  const auto bad = load("frames:\n  encoding: jpeg\n");
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.errors.front().find("'frames.encoding'") != std::string::npos);
  CHECK(bad.errors.front().find("jpeg") != std::string::npos);
  const auto level = load("frames:\n  zlib_level: 9\n");
  REQUIRE_FALSE(level.ok());
  CHECK(level.errors.front().find("'frames.zlib_level'") != std::string::npos);
}

TEST_CASE("a region of interest of rows is read from frames.roi_top and frames.roi_height", "[acquisition][config]") {
  CHECK(load("{}").config.frames.roi_height == 0);
  const auto roi = load("frames:\n  roi_top: 367\n  roi_height: 178\n  encoding: zlib\n");
  REQUIRE(roi.ok());
  CHECK(roi.config.frames.roi_top == 367);
  CHECK(roi.config.frames.roi_height == 178);
  const auto no_height = load("frames:\n  roi_top: 10\n");
  REQUIRE_FALSE(no_height.ok());
  CHECK(no_height.errors.front().find("'frames.roi_height'") != std::string::npos);
  const auto negative = load("frames:\n  roi_top: -1\n  roi_height: 5\n");
  REQUIRE_FALSE(negative.ok());
  CHECK(negative.errors.front().find("'frames.roi_top'") != std::string::npos);
  CHECK(negative.errors.front().find("-1") != std::string::npos);
}
