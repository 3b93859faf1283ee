// `flatsight simulate` end to end: the files it writes, and that the truth files match the frames.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>

#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/scenario.hpp"

namespace fs = std::filesystem;
using namespace flatsight;

namespace {

std::string flatsight_bin() {
  const char* dir = std::getenv("FLATSIGHT_BIN_DIR");
  if (dir == nullptr) return {};
  const fs::path p = fs::path(dir) / "flatsight";
  return fs::exists(p) ? p.string() : std::string();
}

std::vector<std::vector<std::string>> read_csv(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

}  // namespace

TEST_CASE("flatsight simulate writes frames and truth files that match each other", "[sim][tool]") {
  const std::string bin = flatsight_bin();
  if (bin.empty()) {
    WARN("flatsight binary not built (FLATSIGHT_BIN_DIR/flatsight): skipped");
    return;
  }
  const char* src = std::getenv("FLATSIGHT_SOURCE_DIR");
  REQUIRE(src != nullptr);
  const fs::path scenario = fs::path(src) / "deploy" / "scenarios" / "head_tail.yaml";
  const fs::path out = fs::temp_directory_path() / ("flatsight_simulate_test_" + std::to_string(::getpid()));
  fs::remove_all(out);
  const std::string cmd = bin + " simulate --scenario " + scenario.string() + " --frames 45 --seed 9 --out " +
                          out.string() + " 2>/dev/null";
  REQUIRE(std::system(cmd.c_str()) == 0);

  for (const char* f : {"frames/000000.png", "frames/000044.png", "truth/stripe.csv", "truth/fibres.csv",
                        "speed.csv", "calibration.yaml", "scenario.yaml", "truth/frames.csv"}) {
    INFO(f);
    CHECK(fs::exists(out / f));
  }
  CHECK_FALSE(fs::exists(out / "frames/000045.png"));

  // scenario.yaml is complete and gives the same emulator; calibration.yaml is its camera.
  const sim::ScenarioLoad load = sim::load_scenario_file((out / "scenario.yaml").string());
  REQUIRE(load.ok());
  CHECK(load.scenario.seed == 9);
  const sim::StripEmulator emu(load.scenario, load.scenario.seed);
  const geometry::CalibrationData cal = geometry::read_calibration((out / "calibration.yaml").string());
  CHECK(cal.has_laser_plane);
  CHECK(cal.model.intrinsics().fx == Approx(emu.camera().intrinsics().fx).epsilon(1e-12));

  // Frame 30 (the head has arrived): PNG identical to a fresh rendering; stripe.csv rows are the
  // truth of that rendering, and the centre of mass of the PNG sits on them.
  const auto frames = read_csv(out / "truth" / "frames.csv");
  REQUIRE(frames.size() == 46);
  const double t30 = std::stoll(frames[31][1]) * 1e-9;
  const sim::EmulatedFrame f = emu.render_at(t30);
  const cv::Mat png = cv::imread((out / "frames" / "000030.png").string(), cv::IMREAD_UNCHANGED);
  REQUIRE(png.type() == f.image.type());
  CHECK(cv::norm(png, f.image, cv::NORM_INF) == 0.0);
  int rows30 = 0;
  const double black = std::lround(load.scenario.camera.black_level * 255);
  for (const auto& r : read_csv(out / "truth" / "stripe.csv")) {
    if (r.size() != 3 || r[0] != "30") continue;
    const int c = std::stoi(r[1]);
    const double row = std::stod(r[2]);
    CHECK(row == Approx(f.truth.row[c]).margin(1e-6));  // written with 6 decimals
    double s = 0, sr = 0;
    for (int y = static_cast<int>(row) - 5; y <= static_cast<int>(row) + 5; ++y) {
      const double v = png.at<std::uint8_t>(y, c) - black;
      if (v > 0) { s += v; sr += v * y; }
    }
    CHECK(sr / s == Approx(row).margin(0.05));  // clean 8-bit image, see emulator_test
    ++rows30;
  }
  CHECK(rows30 == png.cols);

  // Velocimeter samples at 100 Hz over the run; fibres of the intervals passed by the last frame.
  const auto speed = read_csv(out / "speed.csv");
  CHECK(speed.front() == std::vector<std::string>{"stamp_ns", "speed_mps", "true_speed_mps"});
  CHECK(speed.size() == 1 + static_cast<std::size_t>(std::floor(std::stoll(frames.back()[1]) * 1e-9 * 100 + 1e-9)) + 1);
  const auto fibres = read_csv(out / "truth" / "fibres.csv");
  CHECK(fibres.front() == std::vector<std::string>{"interval", "fibre", "x_mm", "iunits"});
  CHECK((fibres.size() - 1) % 200 == 0);
  fs::remove_all(out);
}
