// The whole chain as separate processes over DDS: emulated camera -> acquisition -> extraction ->
// integration, producing flatness profiles, strip events and the strip's map.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>

#include "flatsight/dds/endpoints.hpp"
#include "process.hpp"

namespace fs = flatsight;
using fs::testing::Process;

namespace {
std::string source_dir() {
  const char* s = std::getenv("FLATSIGHT_SOURCE_DIR");
  return s != nullptr ? s : ".";
}
}  // namespace

TEST_CASE("acquisition, extraction and integration over DDS produce the flatness of an emulated strip",
          "[system][chain]") {
  const std::string dir = fs::testing::temp_dir("flatsight-chain");
  const std::string scenario = source_dir() + "/deploy/scenarios/head_tail.yaml";
  const std::map<std::string, std::string> env = {
      {"FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain())},
      {"FLATSIGHT_DDS_PROFILES", source_dir() + "/deploy/fastdds/one_host.xml"}};

  // Site set-up, as deploy/demo does it: calibration and roll-path characterisation.
  Process simulate({fs::testing::bin("flatsight"), "simulate", "--scenario", scenario, "--frames", "1",
                    "--out", dir + "/sim"});
  REQUIRE(simulate.wait(120) == 0);
  Process roll({fs::testing::bin("flatsight"), "chain", "--scenario", scenario, "--frames", "1", "--out",
                dir + "/roll"});
  REQUIRE(roll.wait(120) == 0);
  REQUIRE(std::filesystem::exists(dir + "/roll/stripe.yaml"));
  std::ofstream(dir + "/extraction.yaml") << "calibration: " << dir << "/sim/calibration.yaml\n"
                                          << "stripe_params: " << dir << "/roll/stripe.yaml\n";
  std::ofstream(dir + "/integration.yaml") << "interval_m: 1.0\nout_dir: " << dir << "/strips\n"
                                           << "calibration: " << dir << "/sim/calibration.yaml\n";
  std::ofstream(dir + "/acquisition.yaml") << "emulator:\n  scenario: " << scenario << "\n  seed: 2\n"
                                           << "camera:\n  source: emulator\n  frames_per_m: 20\n"
                                           << "  max_rate_hz: 100\nspeed:\n  source: emulator\n";

  setenv("FLATSIGHT_DOMAIN", env.at("FLATSIGHT_DOMAIN").c_str(), 1);
  setenv("FLATSIGHT_DDS_PROFILES", env.at("FLATSIGHT_DDS_PROFILES").c_str(), 1);
  std::string error;
  auto participant = fs::dds::Participant::create({}, &error);
  REQUIRE(participant);
  fs::dds::Reader<fs::idl::FlatnessProfilePubSubType> profiles(*participant, fs::dds::kFlatnessProfilesTopic, 256);
  fs::dds::Reader<fs::idl::StripEventPubSubType> events(*participant, fs::dds::kStripEventsTopic, 16);

  Process integration({fs::testing::bin("flatsight-integration"), "--config", dir + "/integration.yaml"}, env);
  Process extraction({fs::testing::bin("flatsight-extraction"), "--config", dir + "/extraction.yaml"}, env);
  REQUIRE(profiles.wait_for_writers(1, std::chrono::seconds(30)));
  std::this_thread::sleep_for(std::chrono::seconds(2));  // extraction builds its look-up table
  Process acquisition({fs::testing::bin("flatsight-acquisition"), "--config", dir + "/acquisition.yaml"}, env);

  int received = 0, usable = 0;
  bool tail = false, head = false;
  float largest = 0.0f;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(90);
  while (!tail && std::chrono::steady_clock::now() < until) {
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
}
