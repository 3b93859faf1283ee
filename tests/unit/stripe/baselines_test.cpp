#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "flatsight/stripe/baselines.hpp"
#include "synthetic_stripe.hpp"

using namespace flatsight::stripe;
using namespace flatsight::stripe::testing;

TEST_CASE("every baseline finds a clean stripe to sub-pixel precision", "[stripe][baselines]") {
  const int w = 640, h = 480;
  std::vector<double> truth(w);
  for (int c = 0; c < w; ++c) truth[c] = 240.0 + 20.0 * std::sin(c / 70.0);
  cv::Mat f = blank(w, h, 10.0);
  add_stripe(f, make_stripe(w, [&](int c) { return truth[c]; }, 200.0));
  const cv::Mat img = to_image(f);
  for (Baseline b : {Baseline::kMaxParabolic, Baseline::kMaxGaussian, Baseline::kCentreOfMass,
                     Baseline::kSteger}) {
    std::vector<float> rows;
    extract_baseline(b, img, BaselineParams{}, rows);
    REQUIRE(rows.size() == static_cast<std::size_t>(w));
    double ss = 0;
    int n = 0;
    for (int c = 0; c < w; ++c) {
      if (std::isnan(rows[c])) continue;
      ss += (rows[c] - truth[c]) * (rows[c] - truth[c]);
      ++n;
    }
    INFO(to_string(b));
    // Steger's point of a slanted stripe can fall in the neighbouring column's pixel (|t n| <= 0.5
    // is tested along the normal), leaving a few columns empty: allow 3 %.
    CHECK(n >= (b == Baseline::kSteger ? w * 97 / 100 : w));
    // The parabolic estimator is biased by up to ~0.1 px on a sigma = 1.5 px stripe; the others
    // are better. 0.15 px bounds them all and still fails on a wrong row.
    CHECK(std::sqrt(ss / n) < 0.15);
  }
}

TEST_CASE("baselines return no rows for an unusable image", "[stripe][baselines]") {
  std::vector<float> rows;
  extract_baseline(Baseline::kSteger, cv::Mat(4, 4, CV_32F, cv::Scalar(1)), BaselineParams{}, rows);
  REQUIRE(rows.size() == 4);
  for (float r : rows) CHECK(std::isnan(r));
}
