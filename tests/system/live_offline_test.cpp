// Live equals off line: a recording played at rate max into the live chain (flatsight-acquisition's
// recording sources, flatsight-extraction, flatsight-integration over DDS) gives the same
// profiles.csv and map.png as `flatsight replay` on the same file with the same configuration,
// bit for bit.
#include <catch2/catch.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <thread>

#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>

#include "chain_setup.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/topics.hpp"
#include "health_counters.hpp"
#include "process.hpp"

namespace fs = flatsight;
namespace idl = flatsight::idl;
using fs::testing::Process;
using fs::testing::read_health;
using Clock = std::chrono::steady_clock;

namespace {

std::string read_file(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

TEST_CASE("the live chain fed by a playback at rate max gives the profiles of flatsight replay bit for bit",
          "[system][playback][replay]") {
  const fs::testing::ChainFiles chain = fs::testing::prepare_chain("flatsight-live-offline");
  const std::string& dir = chain.dir;
  const std::string file = dir + "/strip.mcap";
  constexpr int kFrames = 200;  // the head_tail strip passes whole: head and tail
  Process simulate({fs::testing::bin("flatsight"), "simulate", "--scenario", chain.scenario, "--frames",
                    std::to_string(kFrames), "--record", file});
  REQUIRE(simulate.wait(120) == 0);
  std::ofstream(dir + "/playback.yaml") << "camera:\n  source: recording\n  recording:\n    file: strip.mcap\n"
                                        << "    rate: max\nspeed:\n  source: recording\n";

  // Off line first.
  const std::string calibration = dir + "/sim/calibration.yaml";
  Process replay({fs::testing::bin("flatsight"), "replay", file, "--extraction-config", chain.extraction_config,
                  "--integration-config", chain.integration_config, "--calibration", calibration, "--out",
                  dir + "/offline"});
  REQUIRE(replay.wait(120) == 0);
  INFO("replay: " << replay.err());

  // Live.
  const std::map<std::string, std::string> env = {
      {"FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain())},
      {"FLATSIGHT_DDS_PROFILES", fs::testing::source_dir() + "/deploy/fastdds/one_host.xml"}};
  setenv("FLATSIGHT_DOMAIN", env.at("FLATSIGHT_DOMAIN").c_str(), 1);
  setenv("FLATSIGHT_DDS_PROFILES", env.at("FLATSIGHT_DDS_PROFILES").c_str(), 1);
  std::string error;
  auto participant = fs::dds::Participant::create({}, &error);
  REQUIRE(participant);
  fs::dds::Reader<idl::StripEventPubSubType> events(*participant, fs::dds::kStripEventsTopic, 16);
  fs::dds::Reader<idl::HealthPubSubType> health(*participant, fs::dds::kHealthTopic, 256);
  Process integration({fs::testing::bin("flatsight-integration"), "--config", chain.integration_config, "--quiet"}, env);
  Process extraction({fs::testing::bin("flatsight-extraction"), "--config", chain.extraction_config}, env);
  std::map<std::string, std::int64_t> counters;
  auto value = [&](const std::string& key) { return counters.count(key) != 0 ? counters[key] : -1; };
  const auto link_until = Clock::now() + std::chrono::seconds(30);
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    read_health(health, counters);
  } while ((value("extraction/strip_profiles_readers") < 1 || value("integration/strip_profiles_writers") < 1) &&
           Clock::now() < link_until);
  REQUIRE(value("integration/strip_profiles_writers") >= 1);
  Process acquisition({fs::testing::bin("flatsight-acquisition"), "--config", dir + "/playback.yaml",
                       "--wait-for-readers", "30", "--exit-when-played"},
                      env);
  INFO("acquisition: " << acquisition.err());
  CHECK(acquisition.wait(120) == 0);
  bool tail = false;
  const auto until = Clock::now() + std::chrono::seconds(30);
  while ((!tail || value("extraction/profiles_published") + value("extraction/frames_unusable") < kFrames) &&
         Clock::now() < until) {
    while (auto e = events.pop_for(std::chrono::milliseconds(50))) {
      if (e->sample.kind() == idl::StripEventKind::TAIL_OUT) tail = true;
    }
    read_health(health, counters);
  }
  CHECK(tail);
  CHECK(value("extraction/frames_received") == kFrames);
  extraction.signal(SIGTERM);
  CHECK(extraction.wait(20) == 0);
  integration.signal(SIGTERM);
  CHECK(integration.wait(20) == 0);
  INFO("integration: " << integration.err().substr(0, 3000));

  const std::string live_csv = read_file(dir + "/strips/strip-1/profiles.csv");
  const std::string offline_csv = read_file(dir + "/offline/strip-1/profiles.csv");
  REQUIRE(!offline_csv.empty());
  CHECK(std::count(offline_csv.begin(), offline_csv.end(), '\n') > 1);
  CHECK(live_csv == offline_csv);
  CHECK(read_file(dir + "/strips/strip-1/map.png") == read_file(dir + "/offline/strip-1/map.png"));
  Process diff({fs::testing::bin("flatsight"), "diff", dir + "/strips", dir + "/offline"});
  CHECK(diff.wait(60) == 0);
  INFO("diff: " << diff.out());
}
