#include <catch2/catch.hpp>

#include <cstdlib>
#include <string>
#include <vector>

#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/scenario.hpp"
#include "flatsight/stripe/evaluation.hpp"
#include "flatsight/stripe/extractor.hpp"

using namespace flatsight;
using namespace flatsight::stripe;

namespace {

std::string scenario_path(const std::string& name) {
  const char* src = std::getenv("FLATSIGHT_SOURCE_DIR");
  return std::string(src ? src : ".") + "/deploy/scenarios/" + name + ".yaml";
}

// The method on a few frames of a shipped scenario, with the roll path characterised (as on site)
// on a frame of the same installation without strip and without adverse conditions.
AccuracyStats run_scenario(const std::string& name, int frames, bool check_edges = false) {
  const sim::ScenarioLoad ld = sim::load_scenario_file(scenario_path(name));
  REQUIRE(ld.ok());
  sim::StripEmulator em(ld.scenario, ld.scenario.seed);
  sim::Scenario empty = ld.scenario;
  empty.adverse = sim::AdverseSettings{};
  empty.strip.head_gap_m = 1000.0;
  sim::StripEmulator no_strip(empty, 1);
  ExtractionParams p;
  p.white_level = em.max_value();
  const RollPathFit fit = fit_roll_path({no_strip.render_at(0.0).image}, p);
  REQUIRE(fit.ok);
  p.roll_path = fit.roll_path;
  StripeExtractor ex(p);
  ExtractionResult r;
  AccuracyStats acc;
  int done = 0;
  for (double t = 1.3; done < frames && t < 100.0; t += 0.77) {
    if (!em.strip_present_at(t)) continue;
    const sim::EmulatedFrame f = em.render_at(t);
    ex.extract(f.image, r);
    REQUIRE(r.status == ExtractionStatus::kOk);
    std::vector<bool> vis(f.truth.row.size());
    for (std::size_t c = 0; c < vis.size(); ++c) vis[c] = f.truth.visible(static_cast<int>(c));
    acc.add(rows_of(r), f.truth.row, vis);
    if (check_edges) {
      // The strip edges found agree with the truth (the stripe crosses each edge at a known
      // column). Not checked on the wavy-edge scenarios: there the strip edge dips to the
      // roll-path level and the local search cannot tell them apart (see docs/extraction.md).
      INFO(name << " t=" << t << " roll limits " << r.roll_left_end << " " << r.roll_right_begin);
      CHECK(r.surface_first_column == Approx(f.truth.edge_left_col).margin(2.0));
      CHECK(r.surface_last_column == Approx(f.truth.edge_right_col).margin(2.0));
    }
    ++done;
  }
  return acc;
}

}  // namespace

TEST_CASE("on clean emulator frames the stripe is within 0.05 px RMS of the truth", "[stripe][emulator]") {
  const AccuracyStats a = run_scenario("clean", 3, true);
  INFO("rms " << a.rms_px() << " px, over 1 px " << a.over_1px_percent() << " %");
  CHECK(a.rms_px() <= 0.05);             // extraction accuracy goal
  CHECK(a.over_1px_percent() <= 0.2);    // extraction accuracy goal
  CHECK(a.false_points == 0);            // extraction accuracy goal: no stripe reported where there is none
  CHECK(a.missing_percent() <= 0.5);
}

TEST_CASE("each adverse condition alone keeps the stripe within 0.1 px RMS", "[stripe][emulator]") {
  for (const char* name : {"adverse_ambient", "adverse_noise", "adverse_saturation", "adverse_specular",
                           "adverse_spots", "adverse_haze", "adverse_laser_degradation", "adverse_motion_blur"}) {
    const AccuracyStats a = run_scenario(name, 2);
    INFO(name << ": rms " << a.rms_px() << " px, over 1 px " << a.over_1px_percent() << " %, false "
              << a.false_points);
    CHECK(a.rms_px() <= 0.1);
    CHECK(a.over_1px_percent() <= 0.2);
    CHECK(a.false_points == 0);
  }
}

TEST_CASE("with all adverse conditions together the stripe is within 0.1 px RMS and no false point is reported", "[stripe][emulator]") {
  const AccuracyStats a = run_scenario("adverse_all", 3);
  INFO("rms " << a.rms_px() << " px, over 1 px " << a.over_1px_percent() << " %");
  CHECK(a.false_points == 0);
  CHECK(a.over_1px_percent() <= 0.2);  // extraction accuracy goal
  CHECK(a.rms_px() <= 0.1);            // extraction accuracy goal (the benchmark's 24 frames: about 0.08 px)
}
