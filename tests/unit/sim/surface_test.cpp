#include "flatsight/sim/surface.hpp"

#include <catch2/catch.hpp>
#include <cmath>

using namespace flatsight::sim;

namespace {
constexpr double kPi = 3.14159265358979323846;

Scenario single_wave(double iunits, double wavelength_mm) {
  Scenario s;
  s.strip.roughness_mm = 0.0;
  DefectSpec d;
  d.type = DefectType::kHerringbone;  // uniform I-units across the width
  d.chevron_angle_deg = 0.0;
  d.iunits = iunits;
  d.wavelength_mm = wavelength_mm;
  d.phase_deg = 17.0;
  s.defects.push_back(d);
  return s;
}
}  // namespace

TEST_CASE("numerical I-units of single sinusoidal waves match the closed form within 0.5 %",
          "[sim][surface]") {
  // The closed form (pi H / 2 lambda)^2 1e5 is the small-slope limit; the exact arc length is
  // shorter by a relative 0.75 I / 1e5 (0.375 % at 500 I-units), and the 1 mm chord sum adds
  // a relative error below 1e-4 for lambda >= 300 mm. So 0.5 % holds up to 500 I-units.
  struct Case {
    double iunits, lambda_mm;
  };
  for (const Case c : {Case{1.0, 1000.0}, Case{10.0, 500.0}, Case{50.0, 1500.0}, Case{100.0, 800.0},
                       Case{500.0, 1000.0}, Case{250.0, 300.0}}) {
    const SurfaceModel surface(single_wave(c.iunits, c.lambda_mm), 1);
    const double H = 2.0 * c.lambda_mm / kPi * std::sqrt(c.iunits / 1e5);
    const double closed = std::pow(kPi * H / (2.0 * c.lambda_mm), 2) * 1e5;
    REQUIRE(closed == Approx(c.iunits).epsilon(1e-9));
    const double span_m = 3.0 * c.lambda_mm / 1000.0;  // a whole number of wave lengths
    for (int j : {0, 57, 199}) {
      const double L = surface.fibre_length_m(surface.fibre_u_mm(j), 1.234, 1.234 + span_m, 1.0);
      const double iu = (L - span_m) / span_m * 1e5;
      INFO("I = " << c.iunits << ", lambda = " << c.lambda_mm << ", fibre " << j << ": " << iu);
      CHECK(std::abs(iu - closed) <= 0.005 * closed);
    }
  }
}

TEST_CASE("the peak-to-peak height of a wave follows from its target I-units", "[sim][surface]") {
  const SurfaceModel surface(single_wave(40.0, 1000.0), 1);
  double lo = 1e9, hi = -1e9;
  for (int k = 0; k < 2000; ++k) {
    const double h = surface.height_mm(700.0, k * 0.0005);
    lo = std::min(lo, h);
    hi = std::max(hi, h);
  }
  const double H = 2.0 * 1000.0 / kPi * std::sqrt(40.0 / 1e5);
  // Sampled every 0.5 mm of a 1000 mm wave: the extremes are found to 1e-5 relative.
  CHECK(hi - lo == Approx(H).epsilon(1e-4));
}

TEST_CASE("defect shapes put the long fibres where their names say", "[sim][surface]") {
  auto make = [](DefectType type, Side side) {
    Scenario s;
    s.strip.roughness_mm = 0.0;
    DefectSpec d;
    d.type = type;
    d.side = side;
    d.iunits = 30.0;
    d.extent = 0.3;
    s.defects.push_back(d);
    return SurfaceModel(s, 1);
  };
  const double w = StripSettings{}.width_mm;
  {
    const SurfaceModel m = make(DefectType::kCentreBuckle, Side::kBoth);
    CHECK(m.target_iunits(w / 2) == Approx(30.0));
    CHECK(m.target_iunits(0.0) == 0.0);
    CHECK(m.target_iunits(w) == 0.0);
  }
  {
    const SurfaceModel m = make(DefectType::kWavyEdge, Side::kLeft);
    CHECK(m.target_iunits(0.0) == Approx(30.0));
    CHECK(m.target_iunits(w / 2) == 0.0);
    CHECK(m.target_iunits(w) == 0.0);
  }
  {
    const SurfaceModel m = make(DefectType::kWavyEdge, Side::kBoth);
    CHECK(m.target_iunits(0.0) == Approx(30.0));
    CHECK(m.target_iunits(w) == Approx(30.0));
    CHECK(m.target_iunits(w / 2) == 0.0);
  }
  {
    const SurfaceModel m = make(DefectType::kQuarterBuckle, Side::kBoth);
    CHECK(m.target_iunits(w / 4) == Approx(30.0));
    CHECK(m.target_iunits(3 * w / 4) == Approx(30.0));
    CHECK(m.target_iunits(w / 2) == 0.0);
  }
  {
    const SurfaceModel m = make(DefectType::kTilt, Side::kRight);
    CHECK(m.target_iunits(0.0) == Approx(0.0));
    CHECK(m.target_iunits(w / 2) == Approx(15.0));
    CHECK(m.target_iunits(w) == Approx(30.0));
  }
}

TEST_CASE("roughness has about the requested RMS height", "[sim][surface]") {
  Scenario s;
  s.strip.roughness_mm = 0.05;
  s.strip.roughness_length_mm = 10.0;
  const SurfaceModel m(s, 3);
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  for (int i = 0; i < 100; ++i) {
    for (int k = 0; k < 400; ++k) {
      const double h = m.height_mm(3.7 + i * 13.1, k * 0.0071);
      sum += h;
      sum2 += h * h;
      ++n;
    }
  }
  const double rms = std::sqrt(sum2 / n - (sum / n) * (sum / n));
  // "About": bilinear interpolation of random nodes; 25 % covers its variation over positions.
  CHECK(rms == Approx(0.05).epsilon(0.25));
}
