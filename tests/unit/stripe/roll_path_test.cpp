#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "flatsight/stripe/extractor.hpp"
#include "synthetic_stripe.hpp"

using namespace flatsight::stripe;
using namespace flatsight::stripe::testing;

TEST_CASE("the roll-path quadratic is recovered from a frame without strip", "[stripe][roll_path]") {
  const RollPath truth{3.1e-5, -0.041, 840.5};
  const int w = 1280, h = 1024;
  cv::Mat f = blank(w, h, 14.0);
  StripeSpec s = make_stripe(w, [&](int c) { return truth.row_at(c); }, 150.0);
  for (int c = 200; c < 260; ++c) s.amplitude[c] = 0.0;  // degraded laser: missing columns
  add_stripe(f, s);
  // A bright spurious streak that must not pull the fit.
  StripeSpec streak = make_stripe(w, [&](int c) { return 500.0 + 0.2 * c; }, 0.0);
  for (int c = 900; c < 960; ++c) streak.amplitude[c] = 250.0;
  add_stripe(f, streak);
  add_noise(f, 2.5, 21);
  const RollPathFit fit = fit_roll_path({to_image(f)});
  REQUIRE(fit.ok);
  // The fitted curve, not the coefficients, is what matters: compare rows over the width.
  double worst = 0.0;
  for (int c = 0; c < w; ++c) worst = std::max(worst, std::abs(fit.roll_path.row_at(c) - truth.row_at(c)));
  CHECK(worst < 0.05);  // ~1200 points of ~0.03 px noise each: the fit is far better than one point
  CHECK(fit.rms_px < 0.1);
  CHECK(fit.columns_used > 1100);
}

TEST_CASE("the roll-path fit refuses a frame without a stripe", "[stripe][roll_path]") {
  cv::Mat f = blank(640, 480, 20.0);
  add_noise(f, 3.0, 2);
  const RollPathFit fit = fit_roll_path({to_image(f)});
  CHECK_FALSE(fit.ok);
  CHECK_FALSE(fit.message.empty());
  CHECK_FALSE(fit_roll_path({cv::Mat()}).ok);
}
