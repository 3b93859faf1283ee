// Multi-process tests: every topic type crosses from one process to another intact; the operator
// verbs of the command line see what another process publishes.
#include <catch2/catch.hpp>

#include <string>

#include "../support/process.hpp"

using flatsight::testing::Process;

namespace {
std::map<std::string, std::string> env() {
  const char* source = std::getenv("FLATSIGHT_SOURCE_DIR");
  return {{"FLATSIGHT_DOMAIN", std::to_string(flatsight::testing::test_domain())},
          {"FLATSIGHT_DDS_PROFILES",
           std::string(source != nullptr ? source : ".") + "/deploy/fastdds/one_host.xml"}};
}
}  // namespace

TEST_CASE("a sample of every IDL type written by one process is received intact by another",
          "[dds][system]") {
  const std::string type = GENERATE(as<std::string>{}, "Frame", "SpeedSample", "StripProfile",
                                    "FlatnessProfile", "StripEvent", "StripData", "RecorderCommand",
                                    "RecorderStatus", "Health");
  INFO("type " << type);
  Process reader({DDS_PEER, "expect", type, "--count", "3"}, env());
  Process writer({DDS_PEER, "publish", type, "--count", "3"}, env());
  const int reader_rc = reader.wait(40);
  INFO("reader stderr: " << reader.err());
  INFO("writer stderr: " << writer.err());
  CHECK(reader_rc == 0);
  CHECK(writer.wait(20) == 0);
}

TEST_CASE("flatsight echo prints as JSON a sample published by another process", "[dds][system]") {
  Process echo({flatsight::testing::bin("flatsight"), "echo", "flatsight/flatness_profiles", "--count",
                "2", "--timeout", "30"},
               env());
  Process writer({DDS_PEER, "publish", "FlatnessProfile", "--count", "2"}, env());
  REQUIRE(echo.wait(40) == 0);
  const std::string out = echo.out();
  INFO(out << echo.err());
  CHECK(out.find("\"strip_id\":\"COIL-1000\"") != std::string::npos);
  CHECK(out.find("\"strip_id\":\"COIL-1001\"") != std::string::npos);
  CHECK(out.find("\"defect\":\"QUARTER_BUCKLE\"") != std::string::npos);
  // The counts behind the quality flags (sample_makers.hpp: 12 invalid fibres, 40 flat ones).
  CHECK(out.find("\"fibres_invalid\":12") != std::string::npos);
  CHECK(out.find("\"rigid_reference_fibres\":40") != std::string::npos);
  CHECK(out.find("\"coverage\":0.98") != std::string::npos);
  writer.wait(20);
}

TEST_CASE("flatsight echo summarises frames instead of dumping their pixels", "[dds][system]") {
  Process echo({flatsight::testing::bin("flatsight"), "echo", "flatsight/frames", "--count", "1",
                "--timeout", "30"},
               env());
  Process writer({DDS_PEER, "publish", "Frame", "--count", "3"}, env());
  REQUIRE(echo.wait(40) == 0);
  const std::string out = echo.out();
  INFO(out << echo.err());
  CHECK(out.find("\"pixels_bytes\":2621440") != std::string::npos);
  CHECK(out.size() < 1000);
  writer.wait(20);
}

TEST_CASE("flatsight topics lists a topic published by another process with its type", "[dds][system]") {
  Process writer({DDS_PEER, "publish", "SpeedSample", "--count", "1"}, env());
  Process reader({DDS_PEER, "expect", "SpeedSample", "--count", "1"}, env());
  Process topics({flatsight::testing::bin("flatsight"), "topics", "--wait", "2"}, env());
  REQUIRE(topics.wait(20) == 0);
  const std::string out = topics.out();
  INFO(out << topics.err());
  CHECK(out.find("flatsight/speed") != std::string::npos);
  CHECK(out.find("flatsight::idl::SpeedSample") != std::string::npos);
  reader.wait(30);
  writer.wait(30);
}

TEST_CASE("flatsight echo refuses an unknown topic with a clear message", "[dds][system]") {
  Process echo({flatsight::testing::bin("flatsight"), "echo", "flatsight/nonsense", "--count", "1"}, env());
  CHECK(echo.wait(20) == 2);
  CHECK(echo.err().find("unknown topic 'flatsight/nonsense'") != std::string::npos);
}
