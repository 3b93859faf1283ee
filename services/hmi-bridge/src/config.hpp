#pragma once
/// The configuration of flatsight-hmi-bridge (deploy/config/hmi-bridge.yaml documents each key).

#include <string>
#include <vector>

#include "bridge_state.hpp"
#include "modbus_client.hpp"
#include "modbus_server.hpp"
#include "register_map.hpp"
#include "web/web_types.hpp"

namespace flatsight::bridge {

struct BridgeConfig {
  std::string file;
  bool server_role = true;   ///< role: server | client | both
  bool client_role = false;
  ServerOptions server;
  ClientOptions client;
  MapOptions registers;
  StateOptions status;
  /// A service whose last health report is older than this is counted as failed (status bit
  /// service_degraded), unless that report said STOPPING.
  double service_silent_s = 3.0;
  /// Where the PLC's strip data and recorder commands are said to come from, in the samples.
  std::string origin = "plc";
  /// The operators' web page (section `web`; web.token holds the token read from web.token_file).
  WebOptions web;
  /// The coil archive (section `archive`).
  ArchiveOptions archive;
};

/// Reads and checks `path` (empty: the defaults). False with one line per problem in `errors`,
/// each naming the file and the key. The register map is built too, so that overlapping
/// addresses are found here.
bool load_config(const std::string& path, BridgeConfig& out, std::vector<std::string>* errors);

}  // namespace flatsight::bridge
