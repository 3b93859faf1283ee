#include "modbus_server.hpp"

#include <arpa/inet.h>
#include <modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace flatsight::bridge {

ReplyMapping::ReplyMapping(const RegisterMap& map) {
  const int coils = std::max(0, map.coil_end() - map.coil_begin());
  const int registers = map.holding_end() - map.holding_begin();
  mapping_ = modbus_mapping_new_start_address(static_cast<unsigned>(map.coil_begin()), static_cast<unsigned>(coils), 0,
                                              0, static_cast<unsigned>(map.holding_begin()),
                                              static_cast<unsigned>(registers),
                                              static_cast<unsigned>(map.holding_begin()),
                                              static_cast<unsigned>(registers));
}

ReplyMapping::~ReplyMapping() {
  if (mapping_ != nullptr) modbus_mapping_free(mapping_);
}

namespace {

/// What a request writes, if it writes.
struct WriteRange {
  bool writes = false;
  Table table = Table::kHolding;
  int address = 0;
  int count = 0;
};

int word_at(const std::uint8_t* p) { return (p[0] << 8) | p[1]; }

constexpr int MODBUS_TCP_HEADER_LENGTH_BYTES = 7;  // transaction id, protocol id, length, unit id

/// The write of a request, from its PDU (function code first), `n` bytes of it. libmodbus's
/// modbus_receive has already checked that the length fits the function.
WriteRange write_range(const std::uint8_t* pdu, int n) {
  WriteRange w;
  if (n < 5) return w;
  const int function = pdu[0];
  const int address = word_at(pdu + 1);
  switch (function) {
    case MODBUS_FC_WRITE_SINGLE_COIL: return {true, Table::kCoil, address, 1};
    case MODBUS_FC_WRITE_SINGLE_REGISTER:
    case MODBUS_FC_MASK_WRITE_REGISTER: return {true, Table::kHolding, address, 1};
    case MODBUS_FC_WRITE_MULTIPLE_COILS: return {true, Table::kCoil, address, word_at(pdu + 3)};
    case MODBUS_FC_WRITE_MULTIPLE_REGISTERS: return {true, Table::kHolding, address, word_at(pdu + 3)};
    case MODBUS_FC_WRITE_AND_READ_REGISTERS:
      if (n < 9) return w;
      return {true, Table::kHolding, word_at(pdu + 5), word_at(pdu + 7)};
    default: return w;
  }
}

bool count_in_range(const WriteRange& w) {
  const int max = w.table == Table::kCoil ? MODBUS_MAX_WRITE_BITS : MODBUS_MAX_WRITE_REGISTERS;
  return w.count >= 1 && w.count <= max;
}

/// Whether libmodbus sizes a request of `function` from its fields. Of any other function it reads
/// the function code only, whatever the MBAP length says, and answers exception 01 after flushing
/// the rest.
bool framed_by_libmodbus(int function) {
  return function <= MODBUS_FC_WRITE_SINGLE_REGISTER || function == MODBUS_FC_READ_EXCEPTION_STATUS ||
         function == MODBUS_FC_WRITE_MULTIPLE_COILS || function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS ||
         function == MODBUS_FC_REPORT_SLAVE_ID || function == MODBUS_FC_MASK_WRITE_REGISTER ||
         function == MODBUS_FC_WRITE_AND_READ_REGISTERS;
}

/// The values of the range a request writes, as the mapping holds them now.
std::vector<std::uint16_t> written(const modbus_mapping_t& m, const RegisterMap& map, const WriteRange& w) {
  std::vector<std::uint16_t> out;
  for (int a = w.address; a < w.address + w.count; ++a) {
    out.push_back(w.table == Table::kCoil ? m.tab_bits[a - map.coil_begin()] : m.tab_registers[a - map.holding_begin()]);
  }
  return out;
}

}  // namespace

bool handle_request(modbus_t* ctx, ReplyMapping& mapping, const std::uint8_t* request, int length,
                    const ClientInfo& client, BridgeState& state, ServerCounters& counters) {
  const int header = modbus_get_header_length(ctx);
  if (length <= header) return false;
  // libmodbus sizes a TCP request by its function code; the MBAP header must agree: protocol id 0
  // and, for the functions it sizes, a length field that counts the unit id and the PDU. Anything
  // else is not Modbus.
  if (header == MODBUS_TCP_HEADER_LENGTH_BYTES &&
      (word_at(request + 2) != 0 ||
       (framed_by_libmodbus(request[header]) && word_at(request + 4) != length - 6))) {
    ++counters.malformed;
    return false;
  }
  const std::uint8_t* pdu = request + header;
  const int pdu_length = length - header;
  const WriteRange w = write_range(pdu, pdu_length);
  ++counters.requests;
  // libmodbus does not answer this one at all (modbus_reply fails with ENOPROTOOPT).
  if (pdu[0] == MODBUS_FC_READ_EXCEPTION_STATUS) {
    ++counters.exceptions;
    return modbus_reply_exception(ctx, request, MODBUS_EXCEPTION_ILLEGAL_FUNCTION) != -1;
  }
  // A count out of the protocol's range is libmodbus's to refuse (exception 03, illegal value).
  if (w.writes && count_in_range(w)) {
    int exception = 0;
    if (!client.may_write) {
      exception = MODBUS_EXCEPTION_ILLEGAL_FUNCTION;
      ++counters.writes_refused;
    } else if (!state.map().plc_may_write(w.table, w.address, w.count)) {
      exception = MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
    }
    if (exception != 0) {
      ++counters.exceptions;
      return modbus_reply_exception(ctx, request, static_cast<unsigned>(exception)) != -1;
    }
  }
  modbus_mapping_t* m = mapping.get();
  state.copy_out(m->tab_registers, m->tab_bits);
  if (m->nb_input_registers > 0) {
    std::memcpy(m->tab_input_registers, m->tab_registers,
                static_cast<std::size_t>(m->nb_input_registers) * sizeof(std::uint16_t));
  }
  // What the written range held before: a write libmodbus refuses (a coil value other than 0 or
  // FF00, a read part out of the map) leaves it as it was, and must not be taken as a write, or a
  // copy older than another client's write could be put back.
  std::vector<std::uint16_t> before;
  const bool in_map = w.writes && count_in_range(w) && state.map().plc_may_write(w.table, w.address, w.count);
  if (in_map) before = written(*m, state.map(), w);
  const int rc = modbus_reply(ctx, request, length, m);
  if (in_map && written(*m, state.map(), w) != before) {
    ++counters.writes;
    state.apply_plc_write(w.table, w.address, w.count, m->tab_registers, m->tab_bits, client.name);
  }
  return rc != -1;
}

ModbusServer::ModbusServer(ServerOptions options, BridgeState& state) : options_(std::move(options)), state_(state) {}

ModbusServer::~ModbusServer() { stop(); }

std::string ModbusServer::endpoint() const {
  if (options_.transport == "rtu") {
    return "rtu " + options_.device + " " + std::to_string(options_.baud) + " " + std::to_string(options_.data_bits) +
           options_.parity + std::to_string(options_.stop_bits) + " unit " + std::to_string(options_.unit_id);
  }
  return "tcp " + options_.bind + ":" + std::to_string(port_);
}

bool ModbusServer::may_write(const std::string& address) const {
  return std::find(options_.write_allowlist.begin(), options_.write_allowlist.end(), address) !=
         options_.write_allowlist.end();
}

bool ModbusServer::start(std::string* error) {
  if (options_.transport == "rtu") {
    rtu_ctx_ = modbus_new_rtu(options_.device.c_str(), options_.baud, options_.parity, options_.data_bits,
                              options_.stop_bits);
    if (rtu_ctx_ == nullptr || modbus_connect(rtu_ctx_) == -1) {
      *error = "cannot open the serial line " + options_.device + ": " + modbus_strerror(errno);
      if (rtu_ctx_ != nullptr) modbus_free(rtu_ctx_);
      rtu_ctx_ = nullptr;
      return false;
    }
    modbus_set_slave(rtu_ctx_, options_.unit_id);
    main_thread_ = std::thread([this] { serve_rtu(); });
    return true;
  }
  listen_ctx_ = modbus_new_tcp_pi(options_.bind.c_str(), std::to_string(options_.port).c_str());
  if (listen_ctx_ == nullptr) {
    *error = "cannot create a Modbus TCP context for " + options_.bind + ": " + modbus_strerror(errno);
    return false;
  }
  listen_fd_ = modbus_tcp_pi_listen(listen_ctx_, 16);
  if (listen_fd_ < 0) {
    *error = "cannot listen on " + options_.bind + ":" + std::to_string(options_.port) + ": " + modbus_strerror(errno);
    modbus_free(listen_ctx_);
    listen_ctx_ = nullptr;
    return false;
  }
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  if (getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len) == 0) {
    port_ = ntohs(addr.ss_family == AF_INET6 ? reinterpret_cast<sockaddr_in6*>(&addr)->sin6_port
                                             : reinterpret_cast<sockaddr_in*>(&addr)->sin_port);
  }
  main_thread_ = std::thread([this] { accept_loop(); });
  return true;
}

void ModbusServer::stop() {
  stop_ = true;
  if (main_thread_.joinable()) main_thread_.join();
  std::lock_guard lock(clients_mutex_);
  for (auto& c : clients_) {
    if (c.thread.joinable()) c.thread.join();
  }
  clients_.clear();
  if (listen_fd_ >= 0) {
    close(listen_fd_);
    listen_fd_ = -1;
  }
  if (listen_ctx_ != nullptr) {
    modbus_free(listen_ctx_);
    listen_ctx_ = nullptr;
  }
}

namespace {
std::string peer_name(const sockaddr_storage& addr, std::string* host) {
  char text[INET6_ADDRSTRLEN] = "?";
  int port = 0;
  if (addr.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&addr);
    inet_ntop(AF_INET, &a->sin_addr, text, sizeof text);
    port = ntohs(a->sin_port);
  } else if (addr.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&addr);
    inet_ntop(AF_INET6, &a->sin6_addr, text, sizeof text);
    port = ntohs(a->sin6_port);
    // An IPv4 client of a dual-stack socket: its plain IPv4 address is what the allowlist holds.
    if (std::strncmp(text, "::ffff:", 7) == 0) std::memmove(text, text + 7, std::strlen(text + 7) + 1);
  }
  *host = text;
  return std::string(text) + ":" + std::to_string(port);
}
}  // namespace

void ModbusServer::accept_loop() {
  while (!stop_) {
    pollfd p{listen_fd_, POLLIN, 0};
    if (poll(&p, 1, 100) <= 0) continue;
    sockaddr_storage addr{};
    socklen_t len = sizeof addr;
    const int fd = accept(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
    if (fd < 0) continue;
    std::string host;
    std::string name = peer_name(addr, &host);
    std::lock_guard lock(clients_mutex_);
    for (auto it = clients_.begin(); it != clients_.end();) {
      if (it->done) {
        it->thread.join();
        it = clients_.erase(it);
      } else {
        ++it;
      }
    }
    if (static_cast<int>(clients_.size()) >= options_.max_clients) {
      ++counters_.connections_refused;
      close(fd);
      continue;
    }
    ++counters_.connections;
    auto& c = clients_.emplace_back();
    c.thread = std::thread([this, fd, name, &c] {
      ++counters_.clients;
      serve_tcp_client(fd, name);
      --counters_.clients;
      c.done = true;
    });
  }
}

void ModbusServer::serve_tcp_client(int fd, std::string name) {
  modbus_t* ctx = modbus_new_tcp_pi(options_.bind.c_str(), "0");
  if (ctx == nullptr) {
    close(fd);
    return;
  }
  modbus_set_socket(ctx, fd);
  // A request arrives whole within 0.5 s of its first byte, or the connection is dropped.
  modbus_set_byte_timeout(ctx, 0, 500000);
  // libmodbus waits this long before it answers a request it refuses (to flush what follows):
  // short, so that a bad request costs its connection little.
  modbus_set_response_timeout(ctx, 0, 50000);
  modbus_set_indication_timeout(ctx, 1, 0);
  ReplyMapping mapping(state_.map());
  const std::string host = name.substr(0, name.rfind(':'));
  const ClientInfo client{name, may_write(host)};
  std::vector<std::uint8_t> request(MODBUS_TCP_MAX_ADU_LENGTH);
  while (!stop_) {
    pollfd p{fd, POLLIN, 0};
    const int ready = poll(&p, 1, 100);
    if (ready == 0) continue;
    if (ready < 0) break;
    const int n = modbus_receive(ctx, request.data());
    if (n == 0) continue;  // not for us
    if (n < 0) {
      // EOF or reset: the client left. Anything else is a frame libmodbus could not take.
      if (errno != ECONNRESET && errno != ETIMEDOUT && errno != EPIPE) ++counters_.malformed;
      break;
    }
    if (!handle_request(ctx, mapping, request.data(), n, client, state_, counters_)) break;  // malformed or unsendable
  }
  close(fd);
  modbus_set_socket(ctx, -1);
  modbus_free(ctx);
}

void ModbusServer::serve_rtu() {
  modbus_t* ctx = rtu_ctx_;
  ReplyMapping mapping(state_.map());
  const ClientInfo client{"rtu", options_.rtu_writes};
  std::vector<std::uint8_t> request(MODBUS_RTU_MAX_ADU_LENGTH);
  while (!stop_) {
    modbus_set_indication_timeout(ctx, 0, 200000);
    const int n = modbus_receive(ctx, request.data());
    if (n == 0) continue;  // addressed to another slave
    if (n < 0) {
      if (errno == ETIMEDOUT) continue;
      ++counters_.malformed;
      modbus_flush(ctx);
      continue;
    }
    handle_request(ctx, mapping, request.data(), n, client, state_, counters_);
  }
  modbus_close(ctx);
  modbus_free(ctx);
  rtu_ctx_ = nullptr;
}

}  // namespace flatsight::bridge
