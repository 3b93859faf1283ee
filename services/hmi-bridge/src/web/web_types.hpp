#pragma once
/// The plain types of the bridge's web role and coil archive (no DDS: the shell's web_mapping.cpp
/// fills them from the IDL samples), and their configuration.

#include <cstdint>
#include <string>
#include <vector>

namespace flatsight::bridge {

/// Strip head in or tail out, with the strip's summary (integration's StripEvent without its map:
/// the archive keeps the profiles, the map is drawn from them).
struct StripEventInfo {
  bool tail = false;              ///< false: head in
  std::string strip_id;
  std::int64_t stamp_ns = 0;      ///< the integration's CLOCK_MONOTONIC stamp of the event
  double length_m = 0.0;          ///< measured length so far (tail: the whole strip)
  double width_mm = 0.0;          ///< mean tracked width
  std::uint32_t intervals = 0;    ///< profiles published for the strip
  double mean_abs_iunits = 0.0;
  double max_iunits = 0.0;
};

/// One service's last health report, as the page shows it.
struct ServiceHealthInfo {
  std::string service, host;
  std::uint32_t pid = 0;
  std::string state;              ///< "starting", "ok", "warning", "error", "stopping"
  std::string message;
  double processing_p99_us = 0.0;
  double latency_p99_us = 0.0;
  std::vector<std::pair<std::string, std::uint64_t>> counters;
};

/// The recorder's last status.
struct RecorderInfo {
  std::string state;              ///< "idle", "recording", "playing", "failed"
  std::string file, message;
  std::uint64_t frames = 0, bytes = 0, dropped = 0;
};

/// Configuration section `archive`.
struct ArchiveOptions {
  /// SQLite database file; created with its directory if missing. Empty: no archive (the history
  /// panel is empty).
  std::string path;
  /// Strips whose tail (or head, for a strip never ended) is older than this are deleted, at
  /// start-up and every hour. 0: kept for ever.
  double retention_days = 90.0;
  /// Profiles and events waiting to be written; beyond it they are dropped and counted.
  int queue = 4096;
};

/// Configuration section `web`.
struct WebOptions {
  bool enabled = false;
  std::string bind = "127.0.0.1";  ///< address to listen on; 0.0.0.0: every interface
  int port = 8080;                 ///< 0: any free port (printed at start)
  /// Recorder start/stop need this token (header "Authorization: Bearer TOKEN"). Empty: read
  /// only, the buttons are hidden and the action endpoints answer 403.
  std::string token;
  std::string token_file;          ///< the token from a file (first line), so it stays out of the config
  int max_clients = 16;            ///< live (server-sent events) connections at once; more get 503
  int map_rows = 4000;             ///< profiles of the strip being rolled kept for a page (re)load
  int history = 50;                ///< strips listed in the history panel
};

}  // namespace flatsight::bridge
