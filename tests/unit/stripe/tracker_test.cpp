#include <catch2/catch.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "flatsight/stripe/extractor.hpp"
#include "flatsight/stripe/tracker.hpp"
#include "synthetic_stripe.hpp"

using namespace flatsight::stripe;
using namespace flatsight::stripe::testing;

TEST_CASE("lateral drift of the strip is tracked across frames", "[stripe][tracker]") {
  const int w = 1280, h = 1024;
  const RollPath rp{1.0e-5, -0.0128, 820.0};
  ExtractionParams p;
  p.roll_path = rp;
  StripeExtractor ex(p);
  EdgeTracker tracker(EdgeTrackerParams{1.0, 40.0, 3, 10});  // no smoothing: follow exactly
  ExtractionResult r;
  for (int k = 0; k < 12; ++k) {
    const int left = 300 + 7 * k, right = 960 + 7 * k;  // the strip drifts 7 px per frame
    cv::Mat f = blank(w, h, 12.0);
    add_stripe(f, make_stripe(w, [&](int c) {
      if (c < left - 3 || c > right + 3) return rp.row_at(c);
      if (c < left || c > right) return kNoStripe;
      return rp.row_at(c) - 50.0;
    }, 170.0));
    add_noise(f, 2.0, 100 + k);
    ex.extract(to_image(f), r);
    REQUIRE(r.status == ExtractionStatus::kOk);
    const TrackedEdges& e = tracker.update(r);
    REQUIRE(e.valid);
    CHECK(e.left == Approx(left).margin(1.0));
    CHECK(e.right == Approx(right).margin(1.0));
    CHECK(e.lateral_shift == Approx(7.0 * k).margin(1.0));
  }
  // The fibres moved with the strip.
  const std::vector<double> x = tracker.fibre_positions(200);
  REQUIRE(x.size() == 200);
  CHECK(x.front() == Approx(377.0 + 0.5 * 660.0 / 200).margin(1.0));
}

TEST_CASE("the edge tracker ignores a one-frame outlier and follows a persistent move", "[stripe][tracker]") {
  EdgeTracker t(EdgeTrackerParams{0.5, 20.0, 3, 2});
  t.update(100, 900, true);
  t.update(100, 900, true);
  const TrackedEdges& e = t.update(400, 900, true);  // the left stripe end was lost in this frame
  CHECK(e.edges_used == 1);                          // only the right edge was used
  CHECK(e.left == Approx(100.0));
  CHECK(e.width == Approx(800.0));
  // Both ends jump together by more than max_step: a one-frame outlier.
  const TrackedEdges& j = t.update(300, 1100, true);
  CHECK_FALSE(j.measured);
  CHECK(j.left == Approx(100.0));
  t.update(100, 900, true);
  for (int k = 0; k < 3; ++k) t.update(150, 950, true);  // the strip really moved by 50
  CHECK(t.edges().left == Approx(150.0).margin(1e-9));
  CHECK(t.edges().lateral_shift == Approx(50.0).margin(1e-9));
  // Missing frames beyond the limit lose the track.
  for (int k = 0; k < 3; ++k) t.update(0, 0, false);
  CHECK_FALSE(t.edges().valid);
  CHECK(t.fibre_positions(10).empty());
  std::string why;
  CHECK_FALSE(EdgeTrackerParams{0.0, 1.0, 1, 1}.validate(&why));
  CHECK(why.find("smoothing") != std::string::npos);
}

TEST_CASE("a frame that lost a stripe end keeps the strip's width and the good edge", "[stripe][tracker]") {
  // In a wave trough the strip edge lies at roll level and the stripe end is found inside the
  // strip; a laser gap at the edge does the same. Units: mm.
  EdgeTracker t(EdgeTrackerParams{0.5, 40.0, 3, 10, 10.0});
  for (int k = 0; k < 30; ++k) t.update(-750.0, 750.0, true);
  // Every other frame loses 30 to 90 mm of the right end, and the strip drifts 0.5 mm per frame.
  double drift = 0.0;
  for (int k = 0; k < 60; ++k) {
    drift += 0.5;
    const double lost = k % 2 == 0 ? 30.0 + k : 0.0;
    const TrackedEdges& e = t.update(-750.0 + drift, 750.0 + drift - lost, true);
    REQUIRE(e.measured);
    CHECK(e.edges_used == (lost > 0.0 ? 1 : 2));
    // Smoothing 0.5 lags a 0.5 mm/frame drift by 0.5 mm.
    CHECK(e.left == Approx(-750.0 + drift).margin(1.0));
    CHECK(e.right == Approx(750.0 + drift).margin(1.0));
    CHECK(e.width == Approx(1500.0).margin(0.5));
  }
  // A stray point beyond the right edge: the left edge is used.
  const TrackedEdges& e = t.update(-750.0 + drift, 800.0 + drift, true);
  CHECK(e.edges_used == 1);
  CHECK(e.right == Approx(750.0 + drift).margin(1.0));
  std::string why;
  CHECK_FALSE(EdgeTrackerParams{0.5, 40.0, 3, 10, 0.0}.validate(&why));
  CHECK(why.find("width_tolerance") != std::string::npos);
}

TEST_CASE("a strip seen growing at its head is tracked at its full width at once", "[stripe][tracker]") {
  // Under an oblique laser the crests at the head are lit only once they are past the line: the
  // first frames of a strip see 800, 1100, 1400 mm of its 1500 mm. Units: mm.
  EdgeTracker t(EdgeTrackerParams{0.5, 40.0, 3, 10, 10.0});
  t.update(-400.0, 400.0, true);
  t.update(-550.0, 550.0, true);
  t.update(-700.0, 700.0, true);
  t.update(-750.0, 750.0, true);
  const TrackedEdges& e = t.update(-750.0, 750.0, true);
  REQUIRE(e.valid);
  // Two frames in a row containing the track and wider than it: the track started again from the
  // second, with no smoothing lag behind the appearing edges.
  CHECK(e.left == -750.0);
  CHECK(e.right == 750.0);
  CHECK(e.lateral_shift == 0.0);
  for (int k = 0; k < 60; ++k) t.update(-750.0, 750.0, true);
  // Once the track is older than width_frames (41), a wider frame is a stray point beyond one
  // edge, not a strip still appearing: the track keeps its width.
  const TrackedEdges& late = t.update(-750.0, 800.0, true);
  CHECK(late.edges_used == 1);
  CHECK(late.width == Approx(1500.0).margin(0.5));
}

TEST_CASE("one stray point beyond an edge of a young track does not restart it", "[stripe][tracker]") {
  EdgeTracker t(EdgeTrackerParams{0.5, 40.0, 3, 10, 10.0});
  for (int k = 0; k < 5; ++k) t.update(-750.0, 750.0, true);
  // A reflection 60 mm beyond the right edge in one frame of the young track.
  const TrackedEdges& e = t.update(-750.0, 810.0, true);
  CHECK(e.edges_used == 1);
  CHECK(e.right == Approx(750.0).margin(0.5));
  const TrackedEdges& next = t.update(-750.0, 750.0, true);
  CHECK(next.width == Approx(1500.0).margin(0.5));
  CHECK(next.lateral_shift == 0.0);
}

TEST_CASE("a settled young track is not restarted by a spot beyond an edge for a few frames", "[stripe][tracker]") {
  // As in a demo run: the strip's 1500 mm steady for 34 frames (younger than width_frames), then
  // a spot on the roll path 344 mm beyond its left edge taken for product in three frames.
  EdgeTracker t(EdgeTrackerParams{0.5, 40.0, 3, 10, 10.0});
  for (int k = 0; k < 34; ++k) t.update(-730.0, 770.0, true);
  for (int k = 0; k < 3; ++k) {
    const TrackedEdges& e = t.update(-1074.0, 770.0, true);
    CHECK(e.edges_used == 1);
    CHECK(e.right == Approx(770.0).margin(0.5));
    CHECK(e.width == Approx(1500.0).margin(0.5));
  }
  const TrackedEdges& after = t.update(-730.0, 770.0, true);
  CHECK(after.edges_used == 2);
  CHECK(after.left == Approx(-730.0).margin(0.5));
  CHECK(after.lateral_shift == Approx(0.0).margin(0.5));
  // With settle_frames beyond the 34 steady frames the same frames restart the track (the
  // behaviour before settle_frames): the test above depends on it.
  EdgeTrackerParams young{0.5, 40.0, 3, 10, 10.0};
  young.settle_frames = 40;
  EdgeTracker u(young);
  for (int k = 0; k < 34; ++k) u.update(-730.0, 770.0, true);
  u.update(-1074.0, 770.0, true);
  const TrackedEdges& restarted = u.update(-1074.0, 770.0, true);
  CHECK(restarted.width == Approx(1844.0).margin(0.5));
}
