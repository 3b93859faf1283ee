// Defect classes, Legendre shape coefficients and zone values of constructed profiles.
#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "flatsight/flatness/shape.hpp"

using namespace flatsight::flatness;

namespace {

constexpr int kN = 200;

double u_of(int j) { return (2.0 * j + 1.0) / kN - 1.0; }

// A profile from a shape over the normalised width, scaled to `range_iu`, shifted by `offset`
// (as a different reference fibre would), with Gaussian noise of `noise_iu` (seeded).
std::vector<double> make(const std::function<double(double)>& shape, double range_iu, double offset,
                         double noise_iu, unsigned seed) {
  std::vector<double> v(kN);
  double lo = 1e300, hi = -1e300;
  for (int j = 0; j < kN; ++j) {
    v[static_cast<std::size_t>(j)] = shape(u_of(j));
    lo = std::min(lo, v[static_cast<std::size_t>(j)]);
    hi = std::max(hi, v[static_cast<std::size_t>(j)]);
  }
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_iu);
  const double scale = hi > lo ? range_iu / (hi - lo) : 0.0;
  for (auto& x : v) x = (x - lo) * scale + offset + (noise_iu > 0 ? noise(rng) : 0.0);
  return v;
}

double g(double u, double c, double w) { return std::exp(-((u - c) / w) * ((u - c) / w)); }

struct Case {
  const char* name;
  DefectClass expected;
  std::function<double(double)> shape;
};

// Shapes deliberately different from the classifier's own patterns (exponential edges, Gaussian
// bumps, off-centre quarters) so that the test checks recognition, not template identity.
const std::vector<Case>& cases() {
  static const std::vector<Case> c = {
      {"tilt (bad leveling)", DefectClass::kTilt, [](double u) { return u; }},
      {"tilt the other way, slightly curved", DefectClass::kTilt, [](double u) { return -u + 0.1 * u * u; }},
      {"wavy edge left", DefectClass::kWavyEdgeLeft, [](double u) { return std::exp(-(u + 1.0) / 0.15); }},
      {"wavy edge right", DefectClass::kWavyEdgeRight, [](double u) { return std::exp(-(1.0 - u) / 0.2); }},
      {"wavy edges both", DefectClass::kWavyEdgesBoth,
       [](double u) { return std::exp(-(1.0 - u) / 0.18) + std::exp(-(1.0 + u) / 0.18); }},
      {"wavy edges both, parabolic", DefectClass::kWavyEdgesBoth, [](double u) { return u * u * u * u; }},
      {"centre buckle", DefectClass::kCentreBuckle, [](double u) { return g(u, 0.0, 0.35); }},
      {"centre buckle, broad", DefectClass::kCentreBuckle, [](double u) { return std::cos(0.5 * M_PI * u); }},
      {"quarter buckle", DefectClass::kQuarterBuckle,
       [](double u) { return g(u, -0.55, 0.15) + 0.8 * g(u, 0.45, 0.18); }},
      {"herringbone: centre and edges long", DefectClass::kHerringboneMixed,
       [](double u) { return g(u, 0.0, 0.2) + std::exp(-(1.0 - u) / 0.12) + std::exp(-(1.0 + u) / 0.12); }},
      {"mixed: no single pattern", DefectClass::kHerringboneMixed,
       [](double u) { return std::sin(5.0 * M_PI * u); }},
  };
  return c;
}

}  // namespace

TEST_CASE("each defect class is recognised from constructed profiles at 10 to 300 I-units", "[flatness]") {
  ShapeParams params;
  ShapeResult r;
  const std::vector<std::uint8_t> valid(kN, 1);
  unsigned seed = 1;
  for (const auto& c : cases()) {
    for (double range : {10.0, 50.0, 300.0}) {
      for (double offset : {0.0, -0.5 * range, 7.0}) {
        // Noise of 0.5 I-units: the paper's 90 % dispersion for small defects (+-0.7 I).
        const auto v = make(c.shape, range, offset, 0.5, seed++);
        analyse_shape(v, valid, params, r);
        INFO(c.name << ", range " << range << ", offset " << offset << ": got " << to_string(r.defect)
                    << " score " << r.defect_score);
        CHECK(r.defect == c.expected);
      }
    }
  }
}

TEST_CASE("a profile below the flat range is flat whatever its shape", "[flatness]") {
  ShapeParams params;
  ShapeResult r;
  const std::vector<std::uint8_t> valid(kN, 1);
  for (const auto& c : cases()) {
    const auto v = make(c.shape, 2.0, 5.0, 0.0, 1);
    analyse_shape(v, valid, params, r);
    INFO(c.name);
    CHECK(r.defect == DefectClass::kFlat);
    CHECK(r.range_iu == Approx(2.0));
  }
  // Noise alone (0.4 I RMS per fibre, about 0.2 after smoothing over 5 fibres) is flat too.
  const auto noise = make([](double) { return 0.0; }, 0.0, 0.0, 0.4, 3);
  analyse_shape(noise, valid, params, r);
  CHECK(r.defect == DefectClass::kFlat);
}

TEST_CASE("classes survive invalid fibres, and too few valid fibres give unknown", "[flatness]") {
  ShapeParams params;
  ShapeResult r;
  std::vector<std::uint8_t> valid(kN, 1);
  for (int j = 0; j < kN; j += 7) valid[static_cast<std::size_t>(j)] = 0;
  for (int j = 90; j < 100; ++j) valid[static_cast<std::size_t>(j)] = 0;
  for (const auto& c : cases()) {
    auto v = make(c.shape, 40.0, 0.0, 0.5, 11);
    for (int j = 0; j < kN; ++j)
      if (valid[static_cast<std::size_t>(j)] == 0) v[static_cast<std::size_t>(j)] = 0.0;  // as published
    analyse_shape(v, valid, params, r);
    INFO(c.name << ": got " << to_string(r.defect));
    CHECK(r.defect == c.expected);
  }
  std::vector<std::uint8_t> few(kN, 0);
  for (int j = 0; j < 50; ++j) few[static_cast<std::size_t>(j)] = 1;
  analyse_shape(make(cases()[0].shape, 40.0, 0.0, 0.0, 1), few, params, r);
  CHECK(r.defect == DefectClass::kUnknown);
}

TEST_CASE("Legendre coefficients recover tilt, bending and quarter terms exactly", "[flatness]") {
  ShapeParams params;
  ShapeResult r;
  std::vector<double> v(kN);
  for (int j = 0; j < kN; ++j) {
    const double u = u_of(j);
    v[static_cast<std::size_t>(j)] = 3.0 + 10.0 * legendre(1, u) + 20.0 * legendre(2, u) - 5.0 * legendre(4, u);
  }
  std::vector<std::uint8_t> valid(kN, 1);
  valid[17] = 0;  // a least-squares fit does not need every fibre
  v[17] = 1e6;    // and ignores the value of an invalid one
  analyse_shape(v, valid, params, r);
  REQUIRE(r.coefficients.size() == 4);
  // Exact data: only rounding remains (1e-9 I-units).
  CHECK(r.coefficients[0] == Approx(10.0).margin(1e-9));
  CHECK(r.coefficients[1] == Approx(20.0).margin(1e-9));
  CHECK(r.coefficients[2] == Approx(0.0).margin(1e-9));
  CHECK(r.coefficients[3] == Approx(-5.0).margin(1e-9));
  CHECK(r.residual_iu == Approx(0.0).margin(1e-9));
  // P_k(1) = 1: the Legendre polynomials are normalised at the edge.
  for (int k = 0; k <= 7; ++k) CHECK(legendre(k, 1.0) == Approx(1.0));
  CHECK(legendre(2, 0.0) == Approx(-0.5));
}

TEST_CASE("zone values are the mean I-units of the valid fibres of each zone", "[flatness]") {
  ShapeParams params;
  params.zone_count = 4;
  ShapeResult r;
  std::vector<double> v(kN);
  for (int j = 0; j < kN; ++j) v[static_cast<std::size_t>(j)] = static_cast<double>(j / 50) * 10.0;
  std::vector<std::uint8_t> valid(kN, 1);
  for (int j = 150; j < kN; ++j) valid[static_cast<std::size_t>(j)] = 0;
  params.min_valid_fraction = 0.5;
  analyse_shape(v, valid, params, r);
  REQUIRE(r.zone_iunits.size() == 4);
  CHECK(r.zone_iunits[0] == 0.0);
  CHECK(r.zone_iunits[1] == 10.0);
  CHECK(r.zone_iunits[2] == 20.0);
  CHECK(r.zone_iunits[3] == 0.0);  // no valid fibre: 0, not NaN
}

TEST_CASE("invalid shape parameters are refused with the field named", "[flatness]") {
  ShapeParams p;
  std::string e;
  CHECK(p.validate(&e));
  p.polynomial_degree = 9;
  CHECK_FALSE(p.validate(&e));
  CHECK(e.find("polynomial_degree") != std::string::npos);
  p = ShapeParams{};
  p.min_correlation = 0.0;
  CHECK_FALSE(p.validate(&e));
  CHECK(e.find("min_correlation") != std::string::npos);
}

TEST_CASE("values that are not numbers are treated as invalid fibres", "[flatness]") {
  ShapeParams params;
  ShapeResult r;
  auto v = make([](double u) { return u; }, 30.0, 0.0, 0.0, 1);
  v[3] = std::nan("");
  v[100] = INFINITY;
  const std::vector<std::uint8_t> valid(kN, 1);
  analyse_shape(v, valid, params, r);
  CHECK(r.defect == DefectClass::kTilt);
  CHECK(r.fibres_used == kN - 2);
  for (double c : r.coefficients) CHECK(std::isfinite(c));
  for (double z : r.zone_iunits) CHECK(std::isfinite(z));
}

TEST_CASE("a strip whose every fibre is long is herringbone/mixed whatever its relative profile", "[flatness]") {
  // A herringbone elongates every fibre alike (here 30 I-units against a flat fibre); over a 2 m
  // interval its partial waves make the profile relative to the mean look like a weak centre
  // buckle. The elongations tell it from a real centre buckle, whose edges are not elongated.
  const std::vector<double> rel = make([](double u) { return g(u, 0.0, 0.5); }, 8.0, -4.0, 0.0, 1);
  std::vector<double> herring(kN), buckle(kN);
  for (int j = 0; j < kN; ++j) {
    herring[static_cast<std::size_t>(j)] = 30.0 + rel[static_cast<std::size_t>(j)];
    buckle[static_cast<std::size_t>(j)] = 4.0 + rel[static_cast<std::size_t>(j)];  // edges ~0
  }
  const std::vector<std::uint8_t> valid(kN, 1);
  ShapeParams params;
  ShapeResult r;
  analyse_shape(rel, valid, params, r, herring);
  CHECK(r.defect == DefectClass::kHerringboneMixed);
  CHECK(r.defect_score > params.all_long_ratio);
  analyse_shape(rel, valid, params, r, buckle);
  CHECK(r.defect == DefectClass::kCentreBuckle);
  analyse_shape(rel, valid, params, r);  // without elongations: the relative profile decides
  CHECK(r.defect == DefectClass::kCentreBuckle);
  ShapeParams bad;
  bad.all_long_ratio = 0.0;
  std::string why;
  CHECK_FALSE(bad.validate(&why));
  CHECK(why.find("all_long_ratio") != std::string::npos);
}
