// analyse_shape's passes (libs/flatness/src/shape/) on small hand-made profiles.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "flatsight/flatness/shape.hpp"
#include "shape/passes.hpp"

using namespace flatsight::flatness;

namespace {

// A profile of N fibres with its state, as analyse_shape sets it up.
struct HandProfile {
  std::vector<double> iu, elongation;
  std::vector<std::uint8_t> valid, mask;
  std::vector<double> masked;
  ShapeParams params;
  ShapeResult out;
  explicit HandProfile(std::size_t n) : iu(n, 0.0), valid(n, 1) {
    out.coefficients.assign(static_cast<std::size_t>(params.polynomial_degree), 0.0);
    out.zone_iunits.assign(static_cast<std::size_t>(params.zone_count), 0.0);
  }
  double u(std::size_t j) const {
    return (2.0 * static_cast<double>(j) + 1.0) / static_cast<double>(iu.size()) - 1.0;
  }
  shape::ShapeState state() {
    shape::ShapeState st{iu, elongation, params, out, iu.size(), params.polynomial_degree,
                         params.zone_count, mask, masked};
    shape::valid_fibres(st, valid);
    return st;
  }
};

}  // namespace

TEST_CASE("valid_fibres leaves out fibres marked invalid and values that are not numbers",
          "[flatness][passes]") {
  HandProfile p(4);
  p.valid[1] = 0;
  p.iu[2] = NAN;
  p.state();
  CHECK(p.mask == std::vector<std::uint8_t>{1, 0, 0, 1});
}

TEST_CASE("zones_and_range gives each zone the mean of its valid fibres", "[flatness][passes]") {
  HandProfile p(10);
  for (std::size_t j = 0; j < 10; ++j) p.iu[j] = static_cast<double>(j);
  p.valid[1] = 0;
  p.valid[2] = 0;  // zone 1 (fibres 2, 3) keeps fibre 3; zone 0 keeps fibre 0
  auto st = p.state();
  REQUIRE(shape::zones_and_range(st));
  CHECK(p.out.zone_iunits == std::vector<double>{0.0, 3.0, 4.5, 6.5, 8.5});
  CHECK(p.out.fibres_used == 8);
  CHECK(p.out.range_iu == 9.0);

  HandProfile few(10);
  for (std::size_t j = 0; j < 6; ++j) few.valid[j] = 0;  // 4 of 10, below min_valid_fraction
  auto st2 = few.state();
  CHECK_FALSE(shape::zones_and_range(st2));
}

TEST_CASE("smoothed_range takes a one-fibre spike down to its share of the window",
          "[flatness][passes]") {
  HandProfile p(200);  // radius 200 / 80 = 2: a window of 5 fibres
  p.iu[100] = 10.0;
  auto st = p.state();
  REQUIRE(shape::zones_and_range(st));
  CHECK(p.out.range_iu == 10.0);
  CHECK(shape::smoothed_range(st) == Approx(2.0));
}

TEST_CASE("legendre_fit recovers the coefficients of a sum of Legendre polynomials",
          "[flatness][passes]") {
  HandProfile p(50);
  for (std::size_t j = 0; j < 50; ++j)
    p.iu[j] = 1.5 + 3.0 * legendre(1, p.u(j)) + 2.0 * legendre(2, p.u(j)) - legendre(4, p.u(j));
  p.valid[7] = 0;
  auto st = p.state();
  REQUIRE(shape::zones_and_range(st));
  shape::legendre_fit(st);
  REQUIRE(p.out.coefficients.size() == 4);
  CHECK(p.out.coefficients[0] == Approx(3.0));
  CHECK(p.out.coefficients[1] == Approx(2.0));
  CHECK(p.out.coefficients[2] == Approx(0.0).margin(1e-9));
  CHECK(p.out.coefficients[3] == Approx(-1.0));
  CHECK(p.out.residual_iu == Approx(0.0).margin(1e-9));
  CHECK(p.masked[7] == 0.0);
}

TEST_CASE("decompose puts a centre buckle's elongation into the centre shape", "[flatness][passes]") {
  HandProfile p(100);
  p.elongation.assign(100, 0.0);
  for (std::size_t j = 0; j < 100; ++j) {
    p.elongation[j] = 20.0 * shape_atom(kShapeCentre, 1, p.u(j));  // rounded, half-width 0.7
    p.iu[j] = p.elongation[j];
  }
  auto st = p.state();
  REQUIRE(shape::zones_and_range(st));
  shape::legendre_fit(st);
  shape::decompose(st);
  CHECK(p.out.shape_iu[kShapeCentre] == Approx(20.0).epsilon(0.01));
  CHECK(p.out.shape_share[kShapeCentre] == 1.0);
  CHECK(p.out.shape_share[kShapeTilt] < 0.05);
  CHECK(p.out.shape_iu[kShapeUniform] == Approx(0.0).margin(0.2));
  CHECK(p.out.defect_score > 0.99);
}

TEST_CASE("classify names one shape, calls two mixed and a small range flat", "[flatness][passes]") {
  auto classified = [](std::array<double, kShapeCount> amp, double range, double score) {
    HandProfile p(10);
    auto st = p.state();
    p.out.shape_iu = amp;
    const double largest = *std::max_element(amp.begin(), amp.end());
    for (std::size_t k = 0; k < kShapeCount; ++k) p.out.shape_share[k] = amp[k] / largest;
    p.out.defect_score = score;
    shape::classify(st, range);
    return p.out.defect;
  };
  CHECK(classified({0, 0, 0, 0, 10, 0}, 10.0, 0.9) == DefectClass::kCentreBuckle);
  CHECK(classified({0, 0, 10, 9, 0, 0}, 10.0, 0.9) == DefectClass::kWavyEdgesBoth);
  CHECK(classified({0, 0, 0, 0, 10, 5}, 10.0, 0.9) == DefectClass::kHerringboneMixed);
  CHECK(classified({0, 0, 0, 0, 10, 1}, 10.0, 0.9) == DefectClass::kCentreBuckle);  // below 0.15
  CHECK(classified({0, 0, 0, 0, 10, 0}, 10.0, 0.3) == DefectClass::kHerringboneMixed);  // explains too little
  CHECK(classified({0, 0, 0, 0, 2, 0}, 2.0, 0.9) == DefectClass::kFlat);
  CHECK(classified({5, 0, 0, 0, 0, 0}, 1.0, 0.9) == DefectClass::kHerringboneMixed);  // all long alike
}
