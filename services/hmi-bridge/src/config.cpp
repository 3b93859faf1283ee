#include "config.hpp"

#include <arpa/inet.h>

#include <fstream>

#include "flatsight/common/config.hpp"

namespace flatsight::bridge {

namespace {

char parity_of(const common::Config& c, char fallback) {
  const std::string p = c.choice("parity", std::string(1, fallback), {"N", "E", "O"});
  return p[0];
}

bool is_address(const std::string& text) {
  unsigned char buffer[sizeof(in6_addr)];
  return inet_pton(AF_INET, text.c_str(), buffer) == 1 || inet_pton(AF_INET6, text.c_str(), buffer) == 1;
}

void read_rtu(const common::Config& c, std::string& device, int& baud, char& parity, int& data_bits,
              int& stop_bits) {
  device = c.string("device", device);
  baud = static_cast<int>(c.integer("baud", baud, 300, 4000000));
  parity = parity_of(c, parity);
  data_bits = static_cast<int>(c.integer("data_bits", data_bits, 5, 8));
  stop_bits = static_cast<int>(c.integer("stop_bits", stop_bits, 1, 2));
}

}  // namespace

bool load_config(const std::string& path, BridgeConfig& out, std::vector<std::string>* errors) {
  auto config = path.empty() ? common::Config::empty("(defaults)") : common::Config::load_file(path);
  out.file = config.name();
  if (!config.error()) {
    const std::string role = config.choice("role", "server", {"server", "client", "both"});
    out.server_role = role != "client";
    out.client_role = role != "server";
    out.origin = config.string("origin", out.origin);

    const auto server = config.section("server");
    auto& s = out.server;
    s.transport = server.choice("transport", s.transport, {"tcp", "rtu"});
    s.bind = server.string("bind", s.bind);
    s.port = static_cast<int>(server.integer("port", s.port, 0, 65535));
    s.max_clients = static_cast<int>(server.integer("max_clients", s.max_clients, 1, 64));
    s.write_allowlist = server.strings("write_allowlist", s.write_allowlist);
    for (std::size_t i = 0; i < s.write_allowlist.size(); ++i) {
      if (!is_address(s.write_allowlist[i])) {
        server.fail("write_allowlist[" + std::to_string(i) + "]", "an IPv4 or IPv6 address",
                    "'" + s.write_allowlist[i] + "'");
      }
    }
    s.unit_id = static_cast<int>(server.integer("unit_id", s.unit_id, 1, 247));
    s.rtu_writes = server.boolean("rtu_writes", s.rtu_writes);
    read_rtu(server.section("rtu"), s.device, s.baud, s.parity, s.data_bits, s.stop_bits);
    if (out.server_role && s.transport == "rtu" && s.device.empty()) {
      server.section("rtu").fail("device", "the serial device of the RTU line (e.g. /dev/ttyS1)", "nothing");
    }
    if (out.server_role && s.transport == "tcp" && !is_address(s.bind)) {
      server.fail("bind", "an IPv4 or IPv6 address to listen on (0.0.0.0: every interface)", "'" + s.bind + "'");
    }

    const auto client = config.section("client");
    auto& c = out.client;
    c.transport = client.choice("transport", c.transport, {"tcp", "rtu"});
    c.host = client.string("host", c.host);
    c.port = static_cast<int>(client.integer("port", c.port, 1, 65535));
    c.unit_id = static_cast<int>(client.integer("unit_id", c.unit_id, 0, 255));
    c.timeout_ms = static_cast<int>(client.integer("timeout_ms", c.timeout_ms, 10, 60000));
    c.reconnect_initial_s = client.number("reconnect_initial_s", c.reconnect_initial_s, 0.01, 3600);
    c.reconnect_max_s = client.number("reconnect_max_s", c.reconnect_max_s, 0.01, 3600);
    c.read_commands = client.boolean("read_commands", c.read_commands);
    read_rtu(client.section("rtu"), c.device, c.baud, c.parity, c.data_bits, c.stop_bits);
    if (c.reconnect_initial_s > c.reconnect_max_s) {
      client.fail("reconnect_initial_s", "a delay not above client.reconnect_max_s",
                  "'" + std::to_string(c.reconnect_initial_s) + "'");
    }
    if (out.client_role && c.transport == "rtu" && c.device.empty()) {
      client.section("rtu").fail("device", "the serial device of the RTU line (e.g. /dev/ttyS1)", "nothing");
    }
    if (out.client_role && out.server_role && s.transport == "rtu" && c.transport == "rtu" && s.device == c.device) {
      client.section("rtu").fail("device", "another line than server.rtu.device (one master per line)",
                                 "'" + c.device + "'");
    }

    const auto registers = config.section("registers");
    auto& r = out.registers;
    r.format = registers.choice("format", "float32", {"float32", "int16"}) == "int16" ? ValueFormat::kInt16
                                                                                      : ValueFormat::kFloat32;
    r.word_order = registers.choice("word_order", "ABCD", {"ABCD", "CDAB"}) == "CDAB" ? WordOrder::kCDAB
                                                                                      : WordOrder::kABCD;
    r.zone_slots = static_cast<int>(registers.integer("zones", r.zone_slots, 1, 64));
    r.status_address = static_cast<int>(registers.integer("status_address", r.status_address, 0, 65535));
    r.profile_address = static_cast<int>(registers.integer("profile_address", r.profile_address, 0, 65535));
    r.command_address = static_cast<int>(registers.integer("command_address", r.command_address, 0, 65535));
    r.coil_address = static_cast<int>(registers.integer("coil_address", r.coil_address, 0, 65535));
    const auto addresses = registers.section("addresses");
    for (const auto& key : addresses.keys()) {
      const auto address = static_cast<int>(addresses.integer(key, 0, 0, 65535));
      if (!addresses.has(key)) {
        addresses.fail(key, "an address in [0, 65535]", "nothing");
        continue;
      }
      r.addresses[key] = address;
    }

    const auto status = config.section("status");
    out.status.stale_periods = status.number("stale_periods", out.status.stale_periods, 0.5, 1000);
    out.status.stale_min_s = status.number("stale_min_s", out.status.stale_min_s, 0.0, 3600);
    out.status.speed_timeout_s = status.number("speed_timeout_s", out.status.speed_timeout_s, 0.01, 3600);
    out.service_silent_s = status.number("service_silent_s", out.service_silent_s, 0.5, 3600);
    const auto web = config.section("web");
    auto& w = out.web;
    w.enabled = web.boolean("enabled", w.enabled);
    w.bind = web.string("bind", w.bind);
    w.port = static_cast<int>(web.integer("port", w.port, 0, 65535));
    w.token = web.string("token", w.token);
    w.token_file = web.string("token_file", w.token_file);
    w.max_clients = static_cast<int>(web.integer("max_clients", w.max_clients, 1, 256));
    w.map_rows = static_cast<int>(web.integer("map_rows", w.map_rows, 10, 100000));
    w.history = static_cast<int>(web.integer("history", w.history, 1, 1000));
    if (w.enabled && !is_address(w.bind)) {
      web.fail("bind", "an IPv4 or IPv6 address to listen on (0.0.0.0: every interface)", "'" + w.bind + "'");
    }
    if (!w.token.empty() && !w.token_file.empty()) {
      web.fail("token", "either web.token or web.token_file, not both", "both");
    } else if (!w.token_file.empty()) {
      std::ifstream in(w.token_file);
      std::string line;
      if (!in || !std::getline(in, line)) {
        web.fail("token_file", "a readable file with the token on its first line", "'" + w.token_file + "'");
      }
      while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
      w.token = line;
      if (in && w.token.size() < 8) {
        web.fail("token_file", "a token of at least 8 characters on the first line", "'" + w.token_file + "'");
      }
    } else if (!w.token.empty() && w.token.size() < 8) {
      web.fail("token", "a token of at least 8 characters", std::to_string(w.token.size()) + " characters");
    }
    const auto archive = config.section("archive");
    out.archive.path = archive.string("path", out.archive.path);
    out.archive.retention_days = archive.number("retention_days", out.archive.retention_days, 0.0, 36500.0);
    out.archive.queue = static_cast<int>(archive.integer("queue", out.archive.queue, 16, 1000000));
    config.reject_unknown_keys();

    if (config.errors().empty()) {
      std::string error;
      if (!RegisterMap::build(r, &error)) registers.fail("(map)", "a register map without conflicts", error);
    }
  }
  if (errors != nullptr) *errors = config.errors();
  return config.errors().empty();
}

}  // namespace flatsight::bridge
