// `flatsight calibrate` as a user runs it: exit codes, --json fields, one-line errors naming the
// file. Images are rendered by the calibration-target renderer for a small (640x512) camera so that
// the test stays fast.
#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flatsight/sim/calibration_targets.hpp"

using namespace flatsight;
namespace fs = std::filesystem;

namespace {

struct Run {
  int code = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const fs::path& work_dir() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / ("flatsight_cli_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

Run run_cli(const std::string& args) {
  const char* bin = std::getenv("FLATSIGHT_BIN_DIR");
  REQUIRE(bin != nullptr);
  const fs::path exe = fs::path(bin) / "flatsight";
  REQUIRE(fs::exists(exe));
  const fs::path out = work_dir() / "stdout.txt", err = work_dir() / "stderr.txt";
  const std::string cmd = "cd '" + work_dir().string() + "' && '" + exe.string() + "' " + args +
                          " >'" + out.string() + "' 2>'" + err.string() + "'";
  const int status = std::system(cmd.c_str());
  Run r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

const geometry::CameraModel& camera() {
  static const geometry::CameraModel cam = [] {
    geometry::InstallationParams p;
    p.image_width_px = 640;
    p.image_height_px = 512;
    p.principal_offset_col_px = 3.0;
    p.distortion = {-0.1, 0.04, 0.0, 0.0, 0.0};
    return geometry::make_installation(p);
  }();
  return cam;
}

/// Renders the image sets once: intr/board_K.png, laser/sheet_K.png.
struct Images {
  std::vector<std::string> boards, sheets;
  std::vector<double> xs;
};

const Images& images() {
  static const Images im = [] {
    Images out;
    fs::create_directories(work_dir() / "intr");
    fs::create_directories(work_dir() / "laser");
    const sim::TargetRenderer r(camera());
    sim::CheckerboardSpec board;  // 12 x 17 squares of 60 mm
    const auto poses = sim::checkerboard_poses(camera(), board, 6, 11);
    for (std::size_t k = 0; k < poses.size(); ++k) {
      sim::TargetImageOptions o;
      o.seed = k + 1;
      out.boards.push_back("intr/board_" + std::to_string(k) + ".png");
      cv::imwrite((work_dir() / out.boards.back()).string(), r.render_checkerboard(board, poses[k], o).image);
    }
    sim::RhombusPatternSpec sheet;
    sheet.pitch_mm = 80.0;  // larger rhombuses for the coarser camera
    sheet.diag_u_mm = sheet.diag_v_mm = 48.0;
    out.xs = sim::rhombus_sheet_positions(sheet, 900.0, 3);  // upper rows appear wider
    for (std::size_t k = 0; k < out.xs.size(); ++k) {
      sim::TargetImageOptions o;
      o.seed = 50 + k;
      out.sheets.push_back("laser/sheet_" + std::to_string(k) + ".png");
      cv::imwrite((work_dir() / out.sheets.back()).string(),
                  r.render_rhombus_in_laser_plane(sheet, out.xs[k], 20.0, o).image);
    }
    return out;
  }();
  return im;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += " " + x;
  return s;
}

std::string x_list() {
  std::string s;
  for (double x : images().xs) s += (s.empty() ? "" : ",") + std::to_string(x);
  return s;
}

const std::string kIntrinsic = "calibrate intrinsic --board chessboard --cols 16 --rows 11 --square-mm 60";
const std::string kLaser = "calibrate laser-plane --pattern rhombus --cols 13 --rows 4 --pitch-mm 80 --z-mm 20";

/// intr.yaml from the rendered boards, made once.
void intrinsic_file() {
  static const bool made = run_cli(kIntrinsic + " --out intr.yaml" + join(images().boards)).code == 0;
  REQUIRE(made);
}

}  // namespace

TEST_CASE("calibrate intrinsic prints the required JSON fields and writes the file", "[geometry][cli]") {
  const Run r = run_cli(kIntrinsic + " --json --out intr.yaml" + join(images().boards));
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"rms_px", "views_used", "views_rejected", "fx", "fy", "cx", "cy"})
    CHECK(j.contains(key));
  CHECK(j["views_used"] == 6);
  CHECK(std::abs(j["fx"].get<double>() / camera().intrinsics().fx - 1.0) < 0.002);
  CHECK(fs::exists(work_dir() / "intr.yaml"));
  // Progress went to stderr, one line per image.
  CHECK(r.err.find("[6/6]") != std::string::npos);
}

TEST_CASE("calibrate laser-plane reports px and mm statistics", "[geometry][cli]") {
  intrinsic_file();
  const Run r = run_cli(kLaser + " --camera intr.yaml --json --x-mm=" + x_list() + " --out cal.yaml" +
                          join(images().sheets));
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["points"] == 3 * 52);
  CHECK(j["px"]["mean"].get<double>() <= 0.08);
  CHECK(j["mm"]["mean"].get<double>() <= 0.12 * 1.6);  // this camera's pixels are 1.6x larger
  CHECK(j["px"].contains("std"));
  CHECK(j["mm"].contains("max"));
  const std::string file = slurp(work_dir() / "cal.yaml");
  CHECK(file.find("has_laser_plane: 1") != std::string::npos);
}

TEST_CASE("calibrate reports each bad input on one line with a non-zero exit", "[geometry][cli]") {
  images();
  SECTION("a missing camera file names the file") {
    const Run r = run_cli(kLaser + " --camera missing.yaml --x-mm=" + x_list() + " --out o.yaml" +
                            join(images().sheets));
    CHECK(r.code != 0);
    CHECK(r.err.find("missing.yaml") != std::string::npos);
  }
  SECTION("a malformed camera file names the file and the key") {
    std::ofstream(work_dir() / "bad.yaml") << "%YAML:1.0\n---\nformat: flatsight-calibration\n"
                                              "format_version: 1\ndate_utc: \"x\"\nimage_width: 640\n";
    const Run r = run_cli(kLaser + " --camera bad.yaml --x-mm=" + x_list() + " --out o.yaml" +
                            join(images().sheets));
    CHECK(r.code != 0);
    CHECK(r.err.find("bad.yaml: key 'image_height'") != std::string::npos);
  }
  SECTION("images without a board are listed, and too few views is an error") {
    const Run r = run_cli(kIntrinsic + " --out o.yaml " + images().boards[0] + " " +
                            images().sheets[0] + " " + images().sheets[1]);
    CHECK(r.code != 0);
    CHECK(r.err.find(images().sheets[0] + ": board of 16x11 inner corners not found") !=
          std::string::npos);
    CHECK(r.err.find("too few usable views") != std::string::npos);
  }
  SECTION("views of different sizes are an error naming both") {
    const cv::Mat big = cv::imread((work_dir() / images().boards[1]).string(), cv::IMREAD_UNCHANGED);
    cv::Mat resized;
    cv::resize(big, resized, cv::Size(), 1.25, 1.25, cv::INTER_LINEAR);
    cv::imwrite((work_dir() / "intr" / "bigger.png").string(), resized);
    const Run r = run_cli(kIntrinsic + " --out o.yaml" + join(images().boards) + " intr/bigger.png");
    CHECK(r.code != 0);
    CHECK(r.err.find("different sizes") != std::string::npos);
    CHECK(r.err.find("intr/bigger.png") != std::string::npos);
  }
  SECTION("a degenerate set (the same view repeated) is an error") {
    const std::string b = images().boards[2];
    const Run r = run_cli(kIntrinsic + " --out o.yaml " + b + " " + b + " " + b);
    CHECK(r.code != 0);
    CHECK(r.err.find("degenerate") != std::string::npos);
  }
  SECTION("laser-plane images of another size than the camera file are an error naming the image") {
    intrinsic_file();
    const cv::Mat sheet = cv::imread((work_dir() / images().sheets[0]).string(), cv::IMREAD_UNCHANGED);
    cv::Mat resized;
    cv::resize(sheet, resized, cv::Size(), 1.25, 1.25, cv::INTER_LINEAR);
    cv::imwrite((work_dir() / "laser" / "bigger.png").string(), resized);
    const Run r = run_cli(kLaser + " --camera intr.yaml --x-mm=0 --out o.yaml laser/bigger.png");
    CHECK(r.code != 0);
    CHECK(r.err.find("laser/bigger.png") != std::string::npos);
  }
  SECTION("positions that do not match the images are a usage error") {
    intrinsic_file();
    const Run r = run_cli(kLaser + " --camera intr.yaml --x-mm=1,2 --out o.yaml" + join(images().sheets));
    CHECK(r.code == 2);
    CHECK(r.err.find("--x-mm") != std::string::npos);
  }
}
