// The PLC bridge against real Modbus peers nobody here wrote: pymodbus plays the PLC (polling the
// bridge, writing strip data and the recorder coil, or serving its own registers when the bridge is
// the client), mbpoll reads heartbeat and status from a shell, socat makes a serial line. The
// profiles, events and health come from DDS participants in this process and, in the last test,
// from the live chain.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/StripDataPubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>

#include "chain_setup.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "process.hpp"

namespace fs = flatsight;
using fs::testing::Process;
using nlohmann::json;

namespace {

using fs::testing::source_dir;

std::string peer_script() { return source_dir() + "/tests/system/peers/plc_peer.py"; }

/// Every JSON line a process printed.
std::vector<json> json_lines(const std::string& text) {
  std::vector<json> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] != '{') continue;
    out.push_back(json::parse(line, nullptr, false));
  }
  return out;
}

/// Runs the pymodbus PLC once; its last JSON line.
json plc(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {"/usr/bin/python3", peer_script()};
  argv.insert(argv.end(), args.begin(), args.end());
  Process p(argv);
  p.wait(30);
  INFO("plc_peer " << args[0] << ": " << p.err());
  const auto lines = json_lines(p.out());
  REQUIRE(!lines.empty());
  return lines.back();
}

/// A TCP port free on 127.0.0.1 now.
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

/// The port the bridge printed that it listens on, or -1.
int listening_port(Process& bridge) {
  const std::regex line("Modbus server on tcp [0-9.]+:([0-9]+)");
  for (int i = 0; i < 200; ++i) {
    std::smatch m;
    const std::string err = bridge.err();
    if (std::regex_search(err, m, line)) return std::stoi(m[1]);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return -1;
}

/// Holding registers [address, address + count) read by mbpoll; nothing if it failed.
std::optional<std::vector<int>> mbpoll(int port, int address, int count) {
  Process p({"/usr/bin/mbpoll", "-m", "tcp", "-a", "1", "-r", std::to_string(address + 1), "-c",
             std::to_string(count), "-t", "4", "-1", "-o", "1", "-p", std::to_string(port), "127.0.0.1"});
  if (p.wait(10) != 0) return std::nullopt;
  std::vector<int> values;
  const std::regex item(R"(\[(\d+)\]:\s+(-?\d+))");
  const std::string out = p.out();
  for (auto it = std::sregex_iterator(out.begin(), out.end(), item); it != std::sregex_iterator(); ++it) {
    values.push_back(std::stoi((*it)[2]) & 0xFFFF);
  }
  if (static_cast<int>(values.size()) != count) return std::nullopt;
  return values;
}

int status_of(int port) {
  const auto v = mbpoll(port, 1, 1);
  return v ? (*v)[0] : -1;
}

bool bit(int status, int n) { return status >= 0 && (status & (1 << n)) != 0; }

/// Waits up to `seconds` for `done()`.
template <typename F>
bool eventually(double seconds, F done) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return done();
}

/// A profile whose every value follows from `i`.
fs::idl::FlatnessProfile profile(int i, std::int64_t now_ns) {
  fs::idl::FlatnessProfile p;
  p.strip_id("COIL-" + std::to_string(500 + i / 100));
  p.interval(static_cast<std::uint32_t>(i));
  p.start_m(2.0 * i);
  p.end_m(2.0 * i + 2.0);
  p.start_stamp_ns(now_ns - 1'000'000'000);
  p.end_stamp_ns(now_ns);
  for (int f = 0; f < 20; ++f) {
    p.iunits().push_back(static_cast<float>(f));
    p.steepness_pct().push_back(0.01f * static_cast<float>(f + i));
    p.fibre_valid().push_back(f == 19 ? 0 : 1);  // the invalid fibre has the largest steepness
    p.fibre_x_mm().push_back(100.0f * f);
  }
  for (int z = 0; z < 5; ++z) p.zone_iunits().push_back(0.25f * static_cast<float>(i) - 3.5f * static_cast<float>(z));
  for (int k = 0; k < 4; ++k) p.shape_coefficients().push_back(static_cast<float>(k) + 0.5f * static_cast<float>(i));
  p.defect(fs::idl::DefectClass::CENTRE_BUCKLE);
  p.max_iunits(10.0f + static_cast<float>(i));
  p.quality(0.95f);
  p.quality_flags(fs::idl::QUALITY_FIBRES_INVALID);
  return p;
}

/// The block the PLC read equals the profile published (float32 travels bit for bit).
void check_block(const json& b, const fs::idl::FlatnessProfile& p) {
  CHECK(b["sequence_begin"] == b["sequence_end"]);
  CHECK(b["strip_id"] == p.strip_id().to_string());
  CHECK(b["interval"] == p.interval());
  CHECK(b["start_m"].get<double>() == Approx(p.start_m()));
  CHECK(b["end_m"].get<double>() == Approx(p.end_m()));
  CHECK(b["speed_mps"].get<double>() == Approx(2.0).epsilon(1e-4));  // 2 m in 1 s
  REQUIRE(b["zone_iunits"].size() == p.zone_iunits().size());
  for (std::size_t z = 0; z < p.zone_iunits().size(); ++z) {
    CHECK(b["zone_iunits"][z].get<float>() == p.zone_iunits()[z]);
  }
  CHECK(b["max_iunits"].get<float>() == p.max_iunits());
  // Over the valid fibres only: fibre 19 is invalid.
  CHECK(b["max_steepness_pct"].get<float>() == p.steepness_pct()[18]);
  CHECK(b["defect_class"] == static_cast<int>(p.defect()));
  CHECK(b["shape_coefficients"][3].get<float>() == p.shape_coefficients()[3]);
  CHECK(b["quality"].get<float>() == p.quality());
  CHECK(b["quality_flags"] == p.quality_flags());
}

/// The profile blocks a PLC peer printed, by interval.
std::map<int, json> blocks_by_interval(const std::vector<json>& lines) {
  std::map<int, json> seen;
  for (const auto& l : lines) {
    if (l.contains("interval")) seen[l["interval"].get<int>()] = l;
  }
  return seen;
}

/// Every profile sent was read whole by the PLC, and equals its block.
void check_all_seen(std::map<int, json>& seen, const std::vector<fs::idl::FlatnessProfile>& sent) {
  CHECK(seen.size() == sent.size());
  for (const auto& s : sent) {
    INFO("interval " << s.interval());
    REQUIRE(seen.count(static_cast<int>(s.interval())) == 1);
    check_block(seen[static_cast<int>(s.interval())], s);
  }
}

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

std::string write_file(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

std::string register_map(const std::string& config, const std::string& dir) {
  Process p({fs::testing::bin("flatsight-hmi-bridge"), "--config", config, "--print-register-map", "--json"});
  REQUIRE(p.wait(10) == 0);
  return write_file(dir + "/map.json", p.out());
}

}  // namespace

TEST_CASE("a PLC polling the bridge reads each profile whole, its status bits, and writes strip data and the "
          "recorder coil from allowed addresses only",
          "[system][hmi-bridge][modbus]") {
  Dds dds;
  const std::string dir = fs::testing::temp_dir("flatsight-bridge");
  const std::string config = write_file(dir + "/bridge.yaml",
                                        "server:\n  port: 0\n  write_allowlist: [127.0.0.1]\n"
                                        "status:\n  stale_min_s: 1.0\n");
  const std::string map = register_map(config, dir);
  fs::dds::Writer<fs::idl::FlatnessProfilePubSubType> profiles(*dds.participant, fs::dds::kFlatnessProfilesTopic);
  fs::dds::Writer<fs::idl::StripEventPubSubType> events(*dds.participant, fs::dds::kStripEventsTopic);
  fs::dds::Writer<fs::idl::RecorderStatusPubSubType> recorder(*dds.participant, fs::dds::kRecorderStatusTopic);
  fs::dds::Writer<fs::idl::HealthPubSubType> health(*dds.participant, fs::dds::kHealthTopic);
  fs::dds::Reader<fs::idl::StripDataPubSubType> strip_data(*dds.participant, fs::dds::kStripDataTopic, 16);
  fs::dds::Reader<fs::idl::RecorderCommandPubSubType> commands(*dds.participant, fs::dds::kRecorderCommandTopic, 16);
  fs::dds::Reader<fs::idl::HealthPubSubType> bridge_health(*dds.participant, fs::dds::kHealthTopic, 256);

  Process bridge({fs::testing::bin("flatsight-hmi-bridge"), "--config", config}, dds.env());
  const int port = listening_port(bridge);
  INFO("bridge: " << bridge.err());
  REQUIRE(port > 0);
  const std::string p = std::to_string(port);
  REQUIRE(profiles.wait_for_readers(1, std::chrono::seconds(20)));
  REQUIRE(strip_data.wait_for_writers(1, std::chrono::seconds(20)));

  // The heartbeat counts every 100 ms; before any profile: running and stale, nothing valid.
  const auto first = mbpoll(port, 0, 2);
  REQUIRE(first);
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  const auto second = mbpoll(port, 0, 2);
  REQUIRE(second);
  const int beats = ((*second)[0] - (*first)[0] + 65536) % 65536;
  CHECK(beats >= 4);
  CHECK(beats <= 12);
  CHECK(bit((*first)[1], 0));
  CHECK(bit((*first)[1], 2));
  CHECK_FALSE(bit((*first)[1], 1));

  // 20 profiles at 10 Hz, polled every 10 ms: each is read whole, none torn.
  Process poller({"/usr/bin/python3", peer_script(), "poll", "--port", p, "--map", map, "--seconds", "4"});
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  std::vector<fs::idl::FlatnessProfile> sent;
  for (int i = 0; i < 20; ++i) {
    sent.push_back(profile(i, fs::common::monotonic_ns()));
    profiles.write(sent.back());
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const int fresh = status_of(port);
  CHECK(bit(fresh, 1));        // profile valid
  CHECK_FALSE(bit(fresh, 2));  // not stale
  REQUIRE(poller.wait(20) == 0);
  const auto lines = json_lines(poller.out());
  REQUIRE(!lines.empty());
  const json summary = lines.back()["summary"];
  CHECK(summary["torn"] == 0);
  CHECK(summary["failures"] == 0);
  std::map<int, json> seen = blocks_by_interval(lines);
  check_all_seen(seen, sent);
  // No profile for longer than the bound (max(2 x 0.1 s, stale_min_s 1 s)): stale, not valid.
  CHECK(eventually(3.0, [&] { return bit(status_of(port), 2); }));
  CHECK_FALSE(bit(status_of(port), 1));

  // Strip present between head and tail; the recorder's state; a degraded service.
  fs::idl::StripEvent head;
  head.kind(fs::idl::StripEventKind::HEAD_IN);
  head.strip_id("COIL-9");
  events.write(head);
  CHECK(eventually(3.0, [&] { return bit(status_of(port), 3); }));
  fs::idl::StripEvent tail = head;
  tail.kind(fs::idl::StripEventKind::TAIL_OUT);
  events.write(tail);
  CHECK(eventually(3.0, [&] { return !bit(status_of(port), 3); }));
  fs::idl::RecorderStatus rec;
  rec.state(fs::idl::RecorderState::RECORDING);
  recorder.write(rec);
  CHECK(eventually(3.0, [&] { return bit(status_of(port), 5); }));
  fs::idl::Health warning;
  warning.service("extraction");
  warning.host("test");
  warning.pid(1);
  warning.state(fs::idl::HealthState::WARNING);
  warning.message("camera lost");
  CHECK(eventually(3.0, [&] {
    health.write(warning);
    return bit(status_of(port), 6);
  }));
  warning.state(fs::idl::HealthState::STOPPING);
  CHECK(eventually(3.0, [&] {
    health.write(warning);
    return !bit(status_of(port), 6);
  }));

  // Strip data: from an allowed address it is published and acknowledged; from another one the
  // write is refused with exception 01 and nothing is published.
  json r = plc({"strip", "--port", p, "--map", map, "--id", "COIL-4711", "--width", "1250.5", "--thickness", "0.85",
                "--commit", "7"});
  CHECK(r["ok"] == true);
  auto d = strip_data.pop_for(std::chrono::seconds(5));
  REQUIRE(d);
  CHECK(d->sample.strip_id().to_string() == "COIL-4711");
  CHECK(d->sample.width_mm() == Approx(1250.5));
  CHECK(d->sample.thickness_mm() == Approx(0.85).epsilon(1e-6));
  CHECK(d->sample.origin().to_string().find("127.0.0.1") != std::string::npos);
  CHECK(eventually(3.0, [&] {
    const auto ack = mbpoll(port, 4, 1);
    return ack && (*ack)[0] == 7;
  }));
  r = plc({"strip", "--port", p, "--map", map, "--source", "127.0.0.2", "--id", "COIL-666", "--commit", "8"});
  CHECK(r["ok"] == false);
  CHECK(r["exception"] == 1);
  // Allowed client, read-only register: exception 02; an address outside the map: exception 02.
  CHECK(plc({"write", "--port", p, "--address", "100", "--values", "5"})["exception"] == 2);
  CHECK(plc({"read", "--port", p, "--address", "60000", "--count", "4"})["exception"] == 2);
  // An id that cannot name a strip's directory is refused by the bridge and not acknowledged.
  CHECK(plc({"strip", "--port", p, "--map", map, "--id", "../etc", "--commit", "9"})["ok"] == true);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  CHECK_FALSE(strip_data.pop_for(std::chrono::milliseconds(0)));
  CHECK((*mbpoll(port, 4, 1))[0] == 7);

  // The recorder coil: 0 -> 1 starts, 1 -> 0 stops.
  CHECK(plc({"coil", "--port", p, "--address", "0", "--value", "1"})["ok"] == true);
  auto c = commands.pop_for(std::chrono::seconds(5));
  REQUIRE(c);
  CHECK(c->sample.action() == fs::idl::RecorderAction::START_RECORDING);
  CHECK(c->sample.origin().to_string().find("127.0.0.1") != std::string::npos);
  CHECK(plc({"coil", "--port", p, "--address", "0", "--value", "1"})["ok"] == true);
  CHECK(plc({"coil", "--port", p, "--address", "0", "--value", "0"})["ok"] == true);
  c = commands.pop_for(std::chrono::seconds(5));
  REQUIRE(c);
  CHECK(c->sample.action() == fs::idl::RecorderAction::STOP_RECORDING);  // the second 1 was no edge
  CHECK_FALSE(commands.pop_for(std::chrono::milliseconds(300)));

  // A malformed frame closes that connection only: another client is served, the bridge lives.
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  const unsigned char garbage[] = {0x00, 0x01, 0x13, 0x37, 0x00, 0x02, 0x01, 0x03, 0xFF, 0xFF, 0xFF, 0xFF};
  REQUIRE(send(fd, garbage, sizeof garbage, 0) == static_cast<ssize_t>(sizeof garbage));
  timeval tv{3, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  char buffer[64];
  CHECK(recv(fd, buffer, sizeof buffer, 0) == 0);  // closed by the bridge
  close(fd);
  CHECK(mbpoll(port, 0, 2));
  CHECK(bridge.running());

  // What happened is counted in the bridge's health.
  std::map<std::string, std::uint64_t> counters;
  CHECK(eventually(4.0, [&] {
    while (auto h = bridge_health.pop_for(std::chrono::milliseconds(0))) {
      if (h->sample.service().to_string() != "hmi-bridge") continue;
      for (std::size_t i = 0; i < h->sample.counter_names().size(); ++i) {
        counters[h->sample.counter_names()[i].to_string()] = h->sample.counter_values()[i];
      }
    }
    return counters["modbus_malformed"] >= 1;
  }));
  CHECK(counters["modbus_writes_refused"] >= 1);
  CHECK(counters["strip_data_published"] == 1);
  CHECK(counters["strip_data_refused"] == 1);
  CHECK(counters["recorder_commands"] == 2);
  CHECK(counters["profiles_received"] == 20);
  bridge.signal(SIGTERM);
  CHECK(bridge.wait(20) == 0);
}

TEST_CASE("a PLC sees a killed bridge in its heartbeat and reads the values again after the restart",
          "[system][hmi-bridge][modbus]") {
  Dds dds;
  const std::string dir = fs::testing::temp_dir("flatsight-bridge-restart");
  const int port = free_port();
  const std::string config = write_file(dir + "/bridge.yaml", "server:\n  port: " + std::to_string(port) + "\n");
  const std::string map = register_map(config, dir);
  fs::dds::Writer<fs::idl::FlatnessProfilePubSubType> profiles(*dds.participant, fs::dds::kFlatnessProfilesTopic);
  auto bridge = std::make_unique<Process>(
      std::vector<std::string>{fs::testing::bin("flatsight-hmi-bridge"), "--config", config}, dds.env());
  REQUIRE(listening_port(*bridge) == port);
  REQUIRE(profiles.wait_for_readers(1, std::chrono::seconds(20)));
  // One PLC connection for the whole test: it must reconnect by itself.
  Process poller({"/usr/bin/python3", peer_script(), "poll", "--port", std::to_string(port), "--map", map,
                  "--seconds", "12", "--period", "0.02"});
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  for (int i = 0; i < 3; ++i) {
    profiles.write(profile(i, fs::common::monotonic_ns()));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const auto before = mbpoll(port, 0, 1);
  REQUIRE(before);

  bridge->signal(SIGKILL);
  bridge->wait(10);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  CHECK_FALSE(mbpoll(port, 0, 1));  // what a PLC's heartbeat check sees: no answer

  bridge = std::make_unique<Process>(
      std::vector<std::string>{fs::testing::bin("flatsight-hmi-bridge"), "--config", config}, dds.env());
  REQUIRE(listening_port(*bridge) == port);
  // The flatness profiles are transient local: the restarted bridge gets the last one back.
  CHECK(eventually(10.0, [&] {
    const auto s = mbpoll(port, 100, 1);
    return s && (*s)[0] != 0;
  }));
  REQUIRE(profiles.wait_for_readers(1, std::chrono::seconds(20)));
  profiles.write(profile(3, fs::common::monotonic_ns()));
  REQUIRE(poller.wait(30) == 0);
  const auto lines = json_lines(poller.out());
  REQUIRE(!lines.empty());
  CHECK(lines.back()["summary"]["failures"].get<int>() > 0);  // the gap, seen by the PLC
  std::set<int> intervals;
  for (const auto& l : lines) {
    if (l.contains("interval")) intervals.insert(l["interval"].get<int>());
  }
  CHECK(intervals.count(2) == 1);  // before the kill
  CHECK(intervals.count(3) == 1);  // after the restart, on the PLC's own reconnection
  bridge->signal(SIGTERM);
  CHECK(bridge->wait(20) == 0);
}

TEST_CASE("as a client the bridge writes each profile into the PLC's registers whole, reads the PLC's strip "
          "data, and reconnects after the PLC went away",
          "[system][hmi-bridge][modbus]") {
  Dds dds;
  const std::string dir = fs::testing::temp_dir("flatsight-bridge-client");
  const int port = free_port();
  const std::string config = write_file(dir + "/bridge.yaml",
                                        "role: client\nclient:\n  host: 127.0.0.1\n  port: " + std::to_string(port) +
                                            "\n  timeout_ms: 300\n  reconnect_initial_s: 0.1\n  reconnect_max_s: 0.5\n"
                                            "registers:\n  word_order: CDAB\n");
  const std::string map = register_map(config, dir);
  fs::dds::Writer<fs::idl::FlatnessProfilePubSubType> profiles(*dds.participant, fs::dds::kFlatnessProfilesTopic);
  fs::dds::Reader<fs::idl::StripDataPubSubType> strip_data(*dds.participant, fs::dds::kStripDataTopic, 16);
  fs::dds::Reader<fs::idl::HealthPubSubType> health(*dds.participant, fs::dds::kHealthTopic, 256);
  const std::vector<std::string> serve = {"/usr/bin/python3", peer_script(), "serve", "--port", std::to_string(port),
                                          "--map", map, "--set-strip", "COIL-77,1500,1.2,5"};
  // The bridge first, the PLC once the DDS links are up: the bridge keeps trying to connect (with
  // backoff) and publishes the PLC's strip data only when it reaches it. (A strip data sample the
  // bridge wrote while this reader was still matching it, under load, once never arrived, though
  // the topic is transient local: see docs/modbus.md.)
  Process bridge({fs::testing::bin("flatsight-hmi-bridge"), "--config", config}, dds.env());
  REQUIRE(profiles.wait_for_readers(1, std::chrono::seconds(20)));
  REQUIRE(strip_data.wait_for_writers(1, std::chrono::seconds(30)));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  auto plc_server = std::make_unique<Process>(serve);
  REQUIRE(eventually(10.0, [&] { return plc_server->out().find("listening") != std::string::npos; }));

  // The PLC's own command registers hold strip data: the bridge reads it and publishes it.
  auto d = strip_data.pop_for(std::chrono::seconds(20));
  INFO("bridge: " << bridge.err());
  REQUIRE(d);
  CHECK(d->sample.strip_id().to_string() == "COIL-77");
  CHECK(d->sample.width_mm() == Approx(1500.0));

  std::vector<fs::idl::FlatnessProfile> sent;
  for (int i = 0; i < 20; ++i) {
    sent.push_back(profile(i, fs::common::monotonic_ns()));
    profiles.write(sent.back());
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  plc_server->signal(SIGTERM);
  REQUIRE(plc_server->wait(10) == 0);
  auto lines = json_lines(plc_server->out());
  std::map<int, json> seen = blocks_by_interval(lines);
  // The PLC gets the latest profile: one superseded while a write was under way is skipped (and
  // counted, below). Every block that landed is one whole profile; the last one always lands.
  CHECK(seen.size() >= 15);
  CHECK(seen.count(19) == 1);
  for (const auto& s : sent) {
    INFO("interval " << s.interval());
    if (seen.count(static_cast<int>(s.interval())) == 1) check_block(seen[static_cast<int>(s.interval())], s);
  }
  const std::size_t landed = seen.size();
  // The PLC's memory never held a block with two different sequence numbers between two writes.
  CHECK(lines.back()["summary"]["torn"] == 0);

  // The PLC is gone for a while, then back: the bridge reconnects and writes the block again.
  std::this_thread::sleep_for(std::chrono::seconds(1));
  plc_server = std::make_unique<Process>(serve);
  REQUIRE(eventually(10.0, [&] { return plc_server->out().find("listening") != std::string::npos; }));
  profiles.write(profile(20, fs::common::monotonic_ns()));
  CHECK(eventually(10.0, [&] { return plc_server->out().find("\"interval\": 20") != std::string::npos; }));
  std::map<std::string, std::uint64_t> counters;
  CHECK(eventually(5.0, [&] {
    while (auto h = health.pop_for(std::chrono::milliseconds(0))) {
      if (h->sample.service().to_string() != "hmi-bridge") continue;
      for (std::size_t i = 0; i < h->sample.counter_names().size(); ++i) {
        counters[h->sample.counter_names()[i].to_string()] = h->sample.counter_values()[i];
      }
    }
    // Health is reported once a second: wait for a report that counts the reconnection's
    // write and profile 20's, not only the reconnection.
    return counters["plc_connects"] >= 2 &&
           counters["plc_blocks_written"] + counters["plc_blocks_skipped"] >= 21;
  }));
  CHECK(counters["plc_disconnects"] + counters["plc_connect_failures"] >= 1);
  // The reconnection writes the current block again, then profile 20 lands.
  CHECK(counters["plc_blocks_written"] + counters["plc_blocks_skipped"] >= 21);
  CHECK(counters["plc_blocks_skipped"] <= sent.size() - landed + 1);
  bridge.signal(SIGTERM);
  CHECK(bridge.wait(20) == 0);
  plc_server->signal(SIGTERM);
  plc_server->wait(10);
}

TEST_CASE("over Modbus RTU on a serial line the PLC reads the heartbeat and the profile block",
          "[system][hmi-bridge][modbus]") {
  Dds dds;
  const std::string dir = fs::testing::temp_dir("flatsight-bridge-rtu");
  Process socat({"/usr/bin/socat", "pty,raw,echo=0,link=" + dir + "/bridge-tty",
                 "pty,raw,echo=0,link=" + dir + "/plc-tty"});
  REQUIRE(eventually(5.0, [&] {
    return std::filesystem::exists(dir + "/bridge-tty") && std::filesystem::exists(dir + "/plc-tty");
  }));
  const std::string config = write_file(dir + "/bridge.yaml", "server:\n  transport: rtu\n  unit_id: 3\n  rtu:\n    device: " +
                                                                  dir + "/bridge-tty\n    baud: 38400\n    parity: N  # a pty has no parity\n");
  const std::string map = register_map(config, dir);
  fs::dds::Writer<fs::idl::FlatnessProfilePubSubType> profiles(*dds.participant, fs::dds::kFlatnessProfilesTopic);
  Process bridge({fs::testing::bin("flatsight-hmi-bridge"), "--config", config}, dds.env());
  REQUIRE(profiles.wait_for_readers(1, std::chrono::seconds(20)));
  Process poller({"/usr/bin/python3", peer_script(), "rtu-poll", "--device", dir + "/plc-tty", "--baud", "38400", "--parity", "N",
                  "--unit", "3", "--map", map, "--seconds", "4", "--heartbeat"});
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  const auto sent = profile(7, fs::common::monotonic_ns());
  profiles.write(sent);
  INFO("bridge: " << bridge.err());
  REQUIRE(poller.wait(30) == 0);
  INFO("poller: " << poller.out() << poller.err());
  const auto lines = json_lines(poller.out());
  REQUIRE(lines.size() >= 2);
  check_block(lines[lines.size() - 2], sent);
  const json summary = lines.back()["summary"];
  CHECK(summary["torn"] == 0);
  CHECK(summary["heartbeat_last"].get<int>() > summary["heartbeat_first"].get<int>());
  bridge.signal(SIGTERM);
  CHECK(bridge.wait(20) == 0);
  socat.signal(SIGTERM);
}

TEST_CASE("as an RTU master on a serial line the bridge writes each profile into the PLC's registers",
          "[system][hmi-bridge][modbus]") {
  Dds dds;
  const std::string dir = fs::testing::temp_dir("flatsight-bridge-rtu-client");
  Process socat({"/usr/bin/socat", "pty,raw,echo=0,link=" + dir + "/bridge-tty",
                 "pty,raw,echo=0,link=" + dir + "/plc-tty"});
  REQUIRE(eventually(5.0, [&] {
    return std::filesystem::exists(dir + "/bridge-tty") && std::filesystem::exists(dir + "/plc-tty");
  }));
  const std::string config = write_file(dir + "/bridge.yaml",
                                        "role: client\nclient:\n  transport: rtu\n  unit_id: 5\n  timeout_ms: 300\n"
                                        "  rtu:\n    device: " + dir + "/bridge-tty\n    baud: 38400\n"
                                        "    parity: N  # a pty has no parity\n");
  const std::string map = register_map(config, dir);
  fs::dds::Writer<fs::idl::FlatnessProfilePubSubType> profiles(*dds.participant, fs::dds::kFlatnessProfilesTopic);
  Process plc_server({"/usr/bin/python3", peer_script(), "serve", "--device", dir + "/plc-tty", "--baud", "38400",
                      "--parity", "N", "--unit", "5", "--port", "0", "--map", map});
  REQUIRE(eventually(10.0, [&] { return plc_server.out().find("listening") != std::string::npos; }));
  Process bridge({fs::testing::bin("flatsight-hmi-bridge"), "--config", config}, dds.env());
  REQUIRE(profiles.wait_for_readers(1, std::chrono::seconds(20)));
  std::vector<fs::idl::FlatnessProfile> sent;
  for (int i = 0; i < 5; ++i) {
    sent.push_back(profile(i, fs::common::monotonic_ns()));
    profiles.write(sent.back());
    std::this_thread::sleep_for(std::chrono::milliseconds(400));
  }
  INFO("bridge: " << bridge.err());
  CHECK(eventually(5.0, [&] { return plc_server.out().find("\"interval\": 4") != std::string::npos; }));
  plc_server.signal(SIGTERM);
  REQUIRE(plc_server.wait(10) == 0);
  const auto lines = json_lines(plc_server.out());
  std::map<int, json> seen = blocks_by_interval(lines);
  check_all_seen(seen, sent);
  CHECK(lines.back()["summary"]["torn"] == 0);
  bridge.signal(SIGTERM);
  CHECK(bridge.wait(20) == 0);
  socat.signal(SIGTERM);
}

TEST_CASE("under the live chain a PLC names the strip and reads every flatness profile the integration publishes",
          "[system][hmi-bridge][modbus][chain]") {
  Dds dds;
  const fs::testing::ChainFiles chain = fs::testing::prepare_chain("flatsight-bridge-chain", "zones: 8\n");
  const std::string config =
      write_file(chain.dir + "/bridge.yaml", "server:\n  port: 0\nregisters:\n  zones: 8\n  word_order: CDAB\n");
  const std::string map = register_map(config, chain.dir);
  fs::dds::Reader<fs::idl::FlatnessProfilePubSubType> profiles(*dds.participant, fs::dds::kFlatnessProfilesTopic, 256);
  fs::dds::Reader<fs::idl::StripEventPubSubType> events(*dds.participant, fs::dds::kStripEventsTopic, 16);
  fs::dds::Reader<fs::idl::HealthPubSubType> health(*dds.participant, fs::dds::kHealthTopic, 256);
  Process bridge({fs::testing::bin("flatsight-hmi-bridge"), "--config", config}, dds.env());
  Process integration({fs::testing::bin("flatsight-integration"), "--config", chain.integration_config}, dds.env());
  Process extraction({fs::testing::bin("flatsight-extraction"), "--config", chain.extraction_config}, dds.env());
  const int port = listening_port(bridge);
  REQUIRE(port > 0);
  const std::string p = std::to_string(port);
  REQUIRE(profiles.wait_for_writers(1, std::chrono::seconds(30)));
  // The link extraction -> integration is up before the camera starts (what comes before is lost).
  std::map<std::string, std::int64_t> counters;
  REQUIRE(eventually(30.0, [&] {
    while (auto h = health.pop_for(std::chrono::milliseconds(0))) {
      for (std::size_t i = 0; i < h->sample.counter_names().size(); ++i) {
        counters[h->sample.service().to_string() + "/" + h->sample.counter_names()[i].to_string()] =
            static_cast<std::int64_t>(h->sample.counter_values()[i]);
      }
    }
    return counters["integration/strip_profiles_writers"] >= 1 && counters["hmi-bridge/flatness_profiles_writers"] >= 1;
  }));

  // At the start of the coil the PLC writes its id: the integration names the strip by it.
  CHECK(plc({"strip", "--port", p, "--map", map, "--id", "COIL-4711", "--width", "1200", "--commit", "1"})["ok"] == true);
  REQUIRE(eventually(10.0, [&] { return integration.err().find("the next strip is 'COIL-4711'") != std::string::npos; }));
  Process poller({"/usr/bin/python3", peer_script(), "poll", "--port", p, "--map", map, "--seconds", "120"});
  Process acquisition({fs::testing::bin("flatsight-acquisition"), "--config", chain.acquisition_config,
                       "--wait-for-readers", "30", "--speed-readers", "2"},
                      dds.env());
  std::vector<fs::idl::FlatnessProfile> published;
  bool tail = false;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(90);
  while (!tail && std::chrono::steady_clock::now() < until) {
    if (auto s = profiles.pop_for(std::chrono::milliseconds(50))) published.push_back(s->sample);
    while (auto e = events.pop_for(std::chrono::milliseconds(0))) {
      if (e->sample.kind() == fs::idl::StripEventKind::TAIL_OUT) tail = true;
    }
  }
  INFO("integration: " << integration.err().substr(0, 3000));
  REQUIRE(tail);
  while (auto s = profiles.pop_for(std::chrono::milliseconds(500))) published.push_back(s->sample);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  poller.signal(SIGTERM);
  REQUIRE(poller.wait(20) == 0);
  const auto lines = json_lines(poller.out());
  REQUIRE(!lines.empty());
  CHECK(lines.back()["summary"]["torn"] == 0);
  std::map<int, json> seen = blocks_by_interval(lines);
  REQUIRE(published.size() >= 2);
  CHECK(seen.size() == published.size());
  for (const auto& s : published) {
    INFO("interval " << s.interval());
    CHECK(s.strip_id().to_string() == "COIL-4711");
    REQUIRE(seen.count(static_cast<int>(s.interval())) == 1);
    const json& b = seen[static_cast<int>(s.interval())];
    CHECK(b["strip_id"] == "COIL-4711");
    CHECK(b["max_iunits"].get<float>() == s.max_iunits());
    CHECK(b["defect_class"] == static_cast<int>(s.defect()));
    CHECK(b["quality_flags"] == s.quality_flags());
    REQUIRE(b["zone_iunits"].size() == 8);
    REQUIRE(s.zone_iunits().size() == 8);
    for (std::size_t z = 0; z < 8; ++z) CHECK(b["zone_iunits"][z].get<float>() == s.zone_iunits()[z]);
  }
  CHECK(std::filesystem::exists(chain.dir + "/strips/COIL-4711/profiles.csv"));
  for (Process* s : {&acquisition, &extraction, &integration, &bridge}) {
    s->signal(SIGTERM);
    CHECK(s->wait(20) == 0);
  }
}
