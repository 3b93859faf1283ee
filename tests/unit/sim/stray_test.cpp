// The emulator's stray light shaped like the stripe (adverse.stray).
#include <catch2/catch.hpp>

#include <cmath>

#include <opencv2/core.hpp>

#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/evaluation_split.hpp"
#include "flatsight/sim/scenario.hpp"

using namespace flatsight::sim;

namespace {

Scenario base() {
  Scenario s;
  s.strip.head_gap_m = -10.0;
  return s;
}

// Rows of column c brighter than `level` and farther than `away` px from the true stripe row.
int bright_rows_off_stripe(const EmulatedFrame& f, int c, int level, double away) {
  int n = 0;
  for (int r = 0; r < f.image.rows; ++r)
    if (f.image.at<std::uint8_t>(r, c) > level && std::abs(r - f.truth.row[c]) > away) ++n;
  return n;
}

}  // namespace

TEST_CASE("stray light only adds light, away from the stripe, and leaves the truth alone", "[sim][stray]") {
  Scenario off = base();
  Scenario on = off;
  on.adverse.stray.enabled = true;
  on.adverse.stray.lines_per_frame = 6;
  on.adverse.stray.specular_per_frame = 1;
  on.adverse.stray.blobs_per_frame = 3;
  const StripEmulator a(off, 7), b(on, 7);
  int differing_frames = 0;
  for (double t = 1.0; t < 4.0; t += 0.5) {
    const EmulatedFrame fa = a.render_at(t), fb = b.render_at(t);
    CHECK(fa.truth.row == fb.truth.row);
    cv::Mat diff;
    cv::subtract(fa.image, fb.image, diff);  // saturating: > 0 only where stray light removed some
    CHECK(cv::countNonZero(diff) == 0);
    if (cv::countNonZero(fa.image != fb.image) > 0) ++differing_frames;
  }
  CHECK(differing_frames >= 5);
}

TEST_CASE("stray segments lie beside the stripe at its brightness, on either side", "[sim][stray]") {
  Scenario s = base();
  s.adverse.stray.enabled = true;
  s.adverse.stray.lines_per_frame = 8;
  s.adverse.stray.line_offset_min_px = 6;
  s.adverse.stray.line_offset_max_px = 20;
  const StripEmulator em(s, 3);
  int above = 0, below = 0, columns = 0;
  for (double t = 1.0; t < 6.0; t += 0.5) {
    const EmulatedFrame f = em.render_at(t);
    for (int c = 0; c < f.image.cols; c += 7) {
      if (!f.truth.on_strip[c]) continue;
      const int level = 150;  // the stripe's peak here is about 0.7 of full scale (178)
      if (bright_rows_off_stripe(f, c, level, 4.0) == 0) continue;
      ++columns;
      for (int r = 0; r < f.image.rows; ++r) {
        if (f.image.at<std::uint8_t>(r, c) <= level) continue;
        const double d = r - f.truth.row[c];
        if (d < -4.0) ++above;
        if (d > 4.0) ++below;
        CHECK(std::abs(d) <= 21.5);  // within the offset range (+ the profile)
      }
    }
  }
  CHECK(columns > 50);
  CHECK(above > 0);
  CHECK(below > 0);
}

TEST_CASE("stray-light offsets given as an empty range are refused, naming the key", "[sim][stray]") {
  const ScenarioLoad ld = load_scenario_string(
      "adverse: {stray: {enabled: true, line_offset_min_px: 30, line_offset_max_px: 10}}\n", "s.yaml");
  REQUIRE_FALSE(ld.ok());
  CHECK(ld.errors.front().find("adverse.stray.line_offset_min_px") != std::string::npos);
  const ScenarioLoad bad = load_scenario_string("adverse: {stray: {line_sigma_px: 0}}\n", "s.yaml");
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.errors.front().find("adverse.stray.line_sigma_px") != std::string::npos);
}

TEST_CASE("the evaluation split keeps held-out seeds and families apart from tuning", "[sim][stray]") {
  const EvaluationSplit& s = stray_evaluation_split();
  REQUIRE_FALSE(s.heldout_families.empty());
  for (const auto& h : s.heldout_families)
    for (const auto& t : s.tuning_families) CHECK(h != t);
  for (const auto h : s.heldout_seeds)
    for (const auto t : s.tuning_seeds) CHECK(h != t);
  const char* src = std::getenv("FLATSIGHT_SOURCE_DIR");
  for (const auto* list : {&s.tuning_families, &s.heldout_families, &s.reference_families})
    for (const auto& name : *list) {
      const ScenarioLoad ld = load_scenario_file(std::string(src ? src : ".") + "/deploy/scenarios/" + name + ".yaml");
      INFO(name << ": " << (ld.ok() ? "" : ld.errors.front()));
      CHECK(ld.ok());
    }
}
