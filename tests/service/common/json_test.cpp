// The JSON of `flatsight echo` read back (`flatsight integrate` replays recordings made with it).
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>

#include "flatsight/dds/json.hpp"

namespace idl = flatsight::idl;
using flatsight::dds::from_json;
using flatsight::dds::to_json;

TEST_CASE("a strip profile and a speed sample read back from their JSON are the same, NaN included", "[service][json]") {
  idl::StripProfile p;
  p.frame_seq(123456789012ULL);
  p.stamp_ns(-5);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  p.x_mm({-729.832092f, 0.1f, nan, 1e-30f});
  p.z_mm({12.5f, nan, 3.0f, -0.0f});
  p.valid({1, 2, 0, 1});
  p.strip_present(true);
  p.left_edge_mm(-729.83f);
  p.right_edge_mm(std::numeric_limits<float>::infinity());  // written as null: back as NaN
  p.quality(0.907494128f);
  p.columns_found(1190);
  p.gaps_filled(9);
  p.splines_removed(3);
  p.residual_px(0.0694568f);
  p.processing_us(254.914f);
  idl::StripProfile q;
  std::string error;
  REQUIRE(from_json(nlohmann::json::parse(to_json(p).dump()), q, &error));
  CHECK(q.frame_seq() == p.frame_seq());
  CHECK(q.stamp_ns() == p.stamp_ns());
  for (std::size_t c = 0; c < 4; ++c) {
    INFO("column " << c);
    CHECK((std::isnan(p.x_mm()[c]) ? std::isnan(q.x_mm()[c]) : q.x_mm()[c] == p.x_mm()[c]));
    CHECK((std::isnan(p.z_mm()[c]) ? std::isnan(q.z_mm()[c]) : q.z_mm()[c] == p.z_mm()[c]));
  }
  CHECK(q.valid() == p.valid());
  CHECK(q.strip_present());
  CHECK(q.left_edge_mm() == p.left_edge_mm());
  CHECK(std::isnan(q.right_edge_mm()));
  CHECK(q.quality() == p.quality());
  CHECK(q.columns_found() == 1190);
  CHECK(q.gaps_filled() == 9);
  CHECK(q.splines_removed() == 3);
  CHECK(q.residual_px() == p.residual_px());
  CHECK(q.processing_us() == p.processing_us());

  idl::SpeedSample s;
  s.seq(7);
  s.stamp_ns(39847753428463LL);
  s.speed_mps(1.0022640507260607);
  s.valid(true);
  s.source("emulator:demo");
  idl::SpeedSample t;
  REQUIRE(from_json(nlohmann::json::parse(to_json(s).dump()), t, &error));
  CHECK(t.seq() == 7);
  CHECK(t.stamp_ns() == s.stamp_ns());
  CHECK(t.speed_mps() == s.speed_mps());
  CHECK(t.valid());
  CHECK(t.source().to_string() == "emulator:demo");
}

TEST_CASE("a bad field of a recorded sample is named", "[service][json]") {
  idl::StripProfile p;
  p.x_mm({1.0f, 2.0f});
  p.z_mm({1.0f, 2.0f});
  p.valid({1, 1});
  idl::StripProfile q;
  std::string error;
  auto j = to_json(p);
  j["stamp_ns"] = "x";
  CHECK_FALSE(from_json(j, q, &error));
  CHECK(error == "field 'stamp_ns': expected an integer");
  j = to_json(p);
  j.erase("quality");
  CHECK_FALSE(from_json(j, q, &error));
  CHECK(error == "field 'quality': missing");
  j = to_json(p);
  j["valid"] = {1, 1, 1};
  CHECK_FALSE(from_json(j, q, &error));
  CHECK(error == "field 'valid': expected as many entries as x_mm and z_mm");
  j = to_json(p);
  j["valid"] = {1, 300};
  CHECK_FALSE(from_json(j, q, &error));
  CHECK(error == "field 'valid': expected an array of at most 2048 integers 0-255");
  j = to_json(p);
  j["x_mm"] = nlohmann::json::array();
  for (int c = 0; c < 2049; ++c) j["x_mm"].push_back(0.0);
  CHECK_FALSE(from_json(j, q, &error));
  CHECK(error == "field 'x_mm': expected an array of at most 2048 numbers");
  CHECK_FALSE(from_json(nlohmann::json::array(), q, &error));
  CHECK(error == "not a JSON object");
}
