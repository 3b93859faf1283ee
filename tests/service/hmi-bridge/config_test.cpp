#include <catch2/catch.hpp>

#include <stdlib.h>
#include <unistd.h>

#include <cstdio>
#include <string>
#include <vector>

#include "config.hpp"

using namespace flatsight::bridge;

namespace {

/// A configuration file for one test, removed afterwards.
class ConfigFile {
 public:
  explicit ConfigFile(const std::string& text) {
    char name[] = "/tmp/flatsight-hmi-bridge-XXXXXX.yaml";
    const int fd = mkstemps(name, 5);
    REQUIRE(fd >= 0);
    path_ = name;
    REQUIRE(write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()));
    close(fd);
  }
  ~ConfigFile() { std::remove(path_.c_str()); }
  ConfigFile(const ConfigFile&) = delete;
  ConfigFile& operator=(const ConfigFile&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

struct Loaded {
  bool ok = false;
  BridgeConfig config;
  std::vector<std::string> errors;
  std::string path;
  /// The errors as one text, for INFO and for searching.
  std::string text() const {
    std::string out;
    for (const auto& e : errors) out += e + "\n";
    return out;
  }
};

Loaded load(const std::string& yaml) {
  const ConfigFile file(yaml);
  Loaded l;
  l.path = file.path();
  l.ok = load_config(file.path(), l.config, &l.errors);
  return l;
}

bool mentions(const Loaded& l, const std::string& what) { return l.text().find(what) != std::string::npos; }

}  // namespace

TEST_CASE("without a file the defaults load: a TCP server on port 502 writable from localhost",
          "[hmi-bridge][config]") {
  BridgeConfig c;
  std::vector<std::string> errors;
  REQUIRE(load_config("", c, &errors));
  CHECK(errors.empty());
  CHECK(c.server_role);
  CHECK_FALSE(c.client_role);
  CHECK(c.server.transport == "tcp");
  CHECK(c.server.bind == "127.0.0.1");
  CHECK(c.server.port == 502);
  CHECK(c.server.write_allowlist == std::vector<std::string>{"127.0.0.1"});
  CHECK(c.registers.format == ValueFormat::kFloat32);
  CHECK(c.registers.word_order == WordOrder::kABCD);
  CHECK(c.registers.zone_slots == 16);
  CHECK(c.status.stale_periods == 2.0);
  CHECK(c.status.stale_min_s == 0.5);
  CHECK(c.service_silent_s == 3.0);
  CHECK(c.origin == "plc");
}

TEST_CASE("an empty file gives the same defaults as no file", "[hmi-bridge][config]") {
  const Loaded l = load("");
  INFO(l.text());
  REQUIRE(l.ok);
  CHECK(l.config.file == l.path);
  CHECK(l.config.server.port == 502);
  CHECK(l.config.registers.zone_slots == 16);
}

TEST_CASE("every section's values are taken from the file", "[hmi-bridge][config]") {
  const Loaded l = load(
      "role: both\n"
      "origin: mill-plc\n"
      "server:\n"
      "  bind: 0.0.0.0\n"
      "  port: 1502\n"
      "  max_clients: 4\n"
      "  write_allowlist: [10.0.0.5, '::1']\n"
      "client:\n"
      "  host: 10.0.0.5\n"
      "  port: 503\n"
      "  unit_id: 3\n"
      "  timeout_ms: 250\n"
      "registers:\n"
      "  format: int16\n"
      "  word_order: CDAB\n"
      "  zones: 24\n"
      "  command_address: 600\n"
      "  addresses:\n"
      "    plc_strip_commit: 700\n"
      "status:\n"
      "  stale_periods: 3\n"
      "  stale_min_s: 1.5\n"
      "  speed_timeout_s: 2\n");
  INFO(l.text());
  REQUIRE(l.ok);
  const BridgeConfig& c = l.config;
  CHECK(c.server_role);
  CHECK(c.client_role);
  CHECK(c.origin == "mill-plc");
  CHECK(c.server.bind == "0.0.0.0");
  CHECK(c.server.port == 1502);
  CHECK(c.server.max_clients == 4);
  CHECK(c.server.write_allowlist == std::vector<std::string>{"10.0.0.5", "::1"});
  CHECK(c.client.host == "10.0.0.5");
  CHECK(c.client.port == 503);
  CHECK(c.client.unit_id == 3);
  CHECK(c.client.timeout_ms == 250);
  CHECK(c.registers.format == ValueFormat::kInt16);
  CHECK(c.registers.word_order == WordOrder::kCDAB);
  CHECK(c.registers.zone_slots == 24);
  CHECK(c.registers.command_address == 600);
  CHECK(c.registers.addresses.at("plc_strip_commit") == 700);
  CHECK(c.status.stale_periods == 3.0);
  CHECK(c.status.stale_min_s == 1.5);
  CHECK(c.status.speed_timeout_s == 2.0);
}

TEST_CASE("a bad value is reported naming the file, the key and the value", "[hmi-bridge][config]") {
  const Loaded l = load("registers:\n  word_order: XYZW\n");
  CHECK_FALSE(l.ok);
  REQUIRE(l.errors.size() == 1);
  CHECK(l.errors[0].find(l.path) != std::string::npos);
  CHECK(l.errors[0].find("'registers.word_order'") != std::string::npos);
  CHECK(l.errors[0].find("XYZW") != std::string::npos);

  const Loaded port = load("server:\n  port: 70000\n");
  CHECK_FALSE(port.ok);
  CHECK(mentions(port, "'server.port'"));
}

TEST_CASE("an unknown key is refused, not ignored", "[hmi-bridge][config]") {
  const Loaded l = load("server:\n  prot: 1502\n");
  CHECK_FALSE(l.ok);
  CHECK(mentions(l, "'server.prot'"));
  CHECK(mentions(l, "not a known key"));
}

TEST_CASE("a write_allowlist entry that is not an address is refused", "[hmi-bridge][config]") {
  const Loaded l = load("server:\n  write_allowlist: [127.0.0.1, plc.local]\n");
  CHECK_FALSE(l.ok);
  INFO(l.text());
  CHECK(mentions(l, "'server.write_allowlist[1]'"));
  CHECK(mentions(l, "plc.local"));
  CHECK_FALSE(mentions(l, "write_allowlist[0]"));
}

TEST_CASE("a TCP server bound to a host name is refused", "[hmi-bridge][config]") {
  const Loaded l = load("server:\n  bind: localhost\n");
  CHECK_FALSE(l.ok);
  CHECK(mentions(l, "'server.bind'"));
}

TEST_CASE("an RTU role without a serial device is refused", "[hmi-bridge][config]") {
  const Loaded client = load("role: client\nclient:\n  transport: rtu\n");
  CHECK_FALSE(client.ok);
  CHECK(mentions(client, "'client.rtu.device'"));

  const Loaded server = load("server:\n  transport: rtu\n");
  CHECK_FALSE(server.ok);
  CHECK(mentions(server, "'server.rtu.device'"));

  const Loaded with_device = load("role: client\nclient:\n  transport: rtu\n  rtu:\n    device: /dev/ttyS1\n");
  INFO(with_device.text());
  CHECK(with_device.ok);
  CHECK(with_device.config.client.device == "/dev/ttyS1");
  CHECK(with_device.config.client.parity == 'E');

  // The RTU settings of a role that is not used need no device.
  const Loaded unused = load("role: server\nclient:\n  transport: rtu\n");
  INFO(unused.text());
  CHECK(unused.ok);
}

TEST_CASE("both roles on the same serial line are refused", "[hmi-bridge][config]") {
  const Loaded l = load(
      "role: both\n"
      "server:\n  transport: rtu\n  rtu:\n    device: /dev/ttyS1\n"
      "client:\n  transport: rtu\n  rtu:\n    device: /dev/ttyS1\n");
  CHECK_FALSE(l.ok);
  CHECK(mentions(l, "'client.rtu.device'"));
}

TEST_CASE("reconnect delays in the wrong order are refused", "[hmi-bridge][config]") {
  const Loaded l = load("client:\n  reconnect_initial_s: 20\n  reconnect_max_s: 5\n");
  CHECK_FALSE(l.ok);
  CHECK(mentions(l, "'client.reconnect_initial_s'"));
}

TEST_CASE("overlapping register addresses are found when the file is loaded", "[hmi-bridge][config]") {
  const Loaded l = load("registers:\n  addresses:\n    recorder_state: 1\n");
  CHECK_FALSE(l.ok);
  INFO(l.text());
  CHECK(mentions(l, l.path));
  CHECK(mentions(l, "'status'"));
  CHECK(mentions(l, "'recorder_state'"));
  CHECK(mentions(l, "overlap"));

  const Loaded unknown = load("registers:\n  addresses:\n    no_such_field: 300\n");
  CHECK_FALSE(unknown.ok);
  CHECK(mentions(unknown, "'no_such_field'"));

  const Loaded areas = load("registers:\n  status_address: 150\n");  // into the profile block
  CHECK_FALSE(areas.ok);
  CHECK(mentions(areas, "overlap"));

  // A field named without an address is an error, not address 0.
  const Loaded empty = load("registers:\n  addresses:\n    zone_iunits:\n");
  CHECK_FALSE(empty.ok);
  INFO(empty.text());
  CHECK(mentions(empty, "'registers.addresses.zone_iunits'"));
  CHECK(mentions(empty, "nothing"));
}

TEST_CASE("a file that cannot be read is reported by name", "[hmi-bridge][config]") {
  BridgeConfig c;
  std::vector<std::string> errors;
  CHECK_FALSE(load_config("/nonexistent/hmi-bridge.yaml", c, &errors));
  REQUIRE(errors.size() == 1);
  CHECK(errors[0].find("/nonexistent/hmi-bridge.yaml") != std::string::npos);

  const Loaded broken = load("server: [port: 1\n");
  CHECK_FALSE(broken.ok);
  CHECK(mentions(broken, broken.path));
}

TEST_CASE("the web page and the archive are off by default; a token comes from its file, first line",
          "[hmi-bridge][config]") {
  BridgeConfig c;
  std::vector<std::string> errors;
  REQUIRE(load_config("", c, &errors));
  CHECK_FALSE(c.web.enabled);
  CHECK(c.web.bind == "127.0.0.1");
  CHECK(c.web.port == 8080);
  CHECK(c.web.token.empty());
  CHECK(c.archive.path.empty());
  const ConfigFile token("a-long-enough-token\nsecond line\n");
  const auto l = load("web:\n  enabled: true\n  bind: 0.0.0.0\n  port: 9090\n  token_file: " + token.path() +
                      "\narchive:\n  path: /tmp/a.db\n  retention_days: 7\n");
  INFO(l.text());
  REQUIRE(l.ok);
  CHECK(l.config.web.token == "a-long-enough-token");
  CHECK(l.config.web.port == 9090);
  CHECK(l.config.archive.retention_days == 7.0);
}

TEST_CASE("a bad web or archive key is named with its file", "[hmi-bridge][config]") {
  const ConfigFile short_token("short\n");
  for (const auto& [yaml, key] : std::vector<std::pair<std::string, std::string>>{
           {"web:\n  enabled: true\n  bind: plant\n", "web.bind"},
           {"web:\n  port: 70000\n", "web.port"},
           {"web:\n  token_file: /nonexistent/token\n", "web.token_file"},
           {"web:\n  token_file: " + short_token.path() + "\n", "web.token_file"},
           {"web:\n  token: abc\n", "web.token"},
           {"web:\n  token: abcdefghij\n  token_file: " + short_token.path() + "\n", "web.token"},
           {"archive:\n  retention_days: -2\n", "archive.retention_days"},
           {"web:\n  enabld: true\n", "web.enabld"}}) {
    const auto l = load(yaml);
    INFO(yaml << "\n" << l.text());
    CHECK_FALSE(l.ok);
    CHECK(mentions(l, l.path));
    CHECK(mentions(l, "'" + key + "'"));
  }
}
