#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "flatsight/stripe/akima.hpp"

using flatsight::stripe::AkimaSpline;

TEST_CASE("an Akima spline passes through its knots", "[stripe][akima]") {
  const std::vector<double> x = {0, 3, 7, 10, 16, 20};
  const std::vector<double> y = {1, 4, 2, 5, 5, 0};
  AkimaSpline s;
  REQUIRE(s.fit(x, y));
  for (std::size_t i = 0; i < x.size(); ++i) CHECK(s(x[i]) == Approx(y[i]).margin(1e-12));
}

TEST_CASE("an Akima spline reproduces a straight line exactly", "[stripe][akima]") {
  std::vector<double> x, y;
  for (int i = 0; i < 8; ++i) {
    x.push_back(i * 5.0 + (i % 2));
    y.push_back(0.3 * x.back() - 2.0);
  }
  AkimaSpline s;
  REQUIRE(s.fit(x, y));
  for (double t = -3; t < 40; t += 0.7) {
    CHECK(s(t) == Approx(0.3 * t - 2.0).margin(1e-9));
    CHECK(s.slope(t) == Approx(0.3).margin(1e-9));
  }
}

TEST_CASE("an outlier knot disturbs an Akima spline only in its neighbouring intervals", "[stripe][akima]") {
  std::vector<double> x, y;
  for (int i = 0; i < 12; ++i) {
    x.push_back(i);
    y.push_back(i == 6 ? 10.0 : 0.0);
  }
  AkimaSpline s;
  REQUIRE(s.fit(x, y));
  // Akima's weights make the tangent zero two knots away: intervals [0,4] and [8,11] stay flat.
  for (double t = 0; t <= 4.0; t += 0.25) CHECK(s(t) == Approx(0.0).margin(1e-12));
  for (double t = 8; t <= 11.0; t += 0.25) CHECK(s(t) == Approx(0.0).margin(1e-12));
}

TEST_CASE("an Akima spline refuses unsorted or too few knots", "[stripe][akima]") {
  AkimaSpline s;
  CHECK_FALSE(s.fit(std::vector<double>{1.0}, std::vector<double>{2.0}));
  CHECK_FALSE(s.fit(std::vector<double>{0.0, 2.0, 1.0}, std::vector<double>{0.0, 1.0, 2.0}));
  CHECK(s.empty());
}
