#pragma once
/// The bridge as a Modbus server (the PLC polls it): Modbus TCP with several clients at once, or
/// Modbus RTU on a serial line, both through libmodbus. Every request is answered from one copy of
/// the register image taken under the image's lock, so a read never sees half of one profile and
/// half of the next; writes are taken only from allowed clients and only into the registers the
/// PLC writes.

#include <atomic>
#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "bridge_state.hpp"

typedef struct _modbus modbus_t;
typedef struct _modbus_mapping_t modbus_mapping_t;

namespace flatsight::bridge {

/// Configuration of the server role (section `server`).
struct ServerOptions {
  std::string transport = "tcp";      ///< tcp | rtu
  std::string bind = "127.0.0.1";     ///< TCP: address to listen on ("0.0.0.0": every interface)
  int port = 502;                     ///< TCP port (0: any free port, printed at start)
  int max_clients = 8;                ///< TCP connections served at once; more are closed at once
  /// Client addresses (IPv4/IPv6 text, exact) whose writes are taken; every other client's write
  /// gets exception 01 (illegal function). Empty: no client may write.
  std::vector<std::string> write_allowlist = {"127.0.0.1"};
  int unit_id = 1;                    ///< RTU: the bridge's slave address (TCP accepts any unit id)
  std::string device;                 ///< RTU: serial device, e.g. /dev/ttyS1
  int baud = 19200;
  char parity = 'E';                  ///< N, E or O
  int data_bits = 8;
  int stop_bits = 1;
  bool rtu_writes = true;             ///< RTU: whether the master may write (one master on a line)
};

/// Counters of the server, for flatsight/health.
struct ServerCounters {
  std::atomic<std::uint64_t> connections{0};        ///< TCP connections accepted
  std::atomic<std::uint64_t> connections_refused{0};  ///< closed at once: max_clients reached
  std::atomic<std::uint64_t> clients{0};            ///< TCP connections open now
  std::atomic<std::uint64_t> requests{0};           ///< requests answered (exceptions included)
  std::atomic<std::uint64_t> exceptions{0};         ///< answered with a Modbus exception by the bridge
  std::atomic<std::uint64_t> writes{0};             ///< writes taken
  std::atomic<std::uint64_t> writes_refused{0};     ///< writes from a client not allowed to write
  std::atomic<std::uint64_t> malformed{0};          ///< frames that closed their connection
};

/// Who sent a request.
struct ClientInfo {
  std::string name;        ///< "127.0.0.1:50122", "rtu"
  bool may_write = false;
};

/// Per-connection buffers: a libmodbus mapping laid out as the register map.
class ReplyMapping {
 public:
  explicit ReplyMapping(const RegisterMap& map);
  ~ReplyMapping();
  ReplyMapping(const ReplyMapping&) = delete;
  ReplyMapping& operator=(const ReplyMapping&) = delete;
  modbus_mapping_t* get() const { return mapping_; }

 private:
  modbus_mapping_t* mapping_ = nullptr;
};

/// Answers one request received on `ctx` (as modbus_receive returned it, `length` bytes): checks
/// the write rules, answers from a fresh copy of the image, takes what was written into `state`.
/// Returns false when the connection should be closed: a TCP frame whose MBAP header is not
/// Modbus (protocol id not 0, length not the frame's; counted as malformed), or a reply that could
/// not be sent.
bool handle_request(modbus_t* ctx, ReplyMapping& mapping, const std::uint8_t* request, int length,
                    const ClientInfo& client, BridgeState& state, ServerCounters& counters);

class ModbusServer {
 public:
  ModbusServer(ServerOptions options, BridgeState& state);
  ~ModbusServer();  ///< stops and joins every thread
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  /// Opens the port or the serial line and starts serving. False with the reason in `error`
  /// ("cannot listen on 0.0.0.0:502: Permission denied").
  bool start(std::string* error);
  void stop();
  /// TCP: the port listened on (useful with port 0).
  int port() const { return port_; }
  const ServerCounters& counters() const { return counters_; }
  /// "tcp 127.0.0.1:1502" or "rtu /dev/ttyS1 19200 8E1 unit 1".
  std::string endpoint() const;

 private:
  void accept_loop();
  void serve_tcp_client(int fd, std::string name);
  void serve_rtu();
  bool may_write(const std::string& address) const;

  ServerOptions options_;
  BridgeState& state_;
  ServerCounters counters_;
  std::atomic<bool> stop_{false};
  modbus_t* listen_ctx_ = nullptr;
  modbus_t* rtu_ctx_ = nullptr;
  int listen_fd_ = -1;
  int port_ = 0;
  std::thread main_thread_;
  struct Client {
    std::thread thread;
    std::atomic<bool> done{false};
  };
  std::mutex clients_mutex_;
  std::list<Client> clients_;
};

}  // namespace flatsight::bridge
