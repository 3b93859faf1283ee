// The extraction against stray light shaped like the stripe (the emulator's adverse.stray), on the
// held-out part of the evaluation split (libs/sim evaluation_split.cpp), and the real photo's span.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/evaluation_split.hpp"
#include "flatsight/sim/scenario.hpp"
#include "flatsight/stripe/evaluation.hpp"
#include "flatsight/stripe/extractor.hpp"
#include "real_photo_span.hpp"

using namespace flatsight;
using namespace flatsight::stripe;

namespace {

std::string scenario_path(const std::string& name) {
  const char* src = std::getenv("FLATSIGHT_SOURCE_DIR");
  return std::string(src ? src : ".") + "/deploy/scenarios/" + name + ".yaml";
}

// The method's parameters with the roll path characterised on a frame of the same installation
// without strip and adverse conditions.
ExtractionParams characterised_params(const sim::Scenario& scenario) {
  sim::Scenario empty = scenario;
  empty.adverse = sim::AdverseSettings{};
  empty.strip.head_gap_m = 1000.0;
  sim::StripEmulator no_strip(empty, 1);
  ExtractionParams p;
  p.white_level = 255;
  const RollPathFit fit = fit_roll_path({no_strip.render_at(0.0).image}, p);
  REQUIRE(fit.ok);
  p.roll_path = fit.roll_path;
  return p;
}

// The method on `frames` frames at each of the first `seeds` seeds of the list, the roll path
// characterised on a frame of the same installation without strip and adverse conditions.
AccuracyStats run(const std::string& name, const std::vector<std::uint64_t>& seed_list, int seeds, int frames) {
  const sim::ScenarioLoad ld = sim::load_scenario_file(scenario_path(name));
  REQUIRE(ld.ok());
  StripeExtractor ex(characterised_params(ld.scenario));
  ExtractionResult r;
  AccuracyStats acc;
  const sim::EvaluationSplit& split = sim::stray_evaluation_split();
  for (int s = 0; s < seeds && s < static_cast<int>(seed_list.size()); ++s) {
    sim::StripEmulator em(ld.scenario, seed_list[s]);
    int k = 0;
    for (double t = split.first_time_s; k < frames && t < 100.0; t += split.time_step_s) {
      if (!em.strip_present_at(t)) continue;
      const sim::EmulatedFrame f = em.render_at(t);
      ex.extract(f.image, r);
      std::vector<bool> vis(f.truth.row.size());
      for (std::size_t c = 0; c < vis.size(); ++c) vis[c] = f.truth.visible(static_cast<int>(c));
      acc.add(r, f.truth.row, vis);
      ++k;
    }
  }
  return acc;
}

// The method on the frames of `seed` whose indices (in the order of run()) are in `pick`.
AccuracyStats run_frames(const std::string& name, std::uint64_t seed, const std::vector<int>& pick) {
  const sim::ScenarioLoad ld = sim::load_scenario_file(scenario_path(name));
  REQUIRE(ld.ok());
  StripeExtractor ex(characterised_params(ld.scenario));
  ExtractionResult r;
  AccuracyStats acc;
  const sim::EvaluationSplit& split = sim::stray_evaluation_split();
  sim::StripEmulator em(ld.scenario, seed);
  int k = 0;
  for (double t = split.first_time_s; t < 600.0; t += split.time_step_s) {
    if (!em.strip_present_at(t)) continue;
    if (std::find(pick.begin(), pick.end(), k++) == pick.end()) continue;
    const sim::EmulatedFrame f = em.render_at(t);
    ex.extract(f.image, r);
    std::vector<bool> vis(f.truth.row.size());
    for (std::size_t c = 0; c < vis.size(); ++c) vis[c] = f.truth.visible(static_cast<int>(c));
    acc.add(r, f.truth.row, vis);
    if (acc.frames == static_cast<long long>(pick.size())) break;
  }
  REQUIRE(acc.frames == static_cast<long long>(pick.size()));
  return acc;
}

std::string realdata(const char* name) {
  const char* dir = std::getenv("FLATSIGHT_REALDATA_DIR");
  if (!dir) return {};
  const std::filesystem::path p = std::filesystem::path(dir) / "ros2_surface_scanner" / name;
  return std::filesystem::exists(p) ? p.string() : std::string{};
}

}  // namespace

TEST_CASE("thin stray segments as bright as a saturated stripe are not followed", "[stripe][stray]") {
  const auto& split = sim::stray_evaluation_split();
  const AccuracyStats a = run("stray_lines", split.heldout_seeds, 3, 2);
  INFO("found " << a.found_fraction() << ", over 1 px " << a.over_1px_percent() << " %, false " << a.false_points);
  CHECK(a.false_points == 0);
  CHECK(a.over_1px_percent() <= 0.2);  // extraction accuracy goal
  CHECK(a.found_fraction() >= 0.98);   // extraction accuracy goal
}

TEST_CASE("blobs touching the stripe do not pull it off by a pixel", "[stripe][stray]") {
  const auto& split = sim::stray_evaluation_split();
  const AccuracyStats a = run("stray_blobs", split.heldout_seeds, 3, 2);
  INFO("found " << a.found_fraction() << ", rms " << a.rms_px() << " px, over 1 px " << a.over_1px_percent()
                << " %, false " << a.false_points);
  CHECK(a.over_1px_percent() <= 0.2);  // extraction accuracy goal (the extraction before wide_peak_ratio: 0.37 %)
  CHECK(a.found_fraction() >= 0.98);   // extraction accuracy goal
  CHECK(a.false_points == 0);
}

TEST_CASE("every stray kind with laser gaps and a saturated stripe: followed across the gaps", "[stripe][stray]") {
  const auto& split = sim::stray_evaluation_split();
  const AccuracyStats a = run("stray_combined", split.heldout_seeds, 3, 2);
  INFO("found " << a.found_fraction() << ", rms " << a.rms_px() << " px, over 1 px " << a.over_1px_percent()
                << " %, bridged > 2 px " << a.bridged_over_2px << " of " << a.bridged << ", false "
                << a.false_points);
  CHECK(a.found_fraction() >= 0.90);  // goal 0.98 (not met, docs/extraction.md); 4a461e5 on the held-out set: 0.80
  CHECK(a.false_points == 0);         // extraction accuracy goal
  CHECK(a.bridged_over_2px_percent() <= 1.0);  // extraction accuracy goal
}

TEST_CASE("a stray line that is the only peak over a weak stretch is not linked into the stripe", "[stripe][stray]") {
  // Frames of the tuning seeds of stray_combined with such a line (frame indices as in
  // bench_stripe_stray --set tuning --frames 120): seed 1 frame 32 (4 px below the stripe across
  // a laser gap, in four pieces), 42 (4 px above, at the stripe's right end), 81 (3 px above,
  // between two pieces 195 columns apart); seed 5 frames 7, 14 and 17 (17, 3-4 and 8.5 px above
  // weak stretches). The extraction before drop_stray_pieces() had 221 and 192 false points in
  // them; now the line is dropped and the stripe on both sides bridged under it (or left a gap).
  const auto& split = sim::stray_evaluation_split();
  REQUIRE(split.tuning_seeds.size() >= 5);
  const AccuracyStats a = run_frames("stray_combined", split.tuning_seeds[0], {32, 42, 81});
  const AccuracyStats b = run_frames("stray_combined", split.tuning_seeds[4], {7, 14, 17});
  INFO("seed 1: false " << a.false_points << ", bridged > 2 px " << a.bridged_over_2px << " of " << a.bridged
                        << "; seed 5: false " << b.false_points << ", bridged > 2 px " << b.bridged_over_2px
                        << " of " << b.bridged);
  CHECK(a.false_points == 0);
  CHECK(b.false_points == 0);
  CHECK(a.bridged_over_2px_percent() <= 1.0);  // extraction accuracy goal
  CHECK(b.bridged_over_2px_percent() <= 1.0);
}

TEST_CASE("held-out stray light (slanted, dashed segments; every kind at once): wrong links stay rare", "[stripe][stray]") {
  const auto& split = sim::stray_evaluation_split();
  for (const auto& name : split.heldout_families) {
    const AccuracyStats a = run(name, split.heldout_seeds, 2, 2);
    INFO(name << ": found " << a.found_fraction() << ", rms " << a.rms_px() << " px, over 1 px "
              << a.over_1px_percent() << " %, bridged > 2 px " << a.bridged_over_2px << " of " << a.bridged
              << ", false " << a.false_points << " of " << a.compared);
    CHECK(a.over_1px_percent() <= 1.0);
    CHECK(a.bridged_over_2px_percent() <= 1.0);  // extraction accuracy goal
    CHECK(a.false_points <= a.compared / 200);  // at most 0.5 % (goal: none; see docs/extraction.md)
    CHECK(a.rms_px() <= 0.2);
  }
}

TEST_CASE("the real photo: the board's span followed, nothing on the photo without laser", "[stripe][stray][realdata]") {
  const std::string laser = realdata("filtered_charuco_board_laser.png");
  const std::string none = realdata("filtered_charuco_board.png");
  if (laser.empty() || none.empty()) {
    WARN("FLATSIGHT_REALDATA_DIR/ros2_surface_scanner absent: real-photo span test skipped");
    return;
  }
  ExtractionParams p;
  p.peak_half_window_px = 4;  // this camera's stripe is about 6 px wide
  const ExtractionResult r = extract_stripe(cv::imread(laser, cv::IMREAD_GRAYSCALE), p);
  const RealSpan s = real_photo_span(r);
  INFO("followed " << s.followed << " of " << s.span_columns << ", off the arms " << s.off_arm);
  CHECK(s.span_columns == 1170);
  CHECK(s.fraction() >= 0.89);  // 0.897 measured; the goal of 0.92 is not reached (docs/extraction.md)
  CHECK(s.off_arm <= 30);
  for (const int hw : {3, 4}) {
    ExtractionParams q;
    q.peak_half_window_px = hw;
    const ExtractionResult rn = extract_stripe(cv::imread(none, cv::IMREAD_GRAYSCALE), q);
    int points = 0;
    for (const auto& pt : rn.points) points += pt.state != PointState::kNone ? 1 : 0;
    CHECK(points == 0);
  }
}
