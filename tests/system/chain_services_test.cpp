// The whole chain as separate processes over DDS: emulated camera -> acquisition -> extraction ->
// integration, producing flatness profiles, strip events and the strip's map; and `flatsight
// integrate`, on the strip profiles and speed recorded off the wire, giving the same files.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <thread>
#include <vector>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "flatsight/dds/endpoints.hpp"
#include "chain_setup.hpp"
#include "flatsight/dds/json.hpp"
#include "process.hpp"

namespace fs = flatsight;
using fs::testing::Process;

namespace {
using fs::testing::source_dir;

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// The latest value of every health counter seen so far, by "service/counter".
void read_health(fs::dds::Reader<fs::idl::HealthPubSubType>& health, std::map<std::string, std::int64_t>& latest) {
  while (auto h = health.pop_for(std::chrono::milliseconds(0))) {
    for (std::size_t i = 0; i < h->sample.counter_names().size(); ++i) {
      latest[h->sample.service().to_string() + "/" + h->sample.counter_names()[i].to_string()] =
          static_cast<std::int64_t>(h->sample.counter_values()[i]);
    }
  }
}
}  // namespace

TEST_CASE("acquisition, extraction and integration over DDS produce the flatness of an emulated strip",
          "[system][chain]") {
  const fs::testing::ChainFiles chain = fs::testing::prepare_chain("flatsight-chain");
  const std::string& dir = chain.dir;
  const std::map<std::string, std::string> env = {
      {"FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain())},
      {"FLATSIGHT_DDS_PROFILES", source_dir() + "/deploy/fastdds/one_host.xml"}};

  setenv("FLATSIGHT_DOMAIN", env.at("FLATSIGHT_DOMAIN").c_str(), 1);
  setenv("FLATSIGHT_DDS_PROFILES", env.at("FLATSIGHT_DDS_PROFILES").c_str(), 1);
  std::string error;
  auto participant = fs::dds::Participant::create({}, &error);
  REQUIRE(participant);
  fs::dds::Reader<fs::idl::FlatnessProfilePubSubType> profiles(*participant, fs::dds::kFlatnessProfilesTopic, 256);
  fs::dds::Reader<fs::idl::StripEventPubSubType> events(*participant, fs::dds::kStripEventsTopic, 16);
  // The recording: strip profiles and speed, every one from the first (the acquisition waits for
  // two readers of speed: the integration and us), kept and written as `flatsight echo` writes
  // them once the run is over.
  fs::dds::Reader<fs::idl::StripProfilePubSubType> strip_profiles(*participant, fs::dds::kStripProfilesTopic, 8192);
  fs::dds::Reader<fs::idl::SpeedSamplePubSubType> speed(*participant, fs::dds::kSpeedTopic, 8192);
  fs::dds::Reader<fs::idl::HealthPubSubType> health(*participant, fs::dds::kHealthTopic, 256);
  std::vector<fs::idl::StripProfile> recorded_profiles;
  std::vector<fs::idl::SpeedSample> recorded_speed;
  auto record = [&] {
    while (auto s = strip_profiles.pop_for(std::chrono::milliseconds(0))) recorded_profiles.push_back(s->sample);
    while (auto s = speed.pop_for(std::chrono::milliseconds(0))) recorded_speed.push_back(s->sample);
  };

  Process integration({fs::testing::bin("flatsight-integration"), "--config", dir + "/integration.yaml"}, env);
  Process extraction({fs::testing::bin("flatsight-extraction"), "--config", dir + "/extraction.yaml"}, env);
  REQUIRE(profiles.wait_for_writers(1, std::chrono::seconds(30)));
  REQUIRE(strip_profiles.wait_for_writers(1, std::chrono::seconds(30)));
  // Extraction's strip profiles reach integration (and us) before the camera starts: both sides
  // of the link matched.
  std::map<std::string, std::int64_t> counters;
  auto value = [&](const std::string& key) { return counters.count(key) != 0 ? counters[key] : -1; };
  const auto link_until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    read_health(health, counters);
  } while ((value("extraction/strip_profiles_readers") < 2 || value("integration/strip_profiles_writers") < 1) &&
           std::chrono::steady_clock::now() < link_until);
  REQUIRE(value("extraction/strip_profiles_readers") >= 2);
  REQUIRE(value("integration/strip_profiles_writers") >= 1);
  Process acquisition({fs::testing::bin("flatsight-acquisition"), "--config", dir + "/acquisition.yaml",
                       "--wait-for-readers", "30", "--speed-readers", "2"},
                      env);

  int received = 0, usable = 0;
  bool tail = false, head = false;
  float largest = 0.0f;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(90);
  while (!tail && std::chrono::steady_clock::now() < until) {
    record();
    if (auto p = profiles.pop_for(std::chrono::milliseconds(50))) {
      ++received;
      const auto& s = p->sample;
      CHECK(s.iunits().size() == 200);
      if ((s.quality_flags() & fs::idl::QUALITY_INTERVAL_INVALID) == 0) {
        ++usable;
        largest = std::max(largest, s.max_iunits());
        // The counts behind the quality flags travel with the profile: a usable profile covers
        // at least min_coverage (0.9) of its interval, its defect score is a fraction.
        CHECK(s.coverage() >= 0.9f);
        CHECK(s.coverage() <= 1.0f);
        CHECK(s.defect_score() >= 0.0f);
        CHECK(s.defect_score() <= 1.0f);
        // quality is the fraction of valid fibres: the count of invalid ones says the same.
        CHECK(s.fibres_invalid() == static_cast<std::uint32_t>(std::lround(200.0 * (1.0 - s.quality()))));
      }
    }
    while (auto e = events.pop_for(std::chrono::milliseconds(0))) {
      if (e->sample.kind() == fs::idl::StripEventKind::HEAD_IN) head = true;
      if (e->sample.kind() == fs::idl::StripEventKind::TAIL_OUT) {
        tail = true;
        CHECK(e->sample.map_cols() == 200);
        CHECK(e->sample.map_rows() >= 1);
        CHECK(e->sample.length_m() > 2.0);
      }
    }
  }
  INFO("acquisition: " << acquisition.err().substr(0, 2000));
  INFO("extraction: " << extraction.err().substr(0, 2000));
  INFO("integration: " << integration.err().substr(0, 4000));
  CHECK(head);
  CHECK(tail);
  CHECK(received >= 2);
  CHECK(usable >= 1);
  // The scenario's strip has a centre buckle of 30 I-units: the profiles must show a defect of that
  // order (a flat reading would mean the chain lost the stripe).
  CHECK(largest > 5.0f);
  acquisition.signal(SIGTERM);
  CHECK(acquisition.wait(20) == 0);
  extraction.signal(SIGTERM);
  CHECK(extraction.wait(20) == 0);
  integration.signal(SIGTERM);
  CHECK(integration.wait(20) == 0);
  CHECK(std::filesystem::exists(dir + "/strips/strip-1/map.png"));
  CHECK(std::filesystem::exists(dir + "/strips/strip-1/profiles.csv"));

  // The recording, replayed off line through the same configuration, gives the live files.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  record();
  CHECK(strip_profiles.dropped() == 0);
  CHECK(speed.dropped() == 0);
  {
    std::ofstream strip_profiles_jsonl(dir + "/strip_profiles.jsonl"), speed_jsonl(dir + "/speed.jsonl");
    for (const auto& s : recorded_profiles) strip_profiles_jsonl << fs::dds::to_json(s).dump() << "\n";
    for (const auto& s : recorded_speed) speed_jsonl << fs::dds::to_json(s).dump() << "\n";
  }
  Process replay({fs::testing::bin("flatsight"), "integrate", "--strip-profiles", dir + "/strip_profiles.jsonl",
                  "--speed", dir + "/speed.jsonl", "--config", dir + "/integration.yaml", "--out", dir + "/replay",
                  "--quiet"});
  INFO("flatsight integrate: " << replay.err());
  REQUIRE(replay.wait(120) == 0);
  const std::string live = read_all(dir + "/strips/strip-1/profiles.csv");
  CHECK(live.size() > 1000);
  CHECK(read_all(dir + "/replay/strip-1/profiles.csv") == live);
  CHECK(read_all(dir + "/replay/strip-1/map.png") == read_all(dir + "/strips/strip-1/map.png"));
}
