#include <catch2/catch.hpp>

#include <fstream>

#include "flatsight/common/config.hpp"

using flatsight::common::Config;

TEST_CASE("a good configuration file gives its values and no errors", "[config]") {
  const auto config = Config::load_string(
      "rate_hz: 40\nmode: emulator\nqueue:\n  depth: 8\n  policy: drop_oldest\ngains: [1, 2.5]\n"
      "record: true\n",
      "good.yaml");
  CHECK(config.number("rate_hz", 0, 1, 1000) == 40.0);
  CHECK(config.choice("mode", "x", {"emulator", "aravis"}) == "emulator");
  const auto queue = config.section("queue");
  CHECK(queue.integer("depth", 1, 1, 1024) == 8);
  CHECK(queue.string("policy", "") == "drop_oldest");
  CHECK(config.numbers("gains", {}, 0, 10) == std::vector<double>{1.0, 2.5});
  CHECK(config.boolean("record", false));
  config.reject_unknown_keys();
  CHECK(config.errors().empty());
}

TEST_CASE("absent keys take their defaults", "[config]") {
  const auto config = Config::load_string("{}", "empty.yaml");
  CHECK(config.number("rate_hz", 25.0, 1, 1000) == 25.0);
  CHECK(config.section("queue").integer("depth", 16, 1, 1024) == 16);
  CHECK_FALSE(config.error());
}

TEST_CASE("a value out of range is reported with the file, the key and the expected range", "[config]") {
  const auto config = Config::load_string("queue:\n  depth: 0\n", "svc.yaml");
  CHECK(config.section("queue").integer("depth", 16, 1, 1024) == 16);
  REQUIRE(config.error());
  CHECK(*config.error() == "svc.yaml: key 'queue.depth': expected an integer in [1, 1024], got '0'");
}

TEST_CASE("a value of the wrong type is reported", "[config]") {
  const auto config = Config::load_string("rate_hz: fast\nrecord: maybe\n", "svc.yaml");
  config.number("rate_hz", 40, 1, 1000);
  config.boolean("record", false);
  REQUIRE(config.errors().size() == 2);
  CHECK(config.errors()[0] == "svc.yaml: key 'rate_hz': expected a number in [1, 1000], got 'fast'");
  CHECK(config.errors()[1] == "svc.yaml: key 'record': expected true or false, got 'maybe'");
}

TEST_CASE("a word outside the allowed set is reported with the allowed words", "[config]") {
  const auto config = Config::load_string("source: webcam\n", "acq.yaml");
  CHECK(config.choice("source", "emulator", {"emulator", "aravis", "video"}) == "emulator");
  REQUIRE(config.error());
  CHECK(*config.error() ==
        "acq.yaml: key 'source': expected one of emulator, aravis, video, got 'webcam'");
}

TEST_CASE("a misspelt key is reported instead of being ignored", "[config]") {
  const auto config = Config::load_string("rate_hz: 40\nqueue:\n  detph: 8\n", "svc.yaml");
  config.number("rate_hz", 40, 1, 1000);
  config.section("queue").integer("depth", 8, 1, 64);
  config.reject_unknown_keys();
  REQUIRE(config.error());
  CHECK(*config.error() == "svc.yaml: key 'queue.detph': not a known key (misspelt?)");
}

TEST_CASE("a section that is not a mapping is reported", "[config]") {
  const auto config = Config::load_string("queue: 5\n", "svc.yaml");
  config.section("queue");
  REQUIRE(config.error());
  CHECK(*config.error() == "svc.yaml: key 'queue': expected a mapping of keys, got '5'");
}

TEST_CASE("malformed YAML is reported with its line", "[config]") {
  const auto config = Config::load_string("a: [1, 2\nb: 3\n", "broken.yaml");
  REQUIRE(config.error());
  CHECK(config.error()->rfind("broken.yaml: line ", 0) == 0);
  CHECK(config.error()->find("not valid YAML") != std::string::npos);
}

TEST_CASE("a missing file is reported with its name", "[config]") {
  const auto config = Config::load_file("/nonexistent/dir/svc.yaml");
  REQUIRE(config.error());
  CHECK(*config.error() == "/nonexistent/dir/svc.yaml: cannot open the configuration file");
}

TEST_CASE("a top level that is not a mapping is reported", "[config]") {
  const auto config = Config::load_string("- a\n- b\n", "list.yaml");
  REQUIRE(config.error());
  CHECK(*config.error() == "list.yaml: expected a mapping of keys at the top level, got a list");
}

TEST_CASE("a list with a bad element names the element", "[config]") {
  const auto config = Config::load_string("gains: [1, x, 3]\n", "g.yaml");
  CHECK(config.numbers("gains", {7.0}, 0, 10) == std::vector<double>{7.0});
  REQUIRE(config.error());
  CHECK(*config.error() == "g.yaml: key 'gains[1]': expected a number in [0, 10], got 'x'");
}

TEST_CASE("a file on disk is read like a string", "[config]") {
  const std::string path = "/tmp/flatsight-config-test.yaml";
  {
    std::ofstream out(path);
    out << "rate_hz: 55\n";
  }
  const auto config = Config::load_file(path);
  CHECK(config.number("rate_hz", 1, 1, 100) == 55.0);
  CHECK(config.name() == path);
  CHECK_FALSE(config.error());
}
