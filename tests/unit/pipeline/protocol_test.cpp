// A small version of the reference paper's quantitative protocol, on the full chain (emulator
// images -> extraction -> calibration table -> integration through libs/pipeline, the code the
// services run), and the defect class of the emulator's defect scenarios. The full protocol (30
// runs per experiment) is bench/accuracy; its figures are in docs/accuracy.md.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "flatsight/common/latency_stats.hpp"
#include "flatsight/geometry/laser_lut.hpp"
#include "flatsight/pipeline/emulated_run.hpp"
#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/scenario.hpp"

using namespace flatsight;

namespace {

std::string scenario_path(const std::string& name) {
  const char* src = std::getenv("FLATSIGHT_SOURCE_DIR");
  return std::string(src ? src : ".") + "/deploy/scenarios/" + name + ".yaml";
}

sim::Scenario load(const std::string& name) {
  const sim::ScenarioLoad ld = sim::load_scenario_file(scenario_path(name));
  INFO(name << ": " << (ld.errors.empty() ? "" : ld.errors.front()));
  REQUIRE(ld.ok());
  return ld.scenario;
}

// One run of a scenario on a 5 m strip (two 2 m intervals) whose head is just before the laser
// line, as bench_accuracy runs it.
pipeline::EmulatedRunResult run(sim::Scenario s, std::uint64_t seed, const geometry::LaserPlaneLut& lut) {
  s.strip.length_m = 5.0;
  s.strip.head_gap_m = 0.1;
  pipeline::EmulatedRunParams params;
  params.lut = &lut;
  auto r = pipeline::run_emulated(s, seed, params);
  INFO(s.name << ": " << r.message);
  REQUIRE(r.ok);
  return r;
}

double p90_abs(std::vector<double> v) {
  for (auto& x : v) x = std::fabs(x);
  return common::percentile(std::move(v), 90.0);
}

}  // namespace

TEST_CASE("the quantitative protocol, one run per experiment, meets its documented figures", "[pipeline][accuracy]") {
  // Every experiment of deploy/scenarios/protocol/ (4 ranges x 10), one run each with the seed of
  // the full protocol's first run. The bounds are the figures docs/accuracy.md claims for the
  // full protocol: half the paper's 90 % dispersion in 0-10, 50-100 and 100-500, the paper's own
  // in 10-50 (half of it, +-0.45, is not met there yet); and the largest error of the lower
  // three ranges below 5 I-units (100-500: below the paper's 10 is not met yet: not asserted).
  struct Range {
    const char* name;
    double dispersion_bound;
    double max_bound;
  };
  const Range ranges[] = {{"0_10", 0.35, 5.0}, {"10_50", 0.9, 5.0}, {"50_100", 1.2, 5.0}, {"100_500", 3.6, 1e9}};
  const sim::StripEmulator first(load("protocol/range_0_10_exp01"), 1);
  const auto lut = geometry::LaserPlaneLut::build(first.camera());
  for (const Range& range : ranges) {
    std::vector<double> errors;
    int usable = 0, profiles = 0;
    for (int e = 1; e <= 10; ++e) {
      char name[64];
      std::snprintf(name, sizeof name, "protocol/range_%s_exp%02d", range.name, e);
      const sim::Scenario s = load(name);
      const auto r = run(s, s.seed * 1000, lut);
      for (const auto& p : r.profiles) {
        ++profiles;
        usable += p.quality.usable ? 1 : 0;
      }
      for (const auto& fe : r.errors) errors.push_back(fe.error_iu);
    }
    double max_abs = 0.0;
    for (double v : errors) max_abs = std::max(max_abs, std::fabs(v));
    const double d90 = p90_abs(errors);
    INFO("range " << range.name << ": " << usable << " of " << profiles << " profiles usable, "
                  << errors.size() << " fibres, 90 % within +-" << d90 << " I-units, max " << max_abs);
    CHECK(usable == profiles);
    CHECK(errors.size() >= 20u * 190u);  // 2 profiles x 10 experiments, nearly every fibre
    CHECK(d90 <= range.dispersion_bound);
    CHECK(max_abs <= range.max_bound);
    WARN("range " << range.name << ": 90 % within +-" << d90 << " I-units, max " << max_abs);
  }
}

TEST_CASE("the emulator's defect scenarios get their defect class", "[pipeline][accuracy]") {
  // The seven single-defect scenarios and defect_mix (centre buckle + wavy edges + tilt: two or
  // more kinds, herringbone/mixed). Every profile must be right: the full 30-run figures
  // (docs/accuracy.md) have no miss on these scenarios.
  const char* names[] = {"defect_flat",          "defect_tilt",           "defect_wavy_edge_left",
                         "defect_wavy_edges",    "defect_centre_buckle",  "defect_quarter_buckle",
                         "defect_herringbone",   "defect_mix"};
  const sim::StripEmulator first(load("defect_flat"), 1);
  const auto lut = geometry::LaserPlaneLut::build(first.camera());
  for (const char* name : names) {
    const sim::Scenario s = load(name);
    const flatness::DefectClass expected = pipeline::scenario_defect_class(s);
    const auto r = run(s, 7, lut);
    REQUIRE(r.profiles.size() == 2);
    for (const auto& p : r.profiles) {
      INFO(name << " interval " << p.interval << ": expected " << flatness::to_string(expected)
                << ", got " << flatness::to_string(p.defect));
      CHECK(p.quality.usable);
      CHECK(p.defect == expected);
    }
  }
}

TEST_CASE("after a strip's tail under a degraded laser, the broken roll-path stripe is no strip",
          "[pipeline][accuracy]") {
  // Laser gaps break the roll path's stripe after the tail; the part between the gaps was taken
  // for product at roll level, and the 5 m strip never ended (74 profiles in 3000 frames).
  const sim::Scenario s = load("adverse_laser_degradation");
  const sim::StripEmulator first(s, s.seed);
  const auto lut = geometry::LaserPlaneLut::build(first.camera());
  for (std::uint64_t seed : {1000U, 1001U, 1002U}) {
    sim::Scenario c = s;
    c.strip.length_m = 5.0;
    c.strip.head_gap_m = 0.1;
    pipeline::EmulatedRunParams params;
    params.lut = &lut;
    params.max_frames = 600;  // 30 m: the strip (5 m) must have ended long before
    const auto r = pipeline::run_emulated(c, seed, params);
    INFO("seed " << seed << ": " << r.message);
    REQUIRE(r.ok);
    CHECK(r.frames < 200);
    CHECK(r.profiles.size() == 2);
    int tails = 0;
    for (const auto& e : r.events) tails += e.kind == pipeline::StripEventData::Kind::kTailOut ? 1 : 0;
    CHECK(tails == 1);
  }
}
