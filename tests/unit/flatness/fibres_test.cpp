// Resampling a per-column strip profile into fibre heights relative to the tracked edges.
#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <vector>

#include "flatsight/flatness/fibres.hpp"

using namespace flatsight::flatness;

namespace {

// 1280 columns spread evenly over x in [-900, 900] mm; the strip between `left` and `right` has
// height `z(x - left)` (a function of the position on the strip), the roll path outside is 0.
struct Columns {
  std::vector<float> x, z;
  std::vector<std::uint8_t> valid;
  Columns(double left, double right, const std::function<double(double)>& z_of_strip) {
    for (int c = 0; c < 1280; ++c) {
      const double xx = -900.0 + 1800.0 * c / 1279.0;
      x.push_back(static_cast<float>(xx));
      const bool on = xx >= left && xx <= right;
      z.push_back(static_cast<float>(on ? z_of_strip(xx - left) : 0.0));
      valid.push_back(1);
    }
  }
  ColumnProfileView view(double left, double right) const { return {x, z, valid, left, right}; }
};

}  // namespace

TEST_CASE("fibres split the strip between its edges into equal bands", "[flatness]") {
  FibreLayoutParams params;
  Columns cols(-600.0, 600.0, [](double) { return 5.0; });
  std::vector<double> h(200);
  std::vector<std::uint8_t> ok(200);
  std::vector<float> x(200);
  const auto r = sample_fibres(cols.view(-600.0, 600.0), params, h, ok, x);
  REQUIRE(r.ok);
  CHECK(r.fibres_valid == 200);
  CHECK(r.fibres_interpolated == 0);
  const double band = (1200.0 - 20.0) / 200.0;
  for (int j = 0; j < 200; ++j) {
    CHECK(ok[static_cast<std::size_t>(j)] == 1);
    CHECK(h[static_cast<std::size_t>(j)] == Approx(5.0));
    CHECK(x[static_cast<std::size_t>(j)] == Approx(-590.0 + (j + 0.5) * band));
  }
}

TEST_CASE("fibres follow a lateral drift of the strip (software tracking)", "[flatness]") {
  // A height pattern fixed on the strip; the strip moves 37.3 mm to the right.
  auto pattern = [](double on_strip_mm) { return 2.0 * std::sin(on_strip_mm / 90.0); };
  FibreLayoutParams params;
  std::vector<double> h0(200), h1(200);
  std::vector<std::uint8_t> ok0(200), ok1(200);
  Columns a(-600.0, 600.0, pattern);
  Columns b(-562.7, 637.3, pattern);
  REQUIRE(sample_fibres(a.view(-600.0, 600.0), params, h0, ok0, {}).ok);
  REQUIRE(sample_fibres(b.view(-562.7, 637.3), params, h1, ok1, {}).ok);
  // Same fibre, same place on the strip: the heights agree to the column sampling (1.4 mm
  // columns, slope at most 2/90 mm/mm: about 0.03 mm).
  for (std::size_t j = 0; j < 200; ++j) CHECK(h1[j] == Approx(h0[j]).margin(0.04));
}

TEST_CASE("short gaps across the strip are interpolated, long ones leave fibres invalid", "[flatness]") {
  FibreLayoutParams params;  // max_gap_mm 30
  Columns cols(-600.0, 600.0, [](double s) { return 0.01 * s; });  // a ramp: interpolation is exact
  for (std::size_t c = 0; c < cols.x.size(); ++c) {
    const double x = cols.x[c];
    if (x > -100.0 && x < -80.0) cols.valid[c] = 0;  // 20 mm gap
    if (x > 100.0 && x < 160.0) cols.valid[c] = 0;   // 60 mm gap
  }
  std::vector<double> h(200);
  std::vector<std::uint8_t> ok(200);
  std::vector<float> x(200);
  const auto r = sample_fibres(cols.view(-600.0, 600.0), params, h, ok, x);
  REQUIRE(r.ok);
  CHECK(r.fibres_interpolated >= 2);
  CHECK(r.fibres_invalid >= 8);
  CHECK(r.fibres_valid + r.fibres_invalid == 200);
  for (std::size_t j = 0; j < 200; ++j) {
    if (x[j] > -100.0 && x[j] < -80.0) {
      CHECK(ok[j] == 1);
      CHECK(h[j] == Approx(0.01 * (x[j] + 600.0)).margin(0.02));
    }
    if (x[j] > 110.0 && x[j] < 150.0) {
      CHECK(ok[j] == 0);
      CHECK(h[j] == 0.0);
    }
  }
}

TEST_CASE("implausible edges make every fibre invalid without throwing", "[flatness]") {
  FibreLayoutParams params;
  Columns cols(-600.0, 600.0, [](double) { return 1.0; });
  std::vector<double> h(200, 9.0);
  std::vector<std::uint8_t> ok(200, 1);
  auto r = sample_fibres(cols.view(10.0, 40.0), params, h, ok, {});
  CHECK_FALSE(r.ok);
  CHECK(r.fibres_valid == 0);
  for (std::size_t j = 0; j < 200; ++j) {
    CHECK(ok[j] == 0);
    CHECK(h[j] == 0.0);
  }
  r = sample_fibres(cols.view(NAN, 600.0), params, h, ok, {});
  CHECK_FALSE(r.ok);
  std::vector<double> small(10);
  r = sample_fibres(cols.view(-600.0, 600.0), params, small, ok, {});
  CHECK_FALSE(r.ok);
  CHECK(std::string(r.error).find("fibre_count") != std::string::npos);
}

TEST_CASE("invalid fibre layouts are refused with the field named", "[flatness]") {
  FibreLayoutParams p;
  std::string e;
  CHECK(p.validate(&e));
  p.fibre_count = 0;
  CHECK_FALSE(p.validate(&e));
  CHECK(e.find("fibre_count") != std::string::npos);
  p = FibreLayoutParams{};
  p.max_gap_mm = -1.0;
  CHECK_FALSE(p.validate(&e));
  CHECK(e.find("max_gap_mm") != std::string::npos);
}
