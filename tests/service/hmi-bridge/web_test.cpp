// The web role's library without DDS: the coil archive (SQLite), the live hub's fan-out, and the
// HTTP server's refusals (token, path traversal, malformed requests) over real sockets.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "archive.hpp"
#include "live_hub.hpp"
#include "web_server.hpp"

namespace br = flatsight::bridge;
namespace fl = flatsight::flatness;
using nlohmann::json;

namespace {

std::string temp_dir() {
  char name[] = "/tmp/flatsight-web-test-XXXXXX";
  REQUIRE(mkdtemp(name) != nullptr);
  return name;
}

fl::FlatnessProfile profile(const std::string& strip, std::uint32_t interval, std::int64_t stamp_ns) {
  fl::FlatnessProfile p;
  p.strip_id = strip;
  p.interval = interval;
  p.start_m = 1.0 * interval;
  p.end_m = 1.0 * interval + 1.0;
  p.start_stamp_ns = stamp_ns;
  p.end_stamp_ns = stamp_ns + 500'000'000;
  for (int j = 0; j < 10; ++j) {
    p.fibre_x_mm.push_back(static_cast<float>(-450 + 100 * j));
    p.iunits.push_back(0.1f * static_cast<float>(j) + static_cast<float>(interval) + 0.123456789);
    p.steepness_pct.push_back(0.01 * j);
    p.fibre_valid.push_back(j == 3 ? 0 : 1);
  }
  p.iunits[3] = 0.0;
  p.zone_iunits = {1.5, 2.5};
  p.defect = interval % 2 == 0 ? fl::DefectClass::kCentreBuckle : fl::DefectClass::kTilt;
  p.max_iunits = p.iunits[9];
  p.quality.fibre_valid_fraction = 0.9;
  p.quality.coverage = 1.0;
  p.quality.flags = 32;
  return p;
}

br::StripEventInfo event(const std::string& strip, bool tail, std::int64_t stamp_ns) {
  br::StripEventInfo e;
  e.strip_id = strip;
  e.tail = tail;
  e.stamp_ns = stamp_ns;
  e.length_m = tail ? 3.0 : 0.0;
  e.width_mm = 1000.0;
  e.intervals = tail ? 3 : 0;
  e.mean_abs_iunits = 1.25;
  e.max_iunits = 3.0;
  return e;
}

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// Sends `request` as it is to 127.0.0.1:port; the whole answer.
std::string raw_http(int port, const std::string& request) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  timeval tv{5, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  REQUIRE(send(fd, request.data(), request.size(), 0) == static_cast<ssize_t>(request.size()));
  std::string out;
  char buf[4096];
  ssize_t n;
  while ((n = recv(fd, buf, sizeof buf, 0)) > 0) out.append(buf, static_cast<std::size_t>(n));
  close(fd);
  return out;
}

int status_of(const std::string& answer) {
  if (answer.rfind("HTTP/1.1 ", 0) != 0) return -1;
  return std::atoi(answer.c_str() + 9);
}

std::string get(int port, const std::string& path) {
  return raw_http(port, "GET " + path + " HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
}

std::string post(int port, const std::string& path, const std::string& auth) {
  return raw_http(port, "POST " + path + " HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Length: 0\r\n" +
                            (auth.empty() ? "" : "Authorization: " + auth + "\r\n") + "\r\n");
}

}  // namespace

TEST_CASE("the archive keeps a strip's profiles and events across a reopen, once each", "[web]") {
  const std::string dir = temp_dir();
  br::ArchiveOptions o;
  o.path = dir + "/sub/archive.db";
  std::string error;
  {
    auto a = br::Archive::open(o, &error);
    REQUIRE(a);
    a->add_event(event("COIL-1", false, 1000), now_ms());
    for (std::uint32_t i = 0; i < 3; ++i) a->add_profile(profile("COIL-1", i, 2000 + i * 1'000'000'000LL), now_ms());
    // Delivered again (a bridge restarted, DDS history): kept once.
    a->add_profile(profile("COIL-1", 1, 2000 + 1'000'000'000LL), now_ms());
    a->add_event(event("COIL-1", false, 1000), now_ms());
    a->add_event(event("COIL-1", true, 9'000'000'000LL), now_ms());
    a->flush();
    CHECK(a->duplicates() == 2);
    CHECK(a->errors() == 0);
    CHECK(a->dropped() == 0);
  }
  auto a = br::Archive::open_read_only(o.path, &error);
  REQUIRE(a);
  const auto list = a->list(10, &error);
  REQUIRE(list.size() == 1);
  const auto& s = list[0];
  CHECK(s.strip_id == "COIL-1");
  CHECK(s.complete);
  CHECK(s.intervals == 3);
  CHECK(s.length_m == 3.0);
  CHECK(s.width_mm == 1000.0);
  CHECK(s.mean_abs_iunits == 1.25);
  REQUIRE(s.defects.size() == 2);
  CHECK(s.defects[0] == std::make_pair(std::string("centre_buckle"), 2));
  CHECK(s.defects[1] == std::make_pair(std::string("tilt"), 1));
  std::vector<fl::FlatnessProfile> got;
  REQUIRE(a->profiles(s.id, got, &error));
  REQUIRE(got.size() == 3);
  const auto want = profile("COIL-1", 2, 0);
  for (std::size_t j = 0; j < want.iunits.size(); ++j) {
    CHECK(got[2].fibre_valid[j] == want.fibre_valid[j]);
    // Stored with 9 significant digits: a float's value comes back exactly.
    if (want.fibre_valid[j] != 0) CHECK(static_cast<float>(got[2].iunits[j]) == static_cast<float>(want.iunits[j]));
  }
  CHECK(got[2].zone_iunits == want.zone_iunits);
  CHECK(got[2].defect == fl::DefectClass::kCentreBuckle);
  // The CSV is the integration's format.
  const std::string csv = br::profiles_csv(got);
  CHECK(csv.rfind("interval,start_m,end_m,fibre,iunits,steepness_pct\n", 0) == 0);
  CHECK(csv.find("\n2,2,3,3,,\n") != std::string::npos);  // fibre 3 invalid: empty fields
  const std::string png = dir + "/map.png";
  REQUIRE(br::render_strip_png(s, got, png, &error));
  CHECK(std::filesystem::file_size(png) > 1000);
  // Read only means read only.
  a->add_profile(profile("COIL-1", 5, 1), now_ms());
  CHECK(a->dropped() == 1);
}

TEST_CASE("the archive tells strips of the same id apart and files a profile that came after its tail", "[web]") {
  const std::string dir = temp_dir();
  br::ArchiveOptions o;
  o.path = dir + "/archive.db";
  std::string error;
  auto a = br::Archive::open(o, &error);
  REQUIRE(a);
  // strip-1: the tail event overtook the last profile (they come on two topics).
  a->add_event(event("strip-1", false, 100), now_ms());
  a->add_profile(profile("strip-1", 0, 1'000'000'000), now_ms());
  a->add_event(event("strip-1", true, 5'000'000'000), now_ms());
  a->add_profile(profile("strip-1", 1, 2'000'000'000), now_ms());
  // The integration restarted: a new strip-1.
  a->add_event(event("strip-1", false, 50), now_ms());
  a->add_profile(profile("strip-1", 0, 60), now_ms());
  a->flush();
  const auto list = a->list(10, &error);
  REQUIRE(list.size() == 2);
  CHECK(list[0].intervals == 1);
  CHECK(!list[0].complete);
  CHECK(list[1].intervals == 2);
  CHECK(list[1].complete);
  CHECK(a->find("strip-1") == list[0].id);
}

TEST_CASE("the archive deletes strips older than its retention", "[web]") {
  const std::string dir = temp_dir();
  br::ArchiveOptions o;
  o.path = dir + "/archive.db";
  o.retention_days = 2;
  std::string error;
  auto a = br::Archive::open(o, &error);
  REQUIRE(a);
  const std::int64_t day = 86'400'000;
  const std::int64_t now = now_ms();
  a->add_event(event("OLD", false, 1), now - 3 * day);
  a->add_profile(profile("OLD", 0, 2), now - 3 * day);
  a->add_event(event("OLD", true, 3'000'000'000), now - 3 * day);
  a->add_event(event("NEW", false, 4), now - day);
  a->add_profile(profile("NEW", 0, 5), now - day);
  a->flush();
  CHECK(a->prune(now) == 1);
  const auto list = a->list(10, &error);
  REQUIRE(list.size() == 1);
  CHECK(list[0].strip_id == "NEW");
  CHECK(a->pruned() == 1);
}

TEST_CASE("the archive refuses a file that is not an archive, naming it", "[web]") {
  const std::string dir = temp_dir();
  std::ofstream(dir + "/junk.db") << "this is not SQLite";
  br::ArchiveOptions o;
  o.path = dir + "/junk.db";
  std::string error;
  CHECK(!br::Archive::open(o, &error));
  CHECK(error.find(dir + "/junk.db") != std::string::npos);
  CHECK(!br::Archive::open_read_only(dir + "/none.db", &error));
  CHECK(error.find("none.db") != std::string::npos);
}

TEST_CASE("the live hub hands every event to each page, and ends a page that fell behind the ring", "[web]") {
  br::LiveHub hub(100, 8, false);
  auto fast = hub.subscribe();
  auto slow = hub.subscribe();
  hub.add_profile(profile("S", 0, 1), 10.0, now_ms());
  std::string out;
  REQUIRE(hub.wait(fast, 0, out) == br::LiveHub::Wait::kEvents);
  CHECK(out.rfind("event: profile\ndata: {", 0) == 0);
  CHECK(out.find("\"max_iunits\":") != std::string::npos);
  out.clear();
  CHECK(hub.wait(fast, 0, out) == br::LiveHub::Wait::kTimeout);
  for (int i = 1; i < 20; ++i) hub.add_profile(profile("S", static_cast<std::uint32_t>(i), 1 + i), 10.0, now_ms());
  CHECK(hub.wait(slow, 0, out) == br::LiveHub::Wait::kOverrun);
  CHECK(hub.overruns() == 1);
  // A new page gets the whole strip from the snapshot.
  const json snap = json::parse(hub.snapshot_json());
  CHECK(snap["current"]["strip_id"] == "S");
  CHECK(snap["current"]["rows"].size() == 20);
  CHECK(snap["current"]["rows"][0]["iunits"][3].is_null());
  CHECK(snap["latest"]["interval"] == 19);
  CHECK(snap["latest"]["quality_words"] == json::array({"some fibres invalid"}));
  CHECK(snap["config"]["actions"] == false);
  hub.close();
  CHECK(hub.wait(fast, 1000, out) == br::LiveHub::Wait::kClosed);
}

TEST_CASE("the web server serves only its own files and refuses actions without the token", "[web]") {
  br::LiveHub hub(100, 64, true);
  br::WebOptions o;
  o.enabled = true;
  o.port = 0;
  br::WebServer server(o, "the-right-token", hub, nullptr);
  std::string error;
  REQUIRE(server.start(&error));
  const int port = server.port();
  CHECK(status_of(get(port, "/")) == 200);
  CHECK(get(port, "/").find("<canvas id=\"map\"") != std::string::npos);
  CHECK(status_of(get(port, "/app.js")) == 200);
  // Nothing outside the compiled-in files, however the path is spelled.
  for (const std::string path : {"/../../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/..%2f..%2fetc%2fpasswd",
                                 "/app.js/../../etc/passwd", "/api/strips/1/../../../etc/passwd", "//etc/passwd",
                                 "/api/strips/..%2f1/map.png", "/index.html%00.png", "/api/strips/-1"}) {
    INFO(path);
    const std::string answer = get(port, path);
    CHECK(answer.find("root:") == std::string::npos);
    const int status = status_of(answer);
    CHECK((status == 404 || status == 400));
  }
  // No archive configured: the history is empty, a strip is not found.
  CHECK(get(port, "/api/strips").find("\"archive\":false") != std::string::npos);
  CHECK(status_of(get(port, "/api/strips/1/profiles.csv")) == 404);
  // Actions.
  CHECK(status_of(post(port, "/api/recorder/start", "")) == 403);
  CHECK(status_of(post(port, "/api/recorder/start", "Bearer the-wrong-token")) == 403);
  CHECK(status_of(post(port, "/api/recorder/start", "Bearer the-right-toke")) == 403);
  CHECK(status_of(post(port, "/api/recorder/start", "Basic dGhlLXJpZ2h0LXRva2Vu")) == 403);
  CHECK(server.take_actions().empty());
  CHECK(status_of(post(port, "/api/recorder/stop", "Bearer the-right-token")) == 202);
  const auto actions = server.take_actions();
  REQUIRE(actions.size() == 1);
  CHECK(!actions[0].start);
  CHECK(actions[0].client.rfind("127.0.0.1:", 0) == 0);
  CHECK(server.counters().forbidden.load() == 4);
  // Garbage does not crash it.
  CHECK(raw_http(port, "\x01\x02 garbage\r\n\r\n").find("200 OK") == std::string::npos);
  CHECK(status_of(raw_http(port, "POST /api/recorder/start HTTP/1.1\r\nHost: x\r\nContent-Length: 999999999\r\n"
                                 "Connection: close\r\n\r\n")) == 413);
  CHECK(status_of(get(port, "/")) == 200);
  server.stop();
}

TEST_CASE("without a token the web server refuses every action", "[web]") {
  br::LiveHub hub(100, 64, false);
  br::WebOptions o;
  o.enabled = true;
  o.port = 0;
  br::WebServer server(o, "", hub, nullptr);
  std::string error;
  REQUIRE(server.start(&error));
  CHECK(status_of(post(server.port(), "/api/recorder/start", "")) == 403);
  CHECK(status_of(post(server.port(), "/api/recorder/start", "Bearer ")) == 403);
  CHECK(json::parse(hub.snapshot_json())["config"]["actions"] == false);
  CHECK(server.take_actions().empty());
}

TEST_CASE("the live hub turns bytes that are not UTF-8 from another publisher into valid JSON", "[web]") {
  br::LiveHub hub(100, 64, false);
  br::ServiceHealthInfo h;
  h.service = "camera\xff\xfe";
  h.message = "bad \xc3";
  h.state = "warning";
  hub.set_health(h, 1'000'000'000);
  auto p = profile("COIL\xff", 0, 1);
  REQUIRE_NOTHROW(hub.add_profile(p, 1.0, now_ms()));
  REQUIRE_NOTHROW(hub.publish_state(1'500'000'000, 3.0));
  const json snap = json::parse(hub.snapshot_json());
  REQUIRE(snap["state"]["services"].size() == 1);
  CHECK(snap["state"]["services"][0]["state"] == "warning");
}

TEST_CASE("the page names every quality flag of the profile in words, and an unknown bit by number", "[web]") {
  using V = std::vector<std::string>;
  CHECK(br::quality_flag_words(0).empty());
  CHECK(br::quality_flag_words(8) == V{"frames missing"});
  CHECK(br::quality_flag_words(64 | 128) == V{"interval not usable", "strip joined under way"});
  CHECK(br::quality_flag_words(1u << 8) == V{"bit 8"});
}
