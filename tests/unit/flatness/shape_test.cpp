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
  // With a third of the fibres invalid (the products over the valid fibres, not the all-fibre
  // ones less the invalid), the same.
  for (int j = 0; j < kN; j += 3) valid[static_cast<std::size_t>(j)] = 0;
  analyse_shape(v, valid, params, r);
  CHECK(r.coefficients[0] == Approx(10.0).margin(1e-9));
  CHECK(r.coefficients[1] == Approx(20.0).margin(1e-9));
  CHECK(r.coefficients[3] == Approx(-5.0).margin(1e-9));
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
  p.mixed_share = 0.0;
  CHECK_FALSE(p.validate(&e));
  CHECK(e.find("mixed_share") != std::string::npos);
  p = ShapeParams{};
  p.min_explained = 1.0;
  CHECK_FALSE(p.validate(&e));
  CHECK(e.find("min_explained") != std::string::npos);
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
  // The uniform shape is the elongation under the bump: 26 I-units (30 - 4), within 2 I-units
  // (the Gaussian's tails, up to 0.15 I at the edges, are not in the compact atoms, and the
  // bump's flanks are shared between the atoms and the constant).
  CHECK(r.shape_iu[kShapeUniform] == Approx(26.0).margin(2.0));
  CHECK(r.shape_iu[kShapeCentre] == Approx(8.0).margin(2.0));
  analyse_shape(rel, valid, params, r, buckle);
  CHECK(r.defect == DefectClass::kCentreBuckle);
  CHECK(r.shape_iu[kShapeUniform] < 1.0);  // the edges are hardly elongated (0.15 I)
  analyse_shape(rel, valid, params, r);  // without elongations: the relative profile decides
  CHECK(r.defect == DefectClass::kCentreBuckle);
  CHECK(r.shape_iu[kShapeUniform] == 0.0);
  // Relative profile flat, every fibre 20 I-units long: herringbone, not flat.
  const std::vector<double> zero(kN, 0.0), twenty(kN, 20.0);
  analyse_shape(zero, valid, params, r, twenty);
  CHECK(r.defect == DefectClass::kHerringboneMixed);
  CHECK(r.shape_iu[kShapeUniform] == Approx(20.0).margin(1e-9));  // exact data
  analyse_shape(zero, valid, params, r, zero);
  CHECK(r.defect == DefectClass::kFlat);
}

TEST_CASE("the decomposition recovers the amplitudes of the basic shapes it is made of", "[flatness]") {
  // Exact combination of atoms plus an offset: the fit is exact, so each shape's amplitude (the
  // sum of its atoms' coefficients) comes back to rounding (1e-6 I-units), whatever the offset.
  std::vector<double> v(kN);
  for (int j = 0; j < kN; ++j) {
    const double u = u_of(j);
    v[static_cast<std::size_t>(j)] = -12.0 + 30.0 * shape_atom(kShapeCentre, 1, u) +
                                     20.0 * shape_atom(kShapeEdgeRight, 0, u) + 6.0 * shape_atom(kShapeTilt, 1, u);
  }
  const std::vector<std::uint8_t> valid(kN, 1);
  ShapeParams params;
  ShapeResult r;
  analyse_shape(v, valid, params, r);
  CHECK(r.shape_iu[kShapeCentre] == Approx(30.0).margin(1e-6));
  CHECK(r.shape_iu[kShapeEdgeRight] == Approx(20.0).margin(1e-6));
  CHECK(r.shape_iu[kShapeTilt] == Approx(6.0).margin(1e-6));
  CHECK(r.shape_iu[kShapeEdgeLeft] == Approx(0.0).margin(1e-6));
  CHECK(r.shape_iu[kShapeQuarter] == Approx(0.0).margin(1e-6));
  CHECK(r.shape_share[kShapeCentre] == Approx(1.0));
  CHECK(r.shape_share[kShapeEdgeRight] == Approx(20.0 / 30.0).margin(1e-6));
  CHECK(r.defect_score == Approx(1.0).margin(1e-9));
  CHECK(r.defect == DefectClass::kHerringboneMixed);  // centre and edge, both substantial
  // The same with a few invalid fibres (20: the all-fibre products less theirs) and many (70:
  // the products over the valid ones), invalid values wild: the fit ignores them.
  for (int step : {10, 3}) {
    std::vector<std::uint8_t> some(kN, 1);
    std::vector<double> w = v;
    for (int j = 1; j < kN - 1 && j / step < 70; j += step) {
      some[static_cast<std::size_t>(j)] = 0;
      w[static_cast<std::size_t>(j)] = 1e6;
    }
    analyse_shape(w, some, params, r);
    INFO("every " << step << "th fibre invalid, " << r.fibres_used << " used");
    CHECK(r.shape_iu[kShapeCentre] == Approx(30.0).margin(1e-6));
    CHECK(r.shape_iu[kShapeEdgeRight] == Approx(20.0).margin(1e-6));
    CHECK(r.shape_iu[kShapeTilt] == Approx(6.0).margin(1e-6));
  }
  CHECK(shape_widths(kShapeCentre) == 6);
  CHECK(shape_widths(kShapeEdgeLeft) == 4);
  CHECK(shape_widths(kShapeUniform) == 0);
  CHECK(shape_atom(kShapeCentre, 0, 0.0) == 1.0);  // each atom is 1 at its peak
  CHECK(shape_atom(kShapeEdgeLeft, 0, 0.0) == 0.0);
}

namespace {

// Exponential edges (decay length 0.12 of the half-width), a Gaussian centre and Gaussian
// quarters: not the classifier's atoms.
double edge_l(double u) { return std::exp(-(u + 1.0) / 0.12); }
double edge_r(double u) { return std::exp(-(1.0 - u) / 0.12); }

// A profile as sum of shapes given in I-units (not rescaled), offset and noise as `make`.
std::vector<double> compose(const std::function<double(double)>& shape, double offset, double noise_iu, unsigned seed) {
  std::vector<double> v(kN);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_iu);
  for (int j = 0; j < kN; ++j) v[static_cast<std::size_t>(j)] = shape(u_of(j)) + offset + noise(rng);
  return v;
}

}  // namespace

TEST_CASE("two defects of comparable size are herringbone/mixed", "[flatness]") {
  struct Mix {
    const char* name;
    std::function<double(double)> shape;
  };
  // The emulator's defect_mix (centre 25 I, edges 35 I, tilt 10 I), the same with the centre
  // shown at a third of the edges (a 2 m interval's partial waves can show that little of it),
  // a quarter buckle with a tilt of 40 % of it, a wavy edge with a centre buckle.
  const std::vector<Mix> mixes = {
      {"centre + edges + tilt", [](double u) { return 25.0 * g(u, 0.0, 0.25) + 35.0 * (edge_l(u) + edge_r(u)) + 5.0 * (1.0 - u); }},
      {"weak centre + edges", [](double u) { return 12.0 * g(u, 0.0, 0.25) + 36.0 * (edge_l(u) + edge_r(u)); }},
      {"quarters + tilt", [](double u) { return 40.0 * (g(u, -0.5, 0.15) + g(u, 0.5, 0.15)) + 16.0 * 0.5 * (1.0 - u); }},
      {"edge left + centre", [](double u) { return 30.0 * edge_l(u) + 15.0 * g(u, 0.1, 0.3); }},
  };
  const std::vector<std::uint8_t> valid(kN, 1);
  ShapeParams params;
  ShapeResult r;
  unsigned seed = 100;
  for (const auto& m : mixes) {
    for (double offset : {0.0, -20.0}) {
      const auto v = compose(m.shape, offset, 0.5, seed++);  // 0.5 I noise: the paper's dispersion
      analyse_shape(v, valid, params, r);
      INFO(m.name << ", offset " << offset << ": got " << to_string(r.defect) << "; shares tilt "
                  << r.shape_share[kShapeTilt] << " edges " << r.shape_share[kShapeEdgeLeft] << "/"
                  << r.shape_share[kShapeEdgeRight] << " centre " << r.shape_share[kShapeCentre] << " quarter "
                  << r.shape_share[kShapeQuarter]);
      CHECK(r.defect == DefectClass::kHerringboneMixed);
    }
  }
  // The threshold is what decides: with `mixed_share` 0.5 a centre a third of the edges' size
  // no longer counts (the two edges, alike, still do).
  ShapeParams lenient;
  lenient.mixed_share = 0.5;
  analyse_shape(compose(mixes[1].shape, 0.0, 0.0, 1), valid, lenient, r);
  CHECK(r.defect == DefectClass::kWavyEdgesBoth);
}

TEST_CASE("a single defect with a slight tilt keeps its class", "[flatness]") {
  // A tilt of a tenth of the defect's I-units (4 I across the width beside 40 I), below
  // `mixed_share` (0.15) with room for the fit's own cross-talk: a flatness engineer still
  // calls it by the defect; the leveling is a side matter.
  struct Slight {
    const char* name;
    DefectClass expected;
    std::function<double(double)> shape;
  };
  const std::vector<Slight> cases = {
      {"wavy edge left", DefectClass::kWavyEdgeLeft, [](double u) { return 40.0 * edge_l(u); }},
      {"wavy edge right", DefectClass::kWavyEdgeRight, [](double u) { return 40.0 * edge_r(u); }},
      {"wavy edges both", DefectClass::kWavyEdgesBoth, [](double u) { return 40.0 * (edge_l(u) + edge_r(u)); }},
      {"centre buckle", DefectClass::kCentreBuckle, [](double u) { return 40.0 * g(u, 0.0, 0.3); }},
      {"quarter buckle", DefectClass::kQuarterBuckle,
       [](double u) { return 40.0 * (g(u, -0.5, 0.15) + g(u, 0.5, 0.15)); }},
  };
  const std::vector<std::uint8_t> valid(kN, 1);
  ShapeParams params;
  ShapeResult r;
  unsigned seed = 200;
  for (const auto& c : cases) {
    for (double tilt : {4.0, -4.0}) {
      const auto v = compose([&](double u) { return c.shape(u) + tilt * 0.5 * (1.0 + u); }, 3.0, 0.5, seed++);
      analyse_shape(v, valid, params, r);
      INFO(c.name << ", tilt " << tilt << ": got " << to_string(r.defect) << ", tilt share "
                  << r.shape_share[kShapeTilt]);
      CHECK(r.defect == c.expected);
      CHECK(r.shape_share[kShapeTilt] < params.mixed_share);
    }
  }
  // And a tilt alone is a tilt, even with a slight bending on it (a tenth of its range).
  analyse_shape(compose([](double u) { return 20.0 * u + 2.0 * u * u; }, 0.0, 0.5, 7), valid, params, r);
  CHECK(r.defect == DefectClass::kTilt);
}
