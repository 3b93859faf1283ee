#pragma once
// The site set-up of a live chain in the system tests, as deploy/demo does it: the emulator's
// calibration, the roll-path stripe characterised off line, and the three services' configurations
// for an emulated strip.

#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "process.hpp"

namespace flatsight::testing {

struct ChainFiles {
  std::string dir;
  std::string scenario;
  std::string extraction_config;
  std::string integration_config;
  std::string acquisition_config;
};

inline std::string source_dir() {
  const char* s = std::getenv("FLATSIGHT_SOURCE_DIR");
  return s != nullptr ? s : ".";
}

/// Writes everything into a new directory `prefix`-XXXXXX. `integration_extra` is appended to the
/// integration's configuration (YAML lines).
inline ChainFiles prepare_chain(const std::string& prefix, const std::string& integration_extra = "") {
  ChainFiles f;
  f.dir = temp_dir(prefix);
  f.scenario = source_dir() + "/deploy/scenarios/head_tail.yaml";
  Process simulate({bin("flatsight"), "simulate", "--scenario", f.scenario, "--frames", "1", "--out", f.dir + "/sim"});
  REQUIRE(simulate.wait(120) == 0);
  Process roll({bin("flatsight"), "chain", "--scenario", f.scenario, "--frames", "1", "--out", f.dir + "/roll"});
  REQUIRE(roll.wait(120) == 0);
  REQUIRE(std::filesystem::exists(f.dir + "/roll/stripe.yaml"));
  f.extraction_config = f.dir + "/extraction.yaml";
  f.integration_config = f.dir + "/integration.yaml";
  f.acquisition_config = f.dir + "/acquisition.yaml";
  std::ofstream(f.extraction_config) << "calibration: " << f.dir << "/sim/calibration.yaml\n"
                                     << "stripe_params: " << f.dir << "/roll/stripe.yaml\n";
  std::ofstream(f.integration_config) << "interval_m: 1.0\nout_dir: " << f.dir << "/strips\n"
                                      << "calibration: " << f.dir << "/sim/calibration.yaml\n"
                                      << integration_extra;
  std::ofstream(f.acquisition_config) << "emulator:\n  scenario: " << f.scenario << "\n  seed: 2\n"
                                      << "camera:\n  source: emulator\n  frames_per_m: 20\n"
                                      << "  max_rate_hz: 100\nspeed:\n  source: emulator\n";
  return f;
}

}  // namespace flatsight::testing
