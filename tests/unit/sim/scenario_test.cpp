#include "flatsight/sim/scenario.hpp"

#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>

using namespace flatsight::sim;

namespace {
bool any_contains(const std::vector<std::string>& lines, const std::string& a, const std::string& b) {
  for (const auto& l : lines) {
    if (l.find(a) != std::string::npos && l.find(b) != std::string::npos) return true;
  }
  return false;
}
}  // namespace

TEST_CASE("an empty scenario takes every default", "[sim][scenario]") {
  const ScenarioLoad load = load_scenario_string("", "empty.yaml");
  REQUIRE(load.ok());
  CHECK(load.scenario.strip.width_mm == StripSettings{}.width_mm);
  CHECK(load.scenario.camera.bit_depth == 8);
  CHECK(load.scenario.defects.empty());
}

TEST_CASE("a scenario written back with every default reads back identically", "[sim][scenario]") {
  const std::string text = R"(
name: roundtrip
strip: {width_mm: 1234.5, fibres: 150}
camera: {bit_depth: 12}
defects:
  - {type: wavy_edge, side: left, iunits: 33.3, wavelength_mm: 777}
  - {type: herringbone, iunits: 0.1, chevron_angle_deg: 12.5}
adverse:
  noise: {enabled: true, read: 0.0123}
)";
  const ScenarioLoad a = load_scenario_string(text, "a.yaml");
  REQUIRE(a.ok());
  const std::string written = scenario_to_yaml(a.scenario);
  // Every key is written, including those the input left out.
  CHECK(written.find("roughness_length_mm") != std::string::npos);
  CHECK(written.find("motion_blur") != std::string::npos);
  const ScenarioLoad b = load_scenario_string(written, "b.yaml");
  REQUIRE(b.ok());
  CHECK(scenario_to_yaml(b.scenario) == written);
  REQUIRE(b.scenario.defects.size() == 2);
  CHECK(b.scenario.defects[0].side == Side::kLeft);
  CHECK(b.scenario.defects[1].chevron_angle_deg == 12.5);
  CHECK(b.scenario.strip.width_mm == 1234.5);
  CHECK(b.scenario.adverse.noise.read == 0.0123);
  CHECK(b.scenario.camera.bit_depth == 12);
}

TEST_CASE("a value out of range names the key and the expected range", "[sim][scenario]") {
  const ScenarioLoad load = load_scenario_string("strip:\n  width_mm: 2500\n", "bad.yaml");
  REQUIRE_FALSE(load.ok());
  CHECK(any_contains(load.errors, "bad.yaml: key 'strip.width_mm'", "expected a number in (0, 1800]"));
  CHECK(any_contains(load.errors, "strip.width_mm", "'2500'"));
}

TEST_CASE("a misspelt key names the key and the keys expected there", "[sim][scenario]") {
  const ScenarioLoad load = load_scenario_string("strip:\n  widht_mm: 1000\n", "typo.yaml");
  REQUIRE_FALSE(load.ok());
  CHECK(any_contains(load.errors, "key 'strip.widht_mm': not a known key", "width_mm"));
}

TEST_CASE("a bad defect names the list item and the allowed words", "[sim][scenario]") {
  const ScenarioLoad load =
      load_scenario_string("defects:\n  - {type: centre_buckle}\n  - {type: wavy}\n", "d.yaml");
  REQUIRE_FALSE(load.ok());
  CHECK(any_contains(load.errors, "key 'defects[1].type'", "one of flat, tilt, wavy_edge"));
}

TEST_CASE("a speed above 200 m/min and a wrong type are rejected", "[sim][scenario]") {
  CHECK_FALSE(load_scenario_string("speed: {max_mps: 3.5}\n", "s.yaml").ok());
  CHECK(load_scenario_string("speed: {max_mps: 3.3333}\n", "s.yaml").ok());
  const ScenarioLoad load = load_scenario_string("adverse: {noise: {enabled: maybe}}\n", "t.yaml");
  REQUIRE_FALSE(load.ok());
  CHECK(any_contains(load.errors, "adverse.noise.enabled", "true or false"));
}

TEST_CASE("cross-checks reject a strip wider than the roll path allows", "[sim][scenario]") {
  const ScenarioLoad load = load_scenario_string(
      "strip: {width_mm: 1800, lateral_drift_mm: 200}\ninstallation: {roll_path_width_mm: 1900}\n",
      "x.yaml");
  REQUIRE_FALSE(load.ok());
  CHECK(any_contains(load.errors, "strip.width_mm", "inside the roll path"));
}

TEST_CASE("every shipped scenario loads without errors", "[sim][scenario]") {
  const char* src = std::getenv("FLATSIGHT_SOURCE_DIR");
  REQUIRE(src != nullptr);
  int count = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(
           std::filesystem::path(src) / "deploy" / "scenarios")) {
    if (entry.path().extension() != ".yaml") continue;
    const ScenarioLoad load = load_scenario_file(entry.path().string());
    INFO(entry.path().string() << ": " << (load.errors.empty() ? "" : load.errors.front()));
    CHECK(load.ok());
    ++count;
  }
  // clean, 9 adverse, 8 defects, head_tail and the 40 protocol experiments.
  CHECK(count >= 59);
}
