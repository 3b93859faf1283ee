// CSV files of the offline tools, the flatness map, and the offline path giving the same profiles
// as the streaming calls.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "flatsight/flatness/integration.hpp"
#include "flatsight/flatness/map.hpp"

using namespace flatsight::flatness;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir() {
  const fs::path d = fs::temp_directory_path() / ("flatsight_map_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

void write_file(const fs::path& p, const std::string& text) {
  std::ofstream f(p);
  f << text;
}

// A 4-fibre heights CSV of a strip at 1 m/s, 50 fps, `metres` long, fibre 3 wavy (1 m waves).
std::string heights_csv(double metres) {
  std::ostringstream os;
  os << "stamp_ns,speed_mps,h_0,h_1,h_2,h_3\n";
  const int frames = static_cast<int>(metres * 50.0) + 1;
  for (int i = 0; i < frames; ++i) {
    const double s = i / 50.0;
    os << (1'000'000'000LL + i * 20'000'000LL) << ",1.0,1.5,1.5," << (i == 7 ? "" : "1.5") << ","
       << 1.5 + 3.0 * std::sin(2.0 * M_PI * s) << "\n";
  }
  return os.str();
}

}  // namespace

TEST_CASE("a heights CSV with a bad value is refused naming the file, line and column", "[flatness]") {
  const fs::path d = temp_dir();
  HeightsTable t;
  std::string error;
  write_file(d / "bad_value.csv", "stamp_ns,speed_mps,h_0,h_1\n1,1.0,0.5,0.5\n2,1.0,0.5,abc\n");
  CHECK_FALSE(read_heights_csv((d / "bad_value.csv").string(), t, &error));
  CHECK(error.find("bad_value.csv:3:4:") != std::string::npos);
  CHECK(error.find("h_1") != std::string::npos);

  write_file(d / "bad_stamp.csv", "stamp_ns,speed_mps,h_0\n1.5,1.0,0.5\n");
  CHECK_FALSE(read_heights_csv((d / "bad_stamp.csv").string(), t, &error));
  CHECK(error.find("bad_stamp.csv:2:1:") != std::string::npos);

  write_file(d / "short_row.csv", "stamp_ns,speed_mps,h_0,h_1\n1,1.0,0.5\n");
  CHECK_FALSE(read_heights_csv((d / "short_row.csv").string(), t, &error));
  CHECK(error.find("short_row.csv:2:") != std::string::npos);
  CHECK(error.find("expected 4 fields") != std::string::npos);

  write_file(d / "bad_header.csv", "stamp_ns,speed_mps,h_0,h_2\n");
  CHECK_FALSE(read_heights_csv((d / "bad_header.csv").string(), t, &error));
  CHECK(error.find("bad_header.csv:1:4:") != std::string::npos);

  CHECK_FALSE(read_heights_csv((d / "absent.csv").string(), t, &error));
  CHECK(error.find("absent.csv") != std::string::npos);
  fs::remove_all(d);
}

TEST_CASE("empty fields and nan in a heights CSV are missing values, not errors", "[flatness]") {
  const fs::path d = temp_dir();
  write_file(d / "gaps.csv", "stamp_ns,speed_mps,h_0,h_1\n1,,0.5,nan\n2,1.0,,0.25\n");
  HeightsTable t;
  std::string error;
  REQUIRE(read_heights_csv((d / "gaps.csv").string(), t, &error));
  REQUIRE(t.rows.size() == 2);
  CHECK(t.fibre_count == 2);
  CHECK(std::isnan(t.rows[0].speed_mps));
  CHECK(t.rows[0].valid == std::vector<std::uint8_t>{1, 0});
  CHECK(t.rows[1].valid == std::vector<std::uint8_t>{0, 1});
  CHECK(t.rows[1].heights_mm[1] == 0.25);
  fs::remove_all(d);
}

TEST_CASE("profiles written to CSV read back as the same map", "[flatness]") {
  const fs::path d = temp_dir();
  write_file(d / "h.csv", heights_csv(6.01));
  HeightsTable t;
  std::string error;
  REQUIRE(read_heights_csv((d / "h.csv").string(), t, &error));
  IntegrationParams params;
  params.fibre_count = t.fibre_count;
  params.overlap = 0.5;
  FlatnessIntegrator integ(params);
  integ.begin_strip("S7");
  std::vector<FlatnessProfile> profiles;
  FlatnessMap direct;
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    integ.add_speed(t.rows[i].stamp_ns, t.rows[i].speed_mps);
    integ.add_frame(i, t.rows[i].stamp_ns, t.rows[i].heights_mm, t.rows[i].valid);
    FlatnessProfile p;
    while (integ.pop_profile(p)) {
      REQUIRE(append_to_map(p, direct));
      profiles.push_back(p);
    }
  }
  REQUIRE(profiles.size() == 5);
  CHECK(direct.strip_id == "S7");
  {
    std::ofstream out(d / "p.csv");
    write_profiles_csv_header(out);
    for (const auto& p : profiles) write_profiles_csv_rows(out, p);
  }
  FlatnessMap back;
  REQUIRE(read_profiles_csv((d / "p.csv").string(), back, &error));
  CHECK(back.fibre_count == 4);
  REQUIRE(back.rows() == 5);
  CHECK(back.start_m == direct.start_m);
  CHECK(back.end_m == direct.end_m);
  CHECK(back.valid == direct.valid);
  // 9 significant digits in the file.
  for (std::size_t k = 0; k < back.iunits.size(); ++k) CHECK(back.iunits[k] == Approx(direct.iunits[k]).margin(1e-6));
  // Fibre 3's 6 mm peak-to-peak, 1 m waves: (pi 0.006 / 2)^2 1e5 = 8.88 I-units over the flat
  // fibres; against the mean of the 4 fibres (the default reference) that is 3/4 of it. 1 %:
  // chords at 2 cm per frame (0.13 %) and float rounding of the CSV.
  const double closed = std::pow(M_PI * 0.006 / 2.0, 2) * 1e5;
  CHECK(direct.iunits[3] == Approx(0.75 * closed).epsilon(0.01));
  CHECK(direct.iunits[0] == Approx(-0.25 * closed).epsilon(0.01));

  REQUIRE(render_map_png(back, MapRenderParams{}, (d / "m.png").string(), &error));
  CHECK(fs::file_size(d / "m.png") > 1000);
  FlatnessMap empty;
  CHECK_FALSE(render_map_png(empty, MapRenderParams{}, (d / "e.png").string(), &error));
  fs::remove_all(d);
}

TEST_CASE("a profiles CSV with a fibre out of order is refused naming the line", "[flatness]") {
  const fs::path d = temp_dir();
  write_file(d / "p.csv", "interval,start_m,end_m,fibre,iunits,steepness_pct\n0,0,2,0,1,0\n0,0,2,2,1,0\n");
  FlatnessMap m;
  std::string error;
  CHECK_FALSE(read_profiles_csv((d / "p.csv").string(), m, &error));
  CHECK(error.find("p.csv:3:4:") != std::string::npos);
  fs::remove_all(d);
}

TEST_CASE("the flatsight flatness and map verbs run end to end and report bad input", "[flatness][cli]") {
  const char* bin_dir = std::getenv("FLATSIGHT_BIN_DIR");
  const fs::path exe = bin_dir != nullptr ? fs::path(bin_dir) / "flatsight" : fs::path();
  if (exe.empty() || !fs::exists(exe)) {
    WARN("flatsight binary not built; skipping the command-line check");
    return;
  }
  const fs::path d = temp_dir();
  write_file(d / "h.csv", heights_csv(4.05));  // past 4 m + the 45-degree lag of 4.5 mm heights
  const std::string base = exe.string() + " flatness --heights " + (d / "h.csv").string() + " --out " +
                           (d / "p.csv").string() + " --interval-m 1 --reference shortest";
  CHECK(std::system((base + " >/dev/null 2>&1").c_str()) == 0);
  FlatnessMap m;
  std::string error;
  REQUIRE(read_profiles_csv((d / "p.csv").string(), m, &error));
  CHECK(m.rows() == 4);
  // The laser angle moves each sample to its material position (the library's laser_tan): the
  // 6 mm, 1 m waves of fibre 3 come out differently at 45 degrees than with none.
  const std::string at45 = exe.string() + " flatness --heights " + (d / "h.csv").string() + " --out " +
                           (d / "p45.csv").string() + " --interval-m 1 --reference shortest --laser-angle-deg 45";
  CHECK(std::system((at45 + " >/dev/null 2>&1").c_str()) == 0);
  FlatnessMap m45;
  REQUIRE(read_profiles_csv((d / "p45.csv").string(), m45, &error));
  REQUIRE(m45.rows() == m.rows());
  {
    IntegrationParams lp;
    lp.fibre_count = 4;
    lp.interval_m = 1.0;
    lp.reference = ReferenceFibre::kShortest;
    lp.laser_tan = 1.0;
    HeightsTable t;
    REQUIRE(read_heights_csv((d / "h.csv").string(), t, &error));
    FlatnessIntegrator integ(lp);
    integ.begin_strip("h");
    std::vector<FlatnessProfile> lib;
    for (std::size_t i = 0; i < t.rows.size(); ++i) {
      integ.add_speed(t.rows[i].stamp_ns, t.rows[i].speed_mps);
      integ.add_frame(i, t.rows[i].stamp_ns, t.rows[i].heights_mm, t.rows[i].valid);
      FlatnessProfile p;
      while (integ.pop_profile(p)) lib.push_back(p);
    }
    REQUIRE(lib.size() == m45.rows());
    // 9 significant digits in the file.
    for (std::size_t r = 0; r < lib.size(); ++r)
      CHECK(m45.iunits[r * 4 + 3] == Approx(lib[r].iunits[3]).margin(1e-6));
    CHECK(std::fabs(m45.iunits[3] - m.iunits[3]) > 1e-3);
  }
  const std::string map_cmd = exe.string() + " map " + (d / "p.csv").string() + " --png " + (d / "m.png").string();
  CHECK(std::system((map_cmd + " >/dev/null 2>&1").c_str()) == 0);
  CHECK(fs::exists(d / "m.png"));
  write_file(d / "bad.csv", "stamp_ns,speed_mps,h_0\n1,1.0,x\n");
  const std::string bad = exe.string() + " flatness --heights " + (d / "bad.csv").string() + " --out " +
                          (d / "o.csv").string() + " 2>" + (d / "err.txt").string() + " >/dev/null";
  CHECK(std::system(bad.c_str()) != 0);
  std::ifstream err(d / "err.txt");
  const std::string text((std::istreambuf_iterator<char>(err)), std::istreambuf_iterator<char>());
  CHECK(text.find("bad.csv:2:3:") != std::string::npos);
  fs::remove_all(d);
}
