#pragma once
/// The operators' web page: HTTP (cpp-httplib) serving the page's files (compiled into the
/// binary: nothing is read from disk, so no request can reach a file), the live events of a
/// LiveHub as server-sent events, the coil archive (history, whole maps, CSV and PNG downloads)
/// and the recorder actions, which need the configured token.
///
/// Routes (docs/hmi.md): GET /, /app.js, /style.css; GET /api/snapshot; GET /api/events (SSE);
/// GET /api/strips; GET /api/strips/N; GET /api/strips/N/profiles.csv; GET /api/strips/N/map.png;
/// POST /api/recorder/start, /api/recorder/stop (403 without the token).

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "archive.hpp"
#include "live_hub.hpp"
#include "web_types.hpp"

namespace httplib {
class Server;
}

namespace flatsight::bridge {

/// A recorder action an operator asked for, to be published by the shell.
struct WebAction {
  bool start = false;   ///< true: START_RECORDING, false: STOP_RECORDING
  std::string client;   ///< "127.0.0.1:50312"
};

class WebServer {
 public:
  /// `archive` may be null (no history). `token`: empty means read only.
  WebServer(const WebOptions& options, std::string token, LiveHub& hub, const Archive* archive);
  ~WebServer();
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;

  /// Binds and starts serving on a thread. False with the reason (address and port) in `error`.
  bool start(std::string* error);
  /// Ends every connection and the thread.
  void stop();
  /// The port it listens on (after start).
  int port() const { return port_; }
  std::string endpoint() const;

  /// Actions since the last call, oldest first (at most 16 are kept; more are refused with 503).
  std::vector<WebAction> take_actions();

  struct Counters {
    std::atomic<std::uint64_t> requests{0};
    std::atomic<std::uint64_t> not_found{0};
    std::atomic<std::uint64_t> forbidden{0};      ///< actions without the right token
    std::atomic<std::uint64_t> actions{0};
    std::atomic<std::uint64_t> errors{0};         ///< 500 answers (exceptions caught)
    std::atomic<std::uint64_t> live_clients{0};   ///< open event streams now
    std::atomic<std::uint64_t> live_refused{0};   ///< event streams refused: max_clients reached
  };
  const Counters& counters() const { return counters_; }

 private:
  void routes();

  WebOptions options_;
  std::string token_;
  LiveHub& hub_;
  const Archive* archive_;
  std::unique_ptr<httplib::Server> server_;
  std::thread thread_;
  int port_ = 0;
  Counters counters_;
  std::mutex actions_mutex_;
  std::vector<WebAction> actions_;
};

/// The files of the page compiled into the binary (generated from services/hmi-bridge/web/).
struct WebAsset {
  const char* path;          ///< "/app.js"
  const char* content_type;
  const unsigned char* data;
  std::size_t size;
};
/// Null-terminated list.
extern const WebAsset kWebAssets[];

}  // namespace flatsight::bridge
