#pragma once
/// The bridge as a Modbus client (the bridge writes into the PLC): each new profile block is
/// written into the PLC's own holding registers with write-multiple-registers (123 registers per
/// request at most, in address order: sequence_begin goes in the first request and sequence_end in
/// the last, so a PLC copying the block between two requests sees them differ); heartbeat and
/// status every 100 ms; the PLC's command registers and coils read back every 100 ms. Reconnects
/// with exponential backoff; every time-out and error is counted.

#include <atomic>
#include <cstdint>
#include <string>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "bridge_state.hpp"

typedef struct _modbus modbus_t;

namespace flatsight::bridge {

/// Configuration of the client role (section `client`).
struct ClientOptions {
  std::string transport = "tcp";   ///< tcp | rtu
  std::string host = "127.0.0.1";  ///< TCP: the PLC
  int port = 502;
  int unit_id = 1;                 ///< the PLC's unit id (RTU: slave address)
  std::string device;              ///< RTU: serial device
  int baud = 19200;
  char parity = 'E';
  int data_bits = 8;
  int stop_bits = 1;
  int timeout_ms = 500;            ///< response time-out of one request
  double reconnect_initial_s = 0.5;  ///< first wait after a failure; doubles up to reconnect_max_s
  double reconnect_max_s = 10.0;
  bool read_commands = true;       ///< read the PLC's command registers and coils every 100 ms
};

struct ClientCounters {
  std::atomic<std::uint64_t> connects{0};         ///< connections made
  std::atomic<std::uint64_t> connect_failures{0};
  std::atomic<std::uint64_t> disconnects{0};      ///< connections dropped after an error
  std::atomic<std::uint64_t> timeouts{0};         ///< requests without an answer in time
  std::atomic<std::uint64_t> errors{0};           ///< other failed requests (exceptions, resets)
  std::atomic<std::uint64_t> blocks_written{0};   ///< profile blocks written whole
  /// Profiles superseded by a newer one before they could be written (the PLC gets the latest).
  std::atomic<std::uint64_t> blocks_skipped{0};
  std::atomic<std::uint64_t> requests{0};         ///< requests sent
};

class PlcWriter {
 public:
  PlcWriter(ClientOptions options, BridgeState& state);
  ~PlcWriter();
  PlcWriter(const PlcWriter&) = delete;
  PlcWriter& operator=(const PlcWriter&) = delete;

  void start();
  void stop();
  const ClientCounters& counters() const { return counters_; }
  std::string endpoint() const;
  /// The last error, for the health message ("" while connected and writing).
  std::string last_error() const;

 private:
  void run();
  bool connect();
  void drop(const char* what);
  bool write_range(const std::vector<std::uint16_t>& image, int begin, int end);
  bool poll_commands(std::vector<std::uint16_t>& image, std::vector<std::uint8_t>& coils);

  ClientOptions options_;
  BridgeState& state_;
  ClientCounters counters_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  modbus_t* ctx_ = nullptr;
  mutable std::mutex error_mutex_;
  std::string last_error_;
  /// Contiguous ranges [begin, end) of the holding registers, merged from the map's fields.
  std::vector<std::pair<int, int>> status_ranges_, command_ranges_;
};

}  // namespace flatsight::bridge
