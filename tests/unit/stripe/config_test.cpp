#include <catch2/catch.hpp>

#include <string>

#include "flatsight/stripe/config.hpp"

using namespace flatsight::stripe;

TEST_CASE("extraction parameters are read from YAML under 'extraction'", "[stripe][config]") {
  ExtractionParams p;
  std::string err;
  REQUIRE(parse_extraction_params("extraction:\n  min_contrast: 0.1\n  peak_half_window_px: 5\n"
                                  "  remove_islands: false\n  roll_path: {a: 1e-5, b: -0.01, c: 800}\n"
                                  "  laser_focus_px: [640, -3000]\n",
                                  "site.yaml", p, &err));
  CHECK(p.min_contrast == Approx(0.1));
  CHECK(p.peak_half_window_px == 5);
  CHECK_FALSE(p.remove_islands);
  REQUIRE(p.roll_path);
  CHECK(p.roll_path->c == Approx(800.0));
  REQUIRE(p.laser_focus_px);
  CHECK(p.laser_focus_px->y == Approx(-3000.0));
  CHECK(p.link_epsilon_px == Approx(ExtractionParams{}.link_epsilon_px));  // untouched default
}

TEST_CASE("a roll path written by roll_path_to_yaml reads back exactly", "[stripe][config]") {
  const RollPath rp{1.234567890123e-5, -0.0256, 812.125};
  ExtractionParams p;
  REQUIRE(parse_extraction_params(roll_path_to_yaml(rp), "generated", p, nullptr));
  REQUIRE(p.roll_path);
  CHECK(p.roll_path->a == rp.a);
  CHECK(p.roll_path->b == rp.b);
  CHECK(p.roll_path->c == rp.c);
}

TEST_CASE("configuration errors name the file and the key", "[stripe][config]") {
  ExtractionParams p;
  std::string err;
  CHECK_FALSE(parse_extraction_params("extraction:\n  min_contrats: 0.1\n", "a.yaml", p, &err));
  CHECK(err == "a.yaml: extraction.min_contrats: unknown key");
  CHECK_FALSE(parse_extraction_params("min_contrast: lots\n", "b.yaml", p, &err));
  CHECK(err == "b.yaml: min_contrast: expected a number, got 'lots'");
  CHECK_FALSE(parse_extraction_params("extraction:\n  min_contrast: 2\n", "c.yaml", p, &err));
  CHECK(err.rfind("c.yaml: extraction.min_contrast:", 0) == 0);
  CHECK_FALSE(parse_extraction_params("roll_path: {a: 1, b: 2}\n", "d.yaml", p, &err));
  CHECK(err.find("d.yaml: roll_path") == 0);
  CHECK_FALSE(parse_extraction_params("laser_focus_px: [1]\n", "e.yaml", p, &err));
  CHECK(err.find("e.yaml: laser_focus_px") == 0);
  CHECK_FALSE(parse_extraction_params("extraction: [1, 2\n", "f.yaml", p, &err));
  CHECK(err.find("f.yaml: not valid YAML") == 0);
  CHECK_FALSE(load_extraction_params("/nonexistent/x.yaml", p, &err));
  CHECK(err == "/nonexistent/x.yaml: cannot open the file");
}

TEST_CASE("the stray-light widths are read and checked", "[stripe][config]") {
  ExtractionParams p;
  std::string err;
  REQUIRE(parse_extraction_params("extraction:\n  thin_line_sigma_px: 1.1\n  wide_peak_ratio: 0\n", "s.yaml", p, &err));
  CHECK(p.thin_line_sigma_px == Approx(1.1));
  CHECK(p.wide_peak_ratio == 0.0);  // off
  CHECK_FALSE(parse_extraction_params("thin_line_sigma_px: -1\n", "t.yaml", p, &err));
  CHECK(err.rfind("t.yaml: thin_line_sigma_px:", 0) == 0);
  CHECK_FALSE(parse_extraction_params("wide_peak_ratio: 0.5\n", "w.yaml", p, &err));
  CHECK(err.rfind("w.yaml: wide_peak_ratio:", 0) == 0);
}
