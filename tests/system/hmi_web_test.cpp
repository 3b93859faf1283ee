// The operators' page in a real browser (Debian's chromium, headless, driven by puppeteer-core
// from hmi_web_check.mjs) against a live chain: the numbers the page shows are the
// FlatnessProfile samples this process takes from DDS, the map changes as profiles arrive, the
// history lists the strip after its tail, a reload keeps the map, an action needs the token.
// Run by hmi_web_test.sh, which installs puppeteer-core and passes its directory.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>

#include "chain_setup.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "process.hpp"

namespace fs = flatsight;
using fs::testing::Process;
using nlohmann::json;

namespace {

using fs::testing::source_dir;

struct Dds {
  Dds() {
    setenv("FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain()).c_str(), 1);
    setenv("FLATSIGHT_DDS_PROFILES", (source_dir() + "/deploy/fastdds/one_host.xml").c_str(), 1);
    std::string error;
    participant = fs::dds::Participant::create({}, &error);
    REQUIRE(participant);
  }
  std::map<std::string, std::string> env() const {
    return {{"FLATSIGHT_DOMAIN", std::getenv("FLATSIGHT_DOMAIN")},
            {"FLATSIGHT_DDS_PROFILES", std::getenv("FLATSIGHT_DDS_PROFILES")}};
  }
  std::unique_ptr<fs::dds::Participant> participant;
};

std::string node_dir() {
  const char* d = std::getenv("FLATSIGHT_PUPPETEER_DIR");
  return d != nullptr ? d : "";
}

std::string write_file(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

/// The page's URL the bridge printed, or "".
std::string page_url(Process& bridge) {
  const std::regex line("operators' page on (http://[0-9.]+:[0-9]+/)");
  for (int i = 0; i < 200; ++i) {
    std::smatch m;
    const std::string err = bridge.err();
    if (std::regex_search(err, m, line)) return m[1];
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return "";
}

/// The browser check's result: its last JSON line.
json browser_result(Process& check, double timeout_s) {
  const int rc = check.wait(timeout_s);
  INFO("hmi_web_check.mjs stderr: " << check.err());
  REQUIRE(rc == 0);
  std::istringstream in(check.out());
  std::string line, last;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '{') last = line;
  }
  REQUIRE(!last.empty());
  return json::parse(last);
}

int free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  close(fd);
  return ntohs(a.sin_port);
}

/// The text shown for `v` with `decimals` decimals stands for v (within half a unit of the last
/// digit: JS toFixed and printf may round an exact tie differently).
bool shows(const json& text, double v, int decimals) {
  if (!text.is_string()) return false;
  const std::string t = text.get<std::string>();
  char* end = nullptr;
  const double shown = std::strtod(t.c_str(), &end);
  if (end == t.c_str()) return false;
  return std::fabs(shown - v) <= 0.5 * std::pow(10.0, -decimals) + 1e-9;
}

const char* const kDefectWords[] = {"flat",          "tilt",           "wavy edge, left",     "wavy edge, right",
                                    "wavy edges, both", "centre buckle", "quarter buckle", "herringbone / mixed",
                                    "unknown (too few valid fibres)"};

}  // namespace

TEST_CASE("the operators' page shows the live chain's profiles, lists the strip after its tail, keeps its map on "
          "reload and takes recorder actions only with the token",
          "[web]") {
  REQUIRE(!node_dir().empty());
  Dds dds;
  const fs::testing::ChainFiles chain = fs::testing::prepare_chain("flatsight-web-chain", "zones: 8\n");
  const std::string token = "a-token-for-the-test-42";
  write_file(chain.dir + "/token", token + "\n");
  const std::string config = write_file(chain.dir + "/bridge.yaml",
                                        "server:\n  port: 0\n  bind: 127.0.0.1\nregisters:\n  zones: 8\n"
                                        "web:\n  enabled: true\n  port: 0\n  token_file: " + chain.dir + "/token\n"
                                        "archive:\n  path: " + chain.dir + "/archive.db\n");
  fs::dds::Reader<fs::idl::FlatnessProfilePubSubType> profiles(*dds.participant, fs::dds::kFlatnessProfilesTopic, 256);
  fs::dds::Reader<fs::idl::StripEventPubSubType> events(*dds.participant, fs::dds::kStripEventsTopic, 16);
  fs::dds::Reader<fs::idl::HealthPubSubType> health(*dds.participant, fs::dds::kHealthTopic, 256);
  fs::dds::Reader<fs::idl::RecorderCommandPubSubType> commands(*dds.participant, fs::dds::kRecorderCommandTopic, 16);
  Process bridge({fs::testing::bin("flatsight-hmi-bridge"), "--config", config, "--quiet"}, dds.env());
  Process integration({fs::testing::bin("flatsight-integration"), "--config", chain.integration_config, "--quiet"},
                      dds.env());
  Process extraction({fs::testing::bin("flatsight-extraction"), "--config", chain.extraction_config}, dds.env());
  const std::string url = page_url(bridge);
  INFO("bridge: " << bridge.err());
  REQUIRE(!url.empty());
  REQUIRE(profiles.wait_for_writers(1, std::chrono::seconds(30)));
  std::map<std::string, std::int64_t> counters;
  const auto until_links = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < until_links &&
         !(counters["integration/strip_profiles_writers"] >= 1 && counters["hmi-bridge/flatness_profiles_writers"] >= 1)) {
    while (auto h = health.pop_for(std::chrono::milliseconds(50))) {
      for (std::size_t i = 0; i < h->sample.counter_names().size(); ++i) {
        counters[h->sample.service().to_string() + "/" + h->sample.counter_names()[i].to_string()] =
            static_cast<std::int64_t>(h->sample.counter_values()[i]);
      }
    }
  }
  // The browser first, so that it sees the map from its first profile.
  Process check({"/usr/bin/node", node_dir() + "/hmi_web_check.mjs", "chain", url, token});
  const auto until_ready = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (check.out().find("READY") == std::string::npos && check.running() &&
         std::chrono::steady_clock::now() < until_ready) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  INFO("browser: " << check.err());
  REQUIRE(check.out().find("READY") != std::string::npos);
  // Speed has two readers here, the integration and the bridge: with the bridge's alone the camera
  // may start before the integration's reader has matched, and the strip's first metres then reach
  // the integration without a speed (a shorter strip, fewer profiles).
  Process acquisition({fs::testing::bin("flatsight-acquisition"), "--config", chain.acquisition_config,
                       "--wait-for-readers", "30", "--speed-readers", "2"},
                      dds.env());
  std::map<std::uint32_t, fs::idl::FlatnessProfile> published;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(110);
  while (check.running() && std::chrono::steady_clock::now() < until) {
    if (auto s = profiles.pop_for(std::chrono::milliseconds(50))) published[s->sample.interval()] = s->sample;
  }
  while (auto s = profiles.pop_for(std::chrono::milliseconds(0))) published[s->sample.interval()] = s->sample;
  const json r = browser_result(check, 30);
  // What DDS carried and what the page saw when, first: the profiles' numbers follow (and are long).
  std::ostringstream carried;
  for (const auto& [k, s] : published) {
    carried << " " << k << " [" << s.start_m() << ", " << s.end_m() << "] flags " << s.quality_flags() << ";";
  }
  INFO("published (" << published.size() << "):" << carried.str());
  INFO("page: seen (ms, interval, rows) " << r.value("seen", json::array()).dump() << ", loop " << r.value("loop_ms", -1)
                                          << " ms, reconnects " << r.value("reconnects", -1) << ", snapshots "
                                          << r.value("snapshots", -1));
  INFO("browser: " << r.dump().substr(0, 4000));
  REQUIRE(!r.contains("error"));
  CHECK(r["page_errors"].empty());

  // The numbers on the page are the samples on DDS.
  // Every profile of the strip was shown (the page was open before the strip's head).
  REQUIRE(r["profiles"].size() >= 3);
  CHECK(r["profiles"].size() == published.size());
  int compared = 0;
  for (const auto& p : r["profiles"]) {
    const auto interval = p["interval"].get<std::uint32_t>();
    INFO("interval " << interval);
    REQUIRE(published.count(interval) == 1);
    const fs::idl::FlatnessProfile& s = published[interval];
    CHECK(p["strip_id"] == s.strip_id().to_string());
    CHECK(p["exact"]["max_iunits"].get<double>() == static_cast<double>(s.max_iunits()));
    CHECK(shows(p["max"], s.max_iunits(), 1));
    CHECK(p["defect"] == kDefectWords[static_cast<int>(s.defect())]);
    REQUIRE(p["zones"].size() == s.zone_iunits().size());
    for (std::size_t z = 0; z < s.zone_iunits().size(); ++z) {
      CHECK(p["exact"]["zone_iunits"][z].get<double>() == static_cast<double>(s.zone_iunits()[z]));
      CHECK(shows(p["zones"][z], s.zone_iunits()[z], 1));
    }
    REQUIRE(p["fibres"].size() == s.iunits().size());
    for (std::size_t j = 0; j < s.iunits().size(); ++j) {
      if (s.fibre_valid()[j] != 0) {
        CHECK(p["exact"]["iunits"][j].get<double>() == static_cast<double>(s.iunits()[j]));
        CHECK(shows(p["fibres"][j], s.iunits()[j], 2));
      } else {
        CHECK(p["exact"]["iunits"][j].is_null());
        CHECK(p["fibres"][j] == "invalid");
      }
    }
    ++compared;
  }
  CHECK(compared == static_cast<int>(r["profiles"].size()));
  // The map changed as profiles arrived; a second browser got them too.
  CHECK(r["distinct_maps"].get<int>() >= 3);
  // After the first profile, the live panels change their texts in place: no node added for the
  // profiles that followed (a new node per fibre and profile made the renderer grow).
  CHECK(r["live_nodes_added"]["profiles"].get<int>() >= 3);
  CHECK(r["live_nodes_added"]["nodes"].get<int>() == 0);
  CHECK(r["second_page_rows"].get<int>() >= static_cast<int>(r["profiles"].size()));
  // The history lists the strip once its tail is in; a reload draws the same map.
  CHECK(r["history_listed"] == true);
  CHECK(r["rows_after"] == r["rows_before"]);
  CHECK(r["reload_same_map"] == true);
  // Actions: the buttons are there (a token is configured) but nothing passes without it.
  CHECK(r["buttons_visible"] == true);
  CHECK(r["action_without_token"] == 403);
  CHECK(r["action_wrong_token"] == 403);
  CHECK(r["action_with_token"] == 202);
  std::vector<fs::idl::RecorderCommand> got;
  const auto until_cmd = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (got.empty() && std::chrono::steady_clock::now() < until_cmd) {
    if (auto c = commands.pop_for(std::chrono::milliseconds(50))) got.push_back(c->sample);
  }
  REQUIRE(got.size() == 1);
  CHECK(got[0].action() == fs::idl::RecorderAction::STOP_RECORDING);
  CHECK(got[0].origin().to_string().rfind("operator 127.0.0.1:", 0) == 0);

  // The archive holds the strip, as `flatsight archive` reads it.
  acquisition.signal(SIGTERM);
  extraction.signal(SIGTERM);
  integration.signal(SIGTERM);
  bridge.signal(SIGTERM);
  CHECK(bridge.wait(20) == 0);
  Process list({fs::testing::bin("flatsight"), "archive", "list", "--db", chain.dir + "/archive.db"});
  REQUIRE(list.wait(20) == 0);
  CHECK(list.out().find(r["strip_id"].get<std::string>()) != std::string::npos);
  Process exported({fs::testing::bin("flatsight"), "archive", "export", r["strip_id"].get<std::string>(), "--db",
                    chain.dir + "/archive.db", "--csv", chain.dir + "/export.csv"});
  REQUIRE(exported.wait(20) == 0);
  // The same rows as the integration's own profiles.csv of the strip; its I-units and steepness
  // are the integration's doubles, the archive's the float values the DDS samples carry.
  std::ifstream a(chain.dir + "/export.csv"), b(chain.dir + "/strips/" + r["strip_id"].get<std::string>() + "/profiles.csv");
  std::string la, lb;
  int rows = 0;
  while (std::getline(b, lb)) {
    REQUIRE(std::getline(a, la));
    INFO("archive: " << la << "\nintegration: " << lb);
    if (rows++ == 0) {
      CHECK(la == lb);
      continue;
    }
    std::vector<std::string> fa, fb;
    std::stringstream ia(la), ib(lb);
    for (std::string f; std::getline(ia, f, ',');) fa.push_back(f);
    for (std::string f; std::getline(ib, f, ',');) fb.push_back(f);
    if (la.back() == ',') fa.push_back("");
    if (lb.back() == ',') fb.push_back("");
    REQUIRE(fa.size() == 6);
    REQUIRE(fb.size() == 6);
    for (int k = 0; k < 4; ++k) CHECK(fa[k] == fb[k]);  // interval, start_m, end_m, fibre
    for (int k = 4; k < 6; ++k) {
      CHECK(fa[k].empty() == fb[k].empty());
      // Within a float's precision (the integration's 9 digits of a double, rounded to float,
      // may land one float step from the float the integration published).
      if (!fb[k].empty()) CHECK(std::fabs(std::stod(fa[k]) - std::stod(fb[k])) <= 2e-7 * std::max(1.0, std::fabs(std::stod(fb[k]))));
    }
  }
  CHECK(!std::getline(a, la));
  CHECK(rows > 100);
}

TEST_CASE("a read-only page hides the recorder buttons, refuses actions, and reconnects by itself after the bridge "
          "restarts",
          "[web]") {
  REQUIRE(!node_dir().empty());
  Dds dds;
  const std::string dir = fs::testing::temp_dir("flatsight-web-basic");
  const int port = free_port();
  const std::string config = write_file(dir + "/bridge.yaml", "server:\n  port: 0\n  bind: 127.0.0.1\nweb:\n"
                                                              "  enabled: true\n  port: " + std::to_string(port) + "\n");
  auto bridge = std::make_unique<Process>(
      std::vector<std::string>{fs::testing::bin("flatsight-hmi-bridge"), "--config", config, "--quiet"}, dds.env());
  const std::string url = page_url(*bridge);
  REQUIRE(!url.empty());
  Process check({"/usr/bin/node", node_dir() + "/hmi_web_check.mjs", "basic", url});
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(40);
  while (check.out().find("READY") == std::string::npos && check.running() && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  REQUIRE(check.out().find("READY") != std::string::npos);
  bridge->signal(SIGTERM);
  REQUIRE(bridge->wait(20) == 0);
  std::this_thread::sleep_for(std::chrono::seconds(2));
  bridge = std::make_unique<Process>(
      std::vector<std::string>{fs::testing::bin("flatsight-hmi-bridge"), "--config", config, "--quiet"}, dds.env());
  REQUIRE(page_url(*bridge) == url);
  const json r = browser_result(check, 60);
  INFO("browser: " << r.dump());
  REQUIRE(!r.contains("error"));
  CHECK(r["page_errors"].empty());
  CHECK(r["buttons_visible"] == false);
  CHECK(r["action_without_token"] == 403);
  CHECK(r["action_any_token"] == 403);
  CHECK(r["saw_disconnect"] == true);
  CHECK(r["reconnected"] == true);
}
