#include "flatsight/geometry/calibration_file.hpp"

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

using namespace flatsight::geometry;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir() {
  const fs::path dir = fs::temp_directory_path() / ("flatsight_calfile_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

CalibrationData sample() {
  InstallationParams p;
  p.tilt_about_x_deg = 1.0;
  p.distortion.p1 = 0.001;
  CalibrationData d;
  d.model = make_installation(p);
  d.has_laser_plane = true;
  d.intrinsic = {0.05, 12, 2, {0.04, 0.05, 0.06}};
  d.laser.points = 208;
  d.laser.px = residual_stats({0.01, 0.02, 0.03});
  d.laser.mm = residual_stats({0.02, 0.03, 0.05});
  d.intrinsic_images = {"a.png", "b.png"};
  d.laser_plane_images = {"r0.png"};
  d.settings = {{"board", "chessboard"}, {"cols", "11"}};
  d.source = "unit test";
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void spit(const fs::path& p, const std::string& s) { std::ofstream(p) << s; }

}  // namespace

TEST_CASE("a calibration file round-trips every field", "[geometry]") {
  const fs::path file = temp_dir() / "cal.yaml";
  const CalibrationData d = sample();
  write_calibration(file.string(), d);
  const CalibrationData r = read_calibration(file.string());
  CHECK(r.model.image_size() == d.model.image_size());
  CHECK(r.model.intrinsics().fx == d.model.intrinsics().fx);
  CHECK(r.model.intrinsics().cy == d.model.intrinsics().cy);
  CHECK(r.model.distortion().p1 == d.model.distortion().p1);
  CHECK((r.model.world_to_camera().R - d.model.world_to_camera().R).norm() == 0.0);
  CHECK((r.model.world_to_camera().t - d.model.world_to_camera().t).norm() == 0.0);
  CHECK(r.model.laser_plane().angle_deg == 45.0);
  CHECK(r.has_laser_plane);
  CHECK(r.intrinsic.views_used == 12);
  CHECK(r.intrinsic.per_view_rms_px.size() == 3);
  CHECK(r.laser.points == 208);
  CHECK(r.laser.mm.max == Approx(0.05));
  CHECK(r.intrinsic_images == d.intrinsic_images);
  CHECK(r.laser_plane_images == d.laser_plane_images);
  CHECK(r.settings.at("cols") == "11");
  CHECK(std::regex_match(r.date_utc, std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ)")));
  // The mapping of the read model equals the written one exactly (doubles are written in full).
  const auto a = d.model.image_to_laser_plane(100.0, 400.0);
  const auto b = r.model.image_to_laser_plane(100.0, 400.0);
  CHECK(a->x_mm == Approx(b->x_mm).epsilon(1e-12));
}

TEST_CASE("a missing calibration file is an error naming the file", "[geometry]") {
  const std::string missing = (temp_dir() / "nope.yaml").string();
  try {
    read_calibration(missing);
    FAIL("no error");
  } catch (const CalibrationFileError& e) {
    CHECK(std::string(e.what()).find(missing) != std::string::npos);
  }
}

TEST_CASE("a malformed calibration file is an error naming the file and the key", "[geometry]") {
  const fs::path dir = temp_dir();
  const fs::path good = dir / "good.yaml";
  write_calibration(good.string(), sample());
  const std::string text = slurp(good);

  struct Case {
    std::string name, from, to, key;
  };
  const std::vector<Case> cases{
      {"no fx", "camera_matrix", "camera_matrixx", "camera_matrix"},
      {"width text", "image_width: 1280", "image_width: wide", "image_width"},
      {"bad format", "flatsight-calibration", "something-else", "format"},
      {"no distortion", "distortion_coefficients", "distortion_coeffs", "distortion_coefficients"},
      {"bad angle", "angle_deg: 45.", "angle_deg: 95.", "laser_plane.angle_deg"},
  };
  for (const Case& c : cases) {
    const auto pos = text.find(c.from);
    REQUIRE(pos != std::string::npos);
    std::string broken = text;
    broken.replace(pos, c.from.size(), c.to);
    const fs::path file = dir / ("broken_" + std::to_string(&c - cases.data()) + ".yaml");
    spit(file, broken);
    INFO(c.name);
    try {
      read_calibration(file.string());
      FAIL("no error for " << c.name);
    } catch (const CalibrationFileError& e) {
      const std::string what = e.what();
      INFO(what);
      CHECK(what.find(file.string()) != std::string::npos);
      CHECK(what.find("'" + c.key + "'") != std::string::npos);
    }
  }
  const fs::path garbage = dir / "garbage.yaml";
  spit(garbage, "%YAML:1.0\n---\n: [ unbalanced\n");
  CHECK_THROWS_AS(read_calibration(garbage.string()), CalibrationFileError);
}

TEST_CASE("residual statistics are mean, population std and max", "[geometry]") {
  const ResidualStats s = residual_stats({1.0, 2.0, 3.0});
  CHECK(s.count == 3);
  CHECK(s.mean == Approx(2.0));
  CHECK(s.std == Approx(std::sqrt(2.0 / 3.0)));
  CHECK(s.max == 3.0);
}
