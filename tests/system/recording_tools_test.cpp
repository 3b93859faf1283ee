// The off-line recording tools end to end, on recordings written by `flatsight simulate --record`
// (as the recorder writes them): recording info/check/recover on good and bad files with their
// exact messages, replay determinism and its stages agreeing, diff's figures, extract --recording.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flatsight/recording/mcap_reader.hpp"
#include "process.hpp"
#include "recording_files.hpp"

namespace fs = std::filesystem;
using flatsight::testing::Process;
using nlohmann::json;

namespace {

struct Run {
  int status = -1;
  std::string out, err;
};

Run flatsight_cli(const std::vector<std::string>& args, double timeout_s = 120) {
  std::vector<std::string> argv{flatsight::testing::bin("flatsight")};
  argv.insert(argv.end(), args.begin(), args.end());
  Process p(argv);
  Run r;
  r.status = p.wait(timeout_s);
  r.out = p.out();
  r.err = p.err();
  return r;
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_file(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary);
  out << bytes;
}

std::string scenario(const char* name) {
  return (fs::path(std::getenv("FLATSIGHT_SOURCE_DIR")) / "deploy" / "scenarios" / name).string();
}

// One recording per test process, shared by the test cases: 300 frames of the clean scenario
// (a 14 m strip: 7 intervals), every 10th frame stored RAW.
// (The directory, some 200 MB with the damaged copies, is removed when the test program exits.)
struct TempDir {
  fs::path path;
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

const fs::path& recording() {
  static const TempDir dir{flatsight::testing::temp_dir("recording_tools")};
  static const fs::path file = [] {
    const fs::path f = dir.path / "clean.mcap";
    const Run r = flatsight_cli({"simulate", "--scenario", scenario("clean.yaml"), "--frames", "300",
                                 "--record-raw-every", "10", "--record", f.string()});
    INFO(r.err);
    REQUIRE(r.status == 0);
    return f;
  }();
  return file;
}

fs::path work_dir(const std::string& name) { return recording().parent_path() / name; }

}  // namespace

TEST_CASE("recording info describes a simulated recording and check passes it", "[recording][tools]") {
  const std::string file = recording().string();
  const Run info = flatsight_cli({"recording", "info", file, "--json"});
  INFO(info.err);
  REQUIRE(info.status == 0);
  const json j = json::parse(info.out);
  CHECK(j["complete"] == true);
  CHECK(j["status"] == "ok");
  CHECK(j["frames"]["count"] == 300);
  CHECK(j["frames"]["raw"] == 30);
  CHECK(j["frames"]["zlib"] == 270);
  CHECK(j["frames"]["undecodable"] == 0);
  CHECK(j["frames"]["width"] == 1280);
  CHECK(j["frames"]["height"] == 1024);
  CHECK(j["frames"]["raw_bytes"] == 300ull * 1280 * 1024);
  const double ratio = j["frames"]["raw_bytes"].get<double>() / j["frames"]["stored_bytes"].get<double>();
  CHECK(j["frames"]["compression_ratio"].get<double>() == Approx(ratio).epsilon(1e-12));
  CHECK(j["frames"]["compression_ratio"].get<double>() > 1.5);
  // The clean scenario films at 40 frames/s.
  CHECK(j["frames"]["rate_hz"].get<double>() == Approx(40.0).epsilon(1e-6));
  REQUIRE(j["channels"].size() == 2);
  CHECK(j["channels"][0]["topic"] == "flatsight/frames");
  CHECK(j["channels"][0]["schema"] == "flatsight::idl::Frame");
  CHECK(j["channels"][0]["schema_encoding"] == "omgidl");
  CHECK(j["channels"][0]["message_encoding"] == "cdr");
  CHECK(j["channels"][1]["topic"] == "flatsight/speed");
  CHECK(j["messages"] == 300 + j["channels"][1]["messages"].get<int>());
  CHECK(j["metadata"]["flatsight.recording"]["reason"] == "command");
  CHECK(j["metadata"].contains("flatsight.calibration"));

  // The same figures as McapReader's own.
  flatsight::recording::McapReader reader;
  REQUIRE(reader.open(file).ok());
  CHECK(j["chunks"] == reader.chunks().size());
  CHECK(j["messages"] == reader.counts().message_count);

  const Run check = flatsight_cli({"recording", "check", file});
  CHECK(check.status == 0);
  CHECK(check.out.find(": ok: ") != std::string::npos);
  CHECK(check.out.find("every one of 300 frames good") != std::string::npos);
}

TEST_CASE("recording check and info name the file and the offset of bad files", "[recording][tools]") {
  const std::string good = read_file(recording());
  const fs::path dir = work_dir("bad");
  fs::create_directories(dir);
  flatsight::recording::McapReader reader;
  REQUIRE(reader.open(recording().string()).ok());
  REQUIRE(reader.chunks().size() >= 2);
  const auto chunk0 = reader.chunks()[0].offset;
  const auto chunk1 = reader.chunks()[1].offset;

  struct Case {
    const char* name;
    std::string bytes;
    std::string expected;  // a regular expression over the whole error line
  };
  std::string corrupt = good;
  corrupt[chunk0 + 1000] = static_cast<char>(corrupt[chunk0 + 1000] ^ 0x55);
  std::string future = good;
  future[5] = '1';
  const std::vector<Case> cases = {
      {"truncated.mcap", good.substr(0, chunk1 + 5000),
       "truncated.mcap: offset " + std::to_string(chunk1) +
           ": Chunk record \\(opcode 0x06\\) of [0-9]+ bytes extends past the end of the file \\([0-9]+ bytes left\\)"},
      {"corrupt.mcap", corrupt,
       "corrupt.mcap: offset " + std::to_string(chunk0) +
           ": chunk CRC mismatch \\(stored 0x[0-9a-f]{8}, computed 0x[0-9a-f]{8}\\)"},
      {"empty.mcap", "", "empty.mcap: empty file \\(0 bytes\\): not an MCAP file"},
      {"foreign.mcap", "PK\x03\x04 a zip file, not a recording", "foreign.mcap: offset 0: not an MCAP file: bad magic"},
      {"future.mcap", future,
       "future.mcap: offset 5: MCAP major version '1' is not supported \\(this reader reads version '0'\\)"},
  };
  for (const Case& c : cases) {
    INFO(c.name);
    const fs::path f = dir / c.name;
    write_file(f, c.bytes);
    const Run check = flatsight_cli({"recording", "check", f.string()});
    CHECK(check.status == 1);
    INFO(check.err);
    const std::regex line("flatsight recording check: " + std::regex_replace(dir.string(), std::regex("[.]"), "\\.") +
                          "/" + c.expected + "\n");
    CHECK(std::regex_search(check.err, line));
    const Run info = flatsight_cli({"recording", "info", f.string()});
    // A damaged MCAP file is described up to its damage; a file that is not MCAP is refused.
    const bool mcap = std::string(c.name) == "truncated.mcap" || std::string(c.name) == "corrupt.mcap";
    CHECK(info.status == (mcap ? 0 : 1));
    CHECK(info.err.find(c.name) != std::string::npos);
  }
}

TEST_CASE("recording check finds a frame whose zlib pixels are damaged inside a good chunk", "[recording][tools]") {
  const fs::path dir = work_dir("frame");
  fs::create_directories(dir);
  const fs::path f = dir / "bad_frame.mcap";
  flatsight::recording::McapWriter w;
  REQUIRE(w.open(f.string()).ok());
  const auto schema = w.add_schema("flatsight::idl::Frame", "omgidl", {});
  const auto channel = w.add_channel(schema, "flatsight/frames", "cdr");
  std::vector<std::uint8_t> bytes, zlib;
  for (std::uint64_t k = 0; k < 3; ++k) {
    flatsight::idl::Frame frame = flatsight::testing::make_test_frame(k, static_cast<std::int64_t>(k) * 25'000'000);
    REQUIRE(flatsight::recording::encode_zlib(frame.pixels(), zlib));
    if (k == 1) zlib.resize(zlib.size() / 2);  // the stream ends early
    frame.encoding(flatsight::idl::FrameEncoding::ZLIB);
    frame.pixels(zlib);
    REQUIRE(flatsight::dds::to_cdr<flatsight::idl::FramePubSubType>(frame, bytes));
    REQUIRE(w.write(channel, static_cast<std::uint32_t>(k), k, k, bytes).ok());
  }
  REQUIRE(w.close().ok());
  const Run check = flatsight_cli({"recording", "check", f.string()});
  CHECK(check.status == 1);
  INFO(check.err);
  CHECK(std::regex_search(check.err, std::regex("bad_frame\\.mcap: offset [0-9]+: frame seq 1: zlib pixels: ")));
  CHECK(check.err.find("frame seq 0") == std::string::npos);
  CHECK(check.err.find("frame seq 2") == std::string::npos);
  // info trusts the sizes and counts the frame among the zlib ones.
  const Run info = flatsight_cli({"recording", "info", f.string(), "--json"});
  REQUIRE(info.status == 0);
  CHECK(json::parse(info.out)["frames"]["zlib"] == 3);
}

TEST_CASE("recording recover keeps what precedes the damage and refuses to overwrite", "[recording][tools]") {
  const fs::path dir = work_dir("recover");
  fs::create_directories(dir);
  flatsight::recording::McapReader reader;
  REQUIRE(reader.open(recording().string()).ok());
  REQUIRE(reader.chunks().size() >= 2);
  const auto cut = reader.chunks()[1].offset + 100;
  const fs::path in = dir / "cut.mcap", out = dir / "whole.mcap";
  write_file(in, read_file(recording()).substr(0, cut));

  const Run r = flatsight_cli({"recording", "recover", in.string(), out.string()});
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(r.out.find("damage begins at offset " + std::to_string(reader.chunks()[1].offset) + " (truncated)") !=
        std::string::npos);
  const std::string kept = "kept " + std::to_string(reader.chunks()[0].message_count) + " messages from 1 chunks";
  CHECK(r.out.find(kept) != std::string::npos);
  const Run check = flatsight_cli({"recording", "check", out.string()});
  CHECK(check.status == 0);

  const Run again = flatsight_cli({"recording", "recover", in.string(), out.string()});
  CHECK(again.status == 2);
  CHECK(again.err == "flatsight recording recover: " + out.string() + ": exists; give --force to overwrite it\n");
  CHECK(flatsight_cli({"recording", "recover", in.string(), out.string(), "--force"}).status == 0);
  const Run same = flatsight_cli({"recording", "recover", in.string(), in.string(), "--force"});
  CHECK(same.status == 2);
  CHECK(same.err == "flatsight recording recover: " + in.string() + ": OUT is the input file; give another name\n");
  CHECK(read_file(in).size() == cut);
}

TEST_CASE("replay is deterministic and its stages agree bit for bit", "[recording][tools][replay]") {
  const fs::path a = work_dir("replay_a"), b = work_dir("replay_b"), c = work_dir("replay_c"),
                 d = work_dir("replay_d");
  const fs::path stage = work_dir("strip_profiles.mcap");
  const Run ra = flatsight_cli({"replay", recording().string(), "--out", a.string(), "--json", "--strip-profiles-out",
                                stage.string()});
  INFO(ra.err);
  REQUIRE(ra.status == 0);
  const json j = json::parse(ra.out);
  CHECK(j["frames"] == 300);
  CHECK(j["frames_unusable"] == 0);
  CHECK(j["from"] == "frames");
  CHECK(j["calibration"].get<std::string>().find("the recording's flatsight.calibration") == 0);
  REQUIRE(j["strips"].size() == 1);
  CHECK(j["strips"][0]["strip_id"] == "strip-1");
  CHECK(j["flatness_profiles"] == 7);
  CHECK(ra.err.find("extraction configuration: the built-in defaults") != std::string::npos);

  const Run rb = flatsight_cli({"replay", recording().string(), "--out", b.string()});
  REQUIRE(rb.status == 0);
  // The extraction stage's strip profiles, integrated by `flatsight integrate` and replayed.
  const Run rc = flatsight_cli({"integrate", "--recording", stage.string(), "--out", c.string(), "--quiet"});
  INFO(rc.err);
  REQUIRE(rc.status == 0);
  const Run rd = flatsight_cli({"replay", stage.string(), "--out", d.string()});
  REQUIRE(rd.status == 0);
  CHECK(rd.err.find("from strip profiles") != std::string::npos);

  const std::string csv = read_file(a / "strip-1" / "profiles.csv");
  const std::string png = read_file(a / "strip-1" / "map.png");
  CHECK(std::count(csv.begin(), csv.end(), '\n') == 1 + 7 * 200);
  for (const fs::path& other : {b, c, d}) {
    INFO(other.string());
    CHECK(read_file(other / "strip-1" / "profiles.csv") == csv);
    CHECK(read_file(other / "strip-1" / "map.png") == png);
  }
  CHECK(flatsight_cli({"diff", a.string(), b.string()}).status == 0);
}

TEST_CASE("diff reports identical runs and the figures of changed ones", "[recording][tools][diff]") {
  const fs::path a = work_dir("diff_a"), dir = work_dir("diff");
  fs::create_directories(dir);
  REQUIRE(flatsight_cli({"replay", recording().string(), "--out", a.string()}).status == 0);
  const fs::path csv = a / "strip-1" / "profiles.csv";

  const Run same = flatsight_cli({"diff", csv.string(), csv.string(), "--json"});
  CHECK(same.status == 0);
  CHECK(json::parse(same.out)["max_abs_iunits"] == 0.0);

  // B: interval 3, fibre 50 raised by 0.5 I; interval 6 left out.
  std::istringstream in(read_file(csv));
  std::ostringstream changed;
  std::string line;
  double original = 0.0;
  while (std::getline(in, line)) {
    if (line.rfind("6,", 0) == 0) continue;
    if (line.rfind("3,", 0) == 0) {
      std::vector<std::string> cells;
      std::stringstream ss(line);
      std::string cell;
      while (std::getline(ss, cell, ',')) cells.push_back(cell);
      if (cells.size() >= 5 && cells[3] == "50") {
        original = std::stod(cells[4]);
        char buf[64];
        std::snprintf(buf, sizeof(buf), "%.9g", original + 0.5);
        cells[4] = buf;
        line.clear();
        for (std::size_t i = 0; i < cells.size(); ++i) line += (i ? "," : "") + cells[i];
        if (cells.size() == 5) line += ",";
      }
    }
    changed << line << '\n';
  }
  const fs::path b = dir / "changed.csv";
  write_file(b, changed.str());
  const fs::path png = dir / "difference.png";
  const Run diff = flatsight_cli({"diff", csv.string(), b.string(), "--json", "--png", png.string()});
  INFO(diff.err);
  CHECK(diff.status == 1);
  const json j = json::parse(diff.out);
  CHECK(j["identical"] == false);
  CHECK(j["max_abs_iunits"].get<double>() == Approx(0.5).margin(1e-6));
  const json& strip = j["strips"][0];
  CHECK(strip["intervals_only_in_a"] == json::array({6}));
  REQUIRE(strip["intervals"].size() == 6);
  CHECK(strip["intervals"][3]["max_abs_iunits"].get<double>() == Approx(0.5).margin(1e-6));
  CHECK(strip["intervals"][3]["mean_abs_iunits"].get<double>() == Approx(0.5 / 200).margin(1e-8));
  CHECK(strip["intervals"][2]["max_abs_iunits"] == 0.0);
  CHECK(fs::file_size(png) > 1000);

  const Run text = flatsight_cli({"diff", csv.string(), b.string()});
  CHECK(text.out.find("  interval 6 only in A\n") != std::string::npos);
  CHECK(text.out.find("different: max |delta| 0.5") != std::string::npos);

  const Run bad = flatsight_cli({"diff", csv.string(), (dir / "missing").string()});
  CHECK(bad.status == 2);
  CHECK(bad.err.find("missing: neither a profiles.csv nor a directory") != std::string::npos);
}

TEST_CASE("extract --recording draws the stripe found on recorded frames", "[recording][tools][extract]") {
  const fs::path dir = work_dir("overlays");
  const Run r = flatsight_cli({"extract", "--recording", recording().string(), "--frames", "100:103", "--overlay",
                               dir.string()});
  INFO(r.err);
  REQUIRE(r.status == 0);
  for (const char* f : {"frame_000100.png", "frame_000101.png", "frame_000102.png"}) {
    INFO(f);
    CHECK(fs::file_size(dir / f) > 1000);
  }
  CHECK_FALSE(fs::exists(dir / "frame_000103.png"));
  // A point per column of the stripe (the strip is under the laser at frame 100).
  CHECK(r.out.find(recording().string() + "#101,640,") != std::string::npos);
  const Run bad = flatsight_cli({"extract", "--recording", recording().string(), "--frames", "5"});
  CHECK(bad.status == 2);
  CHECK(bad.err.find("--frames 5: expected FIRST:END") != std::string::npos);
}
