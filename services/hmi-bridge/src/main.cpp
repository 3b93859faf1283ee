// flatsight-hmi-bridge: flatness profiles to the mill's PLC over Modbus (server, client or both),
// and the PLC's strip data and recorder commands back onto DDS.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripDataPubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>

#include "bridge_state.hpp"
#include "config.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/health.hpp"
#include "flatsight/dds/signals.hpp"
#include "flatsight/pipeline/strip_integrator.hpp"
#include "mapping.hpp"
#include "modbus_client.hpp"
#include "modbus_server.hpp"
#include "web_role.hpp"

namespace fs = flatsight;
namespace br = flatsight::bridge;

namespace {

/// The other services' health, for the service_degraded bit: a WARNING or ERROR report, or no
/// report for longer than `silent_s` from a service that did not say it was stopping.
class ServiceWatch {
 public:
  explicit ServiceWatch(double silent_s) : silent_ns_(static_cast<std::int64_t>(silent_s * 1e9)) {}
  void report(const fs::idl::Health& h, std::int64_t now_ns) {
    const std::string key = h.service().to_string() + "@" + h.host().to_string() + ":" + std::to_string(h.pid());
    services_[key] = {h.state(), now_ns, h.message().to_string()};
  }
  /// True if some service is degraded or gone; `why` names the first.
  bool degraded(std::int64_t now_ns, std::string* why) {
    for (auto it = services_.begin(); it != services_.end();) {
      const Seen& s = it->second;
      if (s.state == fs::idl::HealthState::STOPPING) {
        it = services_.erase(it);  // stopped on purpose: not a fault
        continue;
      }
      if (now_ns - s.when_ns > silent_ns_) {
        *why = it->first + " silent";
        return true;
      }
      if (s.state == fs::idl::HealthState::WARNING || s.state == fs::idl::HealthState::ERROR) {
        *why = it->first + ": " + s.message;
        return true;
      }
      ++it;
    }
    return false;
  }

 private:
  struct Seen {
    fs::idl::HealthState state;
    std::int64_t when_ns;
    std::string message;
  };
  std::int64_t silent_ns_;
  std::map<std::string, Seen> services_;
};

}  // namespace

int main(int argc, char** argv) {
  fs::dds::TerminationSignals signals;
  CLI::App app{"flatsight-hmi-bridge: the PLC bridge. Subscribes flatsight/flatness_profiles, strip_events, "
               "speed, recorder/status and health, and serves them to the mill's PLC over Modbus (TCP or RTU; "
               "the bridge as server, as client writing into the PLC, or both); publishes what the PLC writes "
               "on flatsight/strip_data and flatsight/recorder/command. The register map: docs/modbus.md, or "
               "--print-register-map. With web.enabled it also serves the operators' live flatness page "
               "(docs/hmi.md), and with archive.path it keeps every strip in a SQLite coil archive "
               "(docs/archive.md)."};
  std::string config_path, profiles;
  int domain = -1, port = -1;
  bool print_map = false, json = false, quiet = false;
  app.add_option("--config", config_path, "bridge configuration (YAML, see deploy/config/hmi-bridge.yaml)");
  app.add_flag("--print-register-map", print_map,
               "print the register map of this configuration and exit (a table; --json for JSON)");
  app.add_flag("--json", json, "with --print-register-map: JSON, a list of {name, table, address, count, type, ...}");
  app.add_option("--port", port, "Modbus TCP port of the server role (overrides server.port; 0: any free port)")
      ->check(CLI::Range(0, 65535));
  int web_port = -1;
  app.add_option("--web-port", web_port, "HTTP port of the operators' page (overrides web.port; 0: any free port)")
      ->check(CLI::Range(0, 65535));
  app.add_option("--domain", domain, "DDS domain (default: $FLATSIGHT_DOMAIN, else 0)");
  app.add_option("--dds-profiles", profiles, "Fast DDS XML profiles (default: $FLATSIGHT_DDS_PROFILES)");
  app.add_flag("--quiet", quiet, "do not print a line per PLC request on stderr");
  CLI11_PARSE(app, argc, argv);

  br::BridgeConfig config;
  std::vector<std::string> errors;
  if (!br::load_config(config_path, config, &errors)) {
    for (const auto& e : errors) std::fprintf(stderr, "flatsight-hmi-bridge: %s\n", e.c_str());
    return 2;
  }
  if (port >= 0) config.server.port = port;
  if (web_port >= 0) config.web.port = web_port;
  std::string error;
  auto map = br::RegisterMap::build(config.registers, &error);
  if (!map) {
    std::fprintf(stderr, "flatsight-hmi-bridge: %s: %s\n", config.file.c_str(), error.c_str());
    return 2;
  }
  if (print_map) {
    std::fputs(json ? (map->to_json().dump(2) + "\n").c_str() : map->describe().c_str(), stdout);
    return 0;
  }

  fs::dds::ParticipantOptions options;
  options.domain = domain;
  options.profiles_file = profiles;
  options.name = "flatsight-hmi-bridge";
  auto participant = fs::dds::Participant::create(options, &error);
  if (!participant) {
    std::fprintf(stderr, "flatsight-hmi-bridge: %s\n", error.c_str());
    return 1;
  }
  int exit_code = 0;
  try {
    br::BridgeState state(*map, config.status, fs::common::monotonic_ns());
    fs::dds::HealthPublisher health(*participant, "hmi-bridge");
    fs::dds::Reader<fs::idl::FlatnessProfilePubSubType> flatness(*participant, fs::dds::kFlatnessProfilesTopic, 256);
    fs::dds::Reader<fs::idl::StripEventPubSubType> events(*participant, fs::dds::kStripEventsTopic, 64);
    fs::dds::Reader<fs::idl::SpeedSamplePubSubType> speed(*participant, fs::dds::kSpeedTopic, 256);
    fs::dds::Reader<fs::idl::RecorderStatusPubSubType> recorder(*participant, fs::dds::kRecorderStatusTopic, 16);
    fs::dds::Reader<fs::idl::HealthPubSubType> services(*participant, fs::dds::kHealthTopic, 256);
    fs::dds::Writer<fs::idl::StripDataPubSubType> strip_data_out(*participant, fs::dds::kStripDataTopic);
    fs::dds::Writer<fs::idl::RecorderCommandPubSubType> command_out(*participant, fs::dds::kRecorderCommandTopic);

    std::unique_ptr<br::ModbusServer> server;
    if (config.server_role) {
      server = std::make_unique<br::ModbusServer>(config.server, state);
      if (!server->start(&error)) {
        std::fprintf(stderr, "flatsight-hmi-bridge: %s: %s\n", config.file.c_str(), error.c_str());
        return 1;
      }
      std::fprintf(stderr, "flatsight-hmi-bridge: Modbus server on %s, writes from %zu allowed address(es)\n",
                   server->endpoint().c_str(), config.server.write_allowlist.size());
    }
    std::unique_ptr<br::PlcWriter> client;
    if (config.client_role) {
      client = std::make_unique<br::PlcWriter>(config.client, state);
      client->start();
      std::fprintf(stderr, "flatsight-hmi-bridge: Modbus client writing into the PLC at %s\n",
                   client->endpoint().c_str());
    }
    std::fprintf(stderr,
                 "flatsight-hmi-bridge: running on domain %d; profile block at %d..%d (%d registers, %s), "
                 "heartbeat at %d, status at %d\n",
                 participant->domain(), map->block_begin(), map->block_end() - 1, map->block_end() - map->block_begin(),
                 config.registers.format == br::ValueFormat::kFloat32 ? "float32" : "int16",
                 map->field("heartbeat").address, map->field("status").address);

    // The operators' web page and the coil archive (sections web and archive).
    std::unique_ptr<br::WebRole> web;
    if (config.web.enabled || !config.archive.path.empty()) {
      web = br::WebRole::start(config, &error);
      if (!web) {
        std::fprintf(stderr, "flatsight-hmi-bridge: %s: %s\n", config.file.c_str(), error.c_str());
        return 1;
      }
      if (web->page()) {
        std::fprintf(stderr, "flatsight-hmi-bridge: operators' page on %s (%s)\n", web->endpoint().c_str(),
                     config.web.token.empty() ? "read only" : "recorder actions need the token");
      }
      if (web->archive()) {
        std::fprintf(stderr, "flatsight-hmi-bridge: coil archive in %s\n", config.archive.path.c_str());
      }
    }
    std::atomic<std::uint64_t> latency_max_us{0}, processing_max_us{0};
    std::atomic<std::uint64_t> profiles_seen{0}, strip_data_published{0}, strip_data_refused{0}, recorder_commands{0};
    health.on_report([&](fs::dds::HealthPublisher& h) {
      h.set_counter("profiles_received", flatness.received());
      h.set_counter("profiles_dropped", flatness.dropped());
      h.set_counter("flatness_profiles_writers", static_cast<std::uint64_t>(flatness.matched()));
      h.set_counter("sequence", state.sequence());
      h.set_counter("latency_max_us", latency_max_us.load());
      h.set_counter("processing_max_us", processing_max_us.load());
      h.set_counter("status", state.status());
      h.set_counter("strip_data_published", strip_data_published.load());
      h.set_counter("strip_data_refused", strip_data_refused.load());
      h.set_counter("recorder_commands", recorder_commands.load());
      if (web) web->report(h);
      if (server) {
        const auto& c = server->counters();
        h.set_counter("modbus_clients", c.clients.load());
        h.set_counter("modbus_connections", c.connections.load());
        h.set_counter("modbus_connections_refused", c.connections_refused.load());
        h.set_counter("modbus_requests", c.requests.load());
        h.set_counter("modbus_exceptions", c.exceptions.load());
        h.set_counter("modbus_writes", c.writes.load());
        h.set_counter("modbus_writes_refused", c.writes_refused.load());
        h.set_counter("modbus_malformed", c.malformed.load());
      }
      if (client) {
        const auto& c = client->counters();
        h.set_counter("plc_connects", c.connects.load());
        h.set_counter("plc_connect_failures", c.connect_failures.load());
        h.set_counter("plc_disconnects", c.disconnects.load());
        h.set_counter("plc_timeouts", c.timeouts.load());
        h.set_counter("plc_errors", c.errors.load());
        h.set_counter("plc_blocks_written", c.blocks_written.load());
        h.set_counter("plc_blocks_skipped", c.blocks_skipped.load());
        const std::string e = client->last_error();
        if (e.empty()) {
          h.set_state(fs::dds::ServiceState::kOk);
        } else {
          h.set_state(fs::dds::ServiceState::kWarning, e);
        }
      }
    });
    health.set_state(fs::dds::ServiceState::kOk);

    ServiceWatch watch(config.service_silent_s);
    std::uint64_t command_id = static_cast<std::uint64_t>(getpid()) << 32;
    std::uint64_t strip_data_seq = 0;
    bool was_degraded = false;
    auto publish_requests = [&] {
      for (const auto& r : state.take_requests()) {
        const std::string origin = config.origin + " " + r.client;
        if (r.kind == br::PlcRequest::Kind::kStripData && !fs::pipeline::valid_strip_id(r.strip_id)) {
          // Not acknowledged: strip_data_ack keeps its value, so the PLC sees the write was not taken.
          ++strip_data_refused;
          std::fprintf(stderr,
                       "flatsight-hmi-bridge: strip data from %s refused: strip id '%s' is not 1 to 64 letters, "
                       "digits, '-', '_' or '.' (not starting with '.')\n",
                       r.client.c_str(), r.strip_id.c_str());
        } else if (r.kind == br::PlcRequest::Kind::kStripData) {
          fs::idl::StripData d;
          d.seq(++strip_data_seq);
          d.stamp_ns(fs::common::monotonic_ns());
          d.strip_id(r.strip_id.substr(0, 64));
          d.width_mm(r.width_mm);
          d.thickness_mm(r.thickness_mm);
          d.origin(origin.substr(0, 64));
          if (strip_data_out.write(d)) {
            state.acknowledge_strip_data(r.commit);
            ++strip_data_published;
          }
          if (!quiet) {
            std::fprintf(stderr, "flatsight-hmi-bridge: strip data from %s: id '%s', width %.1f mm, thickness %.3f mm\n",
                         r.client.c_str(), r.strip_id.c_str(), r.width_mm, r.thickness_mm);
          }
        } else {
          fs::idl::RecorderCommand c;
          c.command_id(++command_id);
          c.action(r.kind == br::PlcRequest::Kind::kRecorderStart ? fs::idl::RecorderAction::START_RECORDING
                                                                  : fs::idl::RecorderAction::STOP_RECORDING);
          c.playback_rate(1.0);
          c.origin(origin.substr(0, 64));
          if (c.action() == fs::idl::RecorderAction::START_RECORDING) {
            // The file says the PLC started it (metadata reason `plc`), and is named plc_<time>.mcap.
            c.reason(fs::idl::RecorderReason::REASON_PLC);
            c.name("plc");
          }
          command_out.write(c);
          ++recorder_commands;
          if (!quiet) {
            std::fprintf(stderr, "flatsight-hmi-bridge: recorder %s from %s (command %llu)\n",
                         r.kind == br::PlcRequest::Kind::kRecorderStart ? "start" : "stop", r.client.c_str(),
                         static_cast<unsigned long long>(c.command_id() & 0xFFFFFFFFull));
          }
        }
      }
    };

    while (!signals.requested()) {
      if (auto p = flatness.pop_for(std::chrono::milliseconds(10))) {
        bool usable = false;
        double duration_s = 0.0;
        const br::ProfileValues values = br::from_idl(p->sample, &usable, &duration_s);
        const std::int64_t start_ns = fs::common::monotonic_ns();
        state.set_profile(values, usable, duration_s, start_ns);
        const std::int64_t done_ns = fs::common::monotonic_ns();
        const auto processing_us = static_cast<std::uint64_t>((done_ns - start_ns) / 1000);
        const auto latency_us = static_cast<std::uint64_t>((done_ns - p->received_ns) / 1000);
        health.processing().record_us(static_cast<double>(done_ns - start_ns) / 1000.0);
        health.latency().record_us(static_cast<double>(done_ns - p->received_ns) / 1000.0);
        if (latency_us > latency_max_us) latency_max_us = latency_us;
        if (processing_us > processing_max_us) processing_max_us = processing_us;
        ++profiles_seen;
        if (web) web->profile(p->sample, p->received_ns);
      }
      const std::int64_t now = fs::common::monotonic_ns();
      while (auto s = speed.pop_for(std::chrono::milliseconds(0))) {
        state.set_speed(s->sample.speed_mps(), s->sample.valid(), s->received_ns);
        if (web) web->speed(s->sample.speed_mps(), s->sample.valid(), s->received_ns);
      }
      while (auto e = events.pop_for(std::chrono::milliseconds(0))) {
        state.set_strip_present(e->sample.kind() == fs::idl::StripEventKind::HEAD_IN);
        if (web) web->event(e->sample);
      }
      while (auto r = recorder.pop_for(std::chrono::milliseconds(0))) {
        state.set_recorder_state(static_cast<int>(r->sample.state()));
        if (web) web->recorder(r->sample);
      }
      while (auto h = services.pop_for(std::chrono::milliseconds(0))) {
        if (h->sample.service().to_string() != "hmi-bridge") watch.report(h->sample, now);
        if (web) web->health(h->sample, now);
      }
      std::string why;
      const bool degraded = watch.degraded(now, &why);
      if (degraded != was_degraded && !quiet) {
        std::fprintf(stderr, "flatsight-hmi-bridge: service_degraded %s%s%s\n", degraded ? "set: " : "cleared",
                     degraded ? why.c_str() : "", "");
      }
      was_degraded = degraded;
      state.set_service_degraded(degraded);
      state.tick(now);
      publish_requests();
      if (web) {
        web->tick(now);
        for (const auto& a : web->take_actions()) {
          fs::idl::RecorderCommand c;
          c.command_id(++command_id);
          c.action(a.start ? fs::idl::RecorderAction::START_RECORDING : fs::idl::RecorderAction::STOP_RECORDING);
          c.playback_rate(1.0);
          c.origin(("operator " + a.client).substr(0, 64));
          command_out.write(c);
          ++recorder_commands;
          std::fprintf(stderr, "flatsight-hmi-bridge: recorder %s from the operators' page at %s (command %llu)\n",
                       a.start ? "start" : "stop", a.client.c_str(),
                       static_cast<unsigned long long>(c.command_id() & 0xFFFFFFFFull));
        }
      }
    }
    health.on_report(nullptr);
    if (web) web->stop();
    if (client) client->stop();
    if (server) server->stop();
    flatness.close();
    std::fprintf(stderr, "flatsight-hmi-bridge: stopping (%llu profiles served)\n",
                 static_cast<unsigned long long>(profiles_seen.load()));
  } catch (const std::exception& e) {
    // A reader or writer refused at start (DDS Security's permissions, a bad QoS profile): said,
    // and the participant is still closed, which an abort would not do.
    std::fprintf(stderr, "flatsight-hmi-bridge: %s\n", e.what());
    exit_code = 1;
  }
  participant.reset();
  return exit_code;
}
