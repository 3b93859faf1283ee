#include <catch2/catch.hpp>

#include <modbus.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "bridge_state.hpp"
#include "modbus_server.hpp"
#include "register_map.hpp"

using namespace flatsight::bridge;

namespace {

constexpr std::int64_t kStartNs = 1'000'000'000'000;

RegisterMap default_map() {
  std::string error;
  auto map = RegisterMap::build(MapOptions{}, &error);
  INFO(error);
  REQUIRE(map.has_value());
  return *map;
}

/// What the client side saw of one request: libmodbus's return value and errno.
struct ClientResult {
  int rc = 0;
  int error = 0;
};

/// A Modbus TCP connection without a network: a socket pair, a libmodbus TCP context on each end.
/// The client end runs libmodbus's client calls in a thread while the test, as the server, answers
/// with modbus_receive and handle_request, as ModbusServer's connection threads do.
class Link {
 public:
  Link() {
    REQUIRE(socketpair(AF_UNIX, SOCK_STREAM, 0, fds_) == 0);
    client_ = modbus_new_tcp_pi("127.0.0.1", "0");
    server_ = modbus_new_tcp_pi("127.0.0.1", "0");
    REQUIRE(client_ != nullptr);
    REQUIRE(server_ != nullptr);
    modbus_set_socket(client_, fds_[0]);
    modbus_set_socket(server_, fds_[1]);
    modbus_set_response_timeout(client_, 1, 0);
    modbus_set_indication_timeout(server_, 1, 0);  // a client call that sends nothing ends the wait
    modbus_set_byte_timeout(server_, 0, 100000);
    // libmodbus sleeps one response time-out before it flushes a bad count or an unknown function.
    modbus_set_response_timeout(server_, 0, 1000);
  }
  ~Link() {
    modbus_free(client_);
    modbus_free(server_);
    close(fds_[0]);
    close(fds_[1]);
  }
  Link(const Link&) = delete;
  Link& operator=(const Link&) = delete;

  /// Runs `call` on the client context while serving one request; returns what the client got.
  ClientResult exchange(const std::function<int(modbus_t*)>& call, const ClientInfo& client, BridgeState& state,
                        ServerCounters& counters) {
    ClientResult result;
    std::thread peer([&] {
      result.rc = call(client_);
      result.error = errno;
    });
    serve_one(client, state, counters);
    peer.join();
    return result;
  }

  /// Sends raw bytes from the client end and serves them; returns the reply bytes, if any.
  /// `handled` is handle_request's answer (false: the server would close the connection).
  std::vector<std::uint8_t> raw(const std::vector<std::uint8_t>& frame, const ClientInfo& client, BridgeState& state,
                                ServerCounters& counters, bool* handled) {
    REQUIRE(write(fds_[0], frame.data(), frame.size()) == static_cast<ssize_t>(frame.size()));
    *handled = serve_one(client, state, counters);
    std::vector<std::uint8_t> reply(MODBUS_TCP_MAX_ADU_LENGTH);
    pollfd p{fds_[0], POLLIN, 0};
    if (poll(&p, 1, 50) <= 0) return {};  // nothing answered
    const ssize_t n = read(fds_[0], reply.data(), reply.size());
    reply.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
    return reply;
  }

 private:
  bool serve_one(const ClientInfo& client, BridgeState& state, ServerCounters& counters) {
    std::vector<std::uint8_t> request(MODBUS_TCP_MAX_ADU_LENGTH);
    const int n = modbus_receive(server_, request.data());
    if (n <= 0) return false;
    return handle_request(server_, mapping_for(state), request.data(), n, client, state, counters);
  }
  ReplyMapping& mapping_for(const BridgeState& state) {
    if (mapping_ == nullptr) mapping_ = std::make_unique<ReplyMapping>(state.map());
    return *mapping_;
  }

  int fds_[2] = {-1, -1};
  modbus_t* client_ = nullptr;
  modbus_t* server_ = nullptr;
  std::unique_ptr<ReplyMapping> mapping_;
};

std::vector<std::uint16_t> image_of(const BridgeState& state) {
  std::vector<std::uint16_t> holding(static_cast<std::size_t>(state.map().holding_end() - state.map().holding_begin()));
  state.copy_out(holding.data(), nullptr);
  return holding;
}

const ClientInfo kWriter{"127.0.0.1:50122", true};
const ClientInfo kReader{"127.0.0.2:50123", false};

}  // namespace

TEST_CASE("reads of holding and input registers return the register image", "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  ProfileValues p;
  p.strip_id = "C-4711";
  p.zone_iunits = {1.5f, -2.25f, 3.0f};
  p.speed_mps = 2.5;
  state.set_profile(p, true, 0.5, kStartNs + 100'000'000);
  state.tick(kStartNs + 300'000'000);
  const RegisterMap& map = state.map();
  const std::vector<std::uint16_t> image = image_of(state);
  Link link;
  ServerCounters counters;

  const int block = map.block_end() - map.block_begin();
  std::vector<std::uint16_t> read(static_cast<std::size_t>(block));
  const auto r = link.exchange(
      [&](modbus_t* ctx) { return modbus_read_registers(ctx, map.block_begin(), block, read.data()); }, kReader, state,
      counters);
  REQUIRE(r.rc == block);
  CHECK(read == std::vector<std::uint16_t>(image.begin() + map.block_begin(), image.begin() + map.block_end()));
  CHECK(read.front() == 1);  // sequence_begin
  CHECK(read.back() == 1);   // sequence_end

  std::vector<std::uint16_t> status(6);
  const auto ri = link.exchange([&](modbus_t* ctx) { return modbus_read_input_registers(ctx, 0, 6, status.data()); },
                                kReader, state, counters);
  REQUIRE(ri.rc == 6);
  CHECK(status == std::vector<std::uint16_t>(image.begin(), image.begin() + 6));
  CHECK(status[static_cast<std::size_t>(map.field("heartbeat").address)] == 3);

  std::uint8_t coil = 0xAA;
  const auto rc = link.exchange([&](modbus_t* ctx) { return modbus_read_bits(ctx, 0, 1, &coil); }, kReader, state,
                                counters);
  CHECK(rc.rc == 1);
  CHECK(coil == 0);
  CHECK(counters.requests == 3);
  CHECK(counters.exceptions == 0);
  CHECK(counters.writes == 0);
}

TEST_CASE("a read past the map is answered with illegal data address", "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  Link link;
  ServerCounters counters;
  std::vector<std::uint16_t> read(10);
  const int end = state.map().holding_end();
  const auto r = link.exchange([&](modbus_t* ctx) { return modbus_read_registers(ctx, end - 5, 10, read.data()); },
                               kReader, state, counters);
  CHECK(r.rc == -1);
  CHECK(r.error == EMBXILADD);
}

TEST_CASE("a write from a client that may not write gets illegal function and changes nothing",
          "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  const std::vector<std::uint16_t> before = image_of(state);
  const int commit = state.map().field("plc_strip_commit").address;
  Link link;
  ServerCounters counters;
  const std::uint16_t value = 7;
  const auto r = link.exchange([&](modbus_t* ctx) { return modbus_write_registers(ctx, commit, 1, &value); },
                               kReader, state, counters);
  CHECK(r.rc == -1);
  CHECK(r.error == EMBXILFUN);
  CHECK(image_of(state) == before);
  CHECK(state.take_requests().empty());
  CHECK(counters.writes_refused == 1);
  CHECK(counters.exceptions == 1);
  CHECK(counters.writes == 0);

  const auto coil = link.exchange([&](modbus_t* ctx) { return modbus_write_bit(ctx, 0, 1); }, kReader, state,
                                  counters);
  CHECK(coil.error == EMBXILFUN);
  CHECK(state.take_requests().empty());
  CHECK(counters.writes_refused == 2);
}

TEST_CASE("a write into a register the PLC does not write gets illegal data address",
          "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  const RegisterMap& map = state.map();
  const std::vector<std::uint16_t> before = image_of(state);
  Link link;
  ServerCounters counters;

  const auto heartbeat = link.exchange(
      [&](modbus_t* ctx) { return modbus_write_register(ctx, map.field("heartbeat").address, 0x1234); }, kWriter, state,
      counters);
  CHECK(heartbeat.rc == -1);
  CHECK(heartbeat.error == EMBXILADD);

  // Starts in the PLC's fields but runs one register past them.
  const Field& thickness = map.field("plc_thickness_mm");
  const std::uint16_t values[3] = {1, 2, 3};
  const auto past = link.exchange(
      [&](modbus_t* ctx) { return modbus_write_registers(ctx, thickness.address, 3, values); }, kWriter, state,
      counters);
  CHECK(past.error == EMBXILADD);

  const auto block = link.exchange(
      [&](modbus_t* ctx) { return modbus_write_registers(ctx, map.block_begin(), 3, values); }, kWriter, state,
      counters);
  CHECK(block.error == EMBXILADD);

  CHECK(image_of(state) == before);
  CHECK(state.take_requests().empty());
  CHECK(counters.exceptions == 3);
  CHECK(counters.writes_refused == 0);  // the client may write, only not there
}

TEST_CASE("an allowed write of the strip data and then plc_strip_commit yields one strip-data request",
          "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  const RegisterMap& map = state.map();
  std::vector<std::uint16_t> plc = image_of(state);
  RegisterWriter w(map, plc.data(), map.holding_begin());
  const Field& id = map.field("plc_strip_id");
  const Field& thickness = map.field("plc_thickness_mm");
  w.put_ascii(id, "C-4711");
  w.put_value(map.field("plc_width_mm"), 1250.0);
  w.put_value(thickness, 2.5);
  Link link;
  ServerCounters counters;

  const int count = thickness.address + thickness.count - id.address;
  const auto data = link.exchange(
      [&](modbus_t* ctx) { return modbus_write_registers(ctx, id.address, count, plc.data() + id.address); }, kWriter,
      state, counters);
  REQUIRE(data.rc == count);
  CHECK(state.take_requests().empty());  // no commit yet

  const int commit = map.field("plc_strip_commit").address;
  const auto r = link.exchange([&](modbus_t* ctx) { return modbus_write_register(ctx, commit, 7); }, kWriter, state,
                               counters);
  REQUIRE(r.rc == 1);
  auto requests = state.take_requests();
  REQUIRE(requests.size() == 1);
  CHECK(requests[0].kind == PlcRequest::Kind::kStripData);
  CHECK(requests[0].commit == 7);
  CHECK(requests[0].strip_id == "C-4711");
  CHECK(requests[0].width_mm == 1250.0);
  CHECK(requests[0].thickness_mm == 2.5);
  CHECK(requests[0].client == kWriter.name);
  CHECK(counters.writes == 2);

  // The same commit value again is no new strip.
  link.exchange([&](modbus_t* ctx) { return modbus_write_register(ctx, commit, 7); }, kWriter, state, counters);
  CHECK(state.take_requests().empty());

  // Written back as the client reads it.
  std::uint16_t read = 0;
  link.exchange([&](modbus_t* ctx) { return modbus_read_registers(ctx, commit, 1, &read); }, kWriter, state, counters);
  CHECK(read == 7);
}

TEST_CASE("mask write and write-read of plc_strip_commit go through the same rules", "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  const int commit = state.map().field("plc_strip_commit").address;
  Link link;
  ServerCounters counters;

  // (0 AND 0x00F2) OR (0x0025 AND NOT 0x00F2) = 0x0005
  const auto mask = link.exchange([&](modbus_t* ctx) { return modbus_mask_write_register(ctx, commit, 0x00F2, 0x0025); },
                                  kWriter, state, counters);
  CHECK(mask.rc == 1);
  auto requests = state.take_requests();
  REQUIRE(requests.size() == 1);
  CHECK(requests[0].commit == 0x0005);

  const std::uint16_t nine = 9;
  std::vector<std::uint16_t> status(2);
  const auto rw = link.exchange(
      [&](modbus_t* ctx) { return modbus_write_and_read_registers(ctx, commit, 1, &nine, 0, 2, status.data()); },
      kWriter, state, counters);
  CHECK(rw.rc == 2);
  requests = state.take_requests();
  REQUIRE(requests.size() == 1);
  CHECK(requests[0].commit == 9);

  // The write half of a write-read into a read-only register is refused as a whole.
  const auto refused = link.exchange(
      [&](modbus_t* ctx) { return modbus_write_and_read_registers(ctx, 0, 1, &nine, commit, 1, status.data()); },
      kWriter, state, counters);
  CHECK(refused.error == EMBXILADD);
  const auto from_reader = link.exchange(
      [&](modbus_t* ctx) { return modbus_mask_write_register(ctx, commit, 0, 0x0011); }, kReader, state, counters);
  CHECK(from_reader.error == EMBXILFUN);
  CHECK(state.take_requests().empty());
}

TEST_CASE("the recorder coil written by an allowed client starts and stops the recorder",
          "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  Link link;
  ServerCounters counters;
  const int coil = state.map().field("recorder_record").address;
  CHECK(link.exchange([&](modbus_t* ctx) { return modbus_write_bit(ctx, coil, 1); }, kWriter, state, counters).rc ==
        1);
  auto requests = state.take_requests();
  REQUIRE(requests.size() == 1);
  CHECK(requests[0].kind == PlcRequest::Kind::kRecorderStart);

  const std::uint8_t off = 0;
  CHECK(link.exchange([&](modbus_t* ctx) { return modbus_write_bits(ctx, coil, 1, &off); }, kWriter, state, counters)
            .rc == 1);
  requests = state.take_requests();
  REQUIRE(requests.size() == 1);
  CHECK(requests[0].kind == PlcRequest::Kind::kRecorderStop);

  const auto past = link.exchange([&](modbus_t* ctx) { return modbus_write_bit(ctx, coil + 1, 1); }, kWriter, state,
                                  counters);
  CHECK(past.error == EMBXILADD);
  CHECK(state.take_requests().empty());
}

TEST_CASE("a coil write that libmodbus refuses is not taken as a write", "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  Link link;
  ServerCounters counters;
  const int coil = state.map().field("recorder_record").address;
  REQUIRE(link.exchange([&](modbus_t* ctx) { return modbus_write_bit(ctx, coil, 1); }, kWriter, state, counters).rc ==
          1);
  REQUIRE(state.take_requests().size() == 1);
  const std::uint64_t writes = counters.writes;
  // Function 05 with the value 0x1234 (only 0x0000 and 0xFF00 are coil values): exception 03.
  bool handled = false;
  const auto reply = link.raw({0x00, 0x07, 0x00, 0x00, 0x00, 0x06, 0x01, 0x05, 0x00,
                               static_cast<std::uint8_t>(coil), 0x12, 0x34},
                              kWriter, state, counters, &handled);
  CHECK(handled);
  REQUIRE(reply.size() == 9);
  CHECK(reply[7] == 0x85);
  CHECK(reply[8] == MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
  CHECK(counters.writes == writes);
  CHECK(state.take_requests().empty());  // no stop: the coil is still 1
  std::uint8_t bits[1] = {0};
  state.copy_out(nullptr, bits);
  CHECK(bits[0] == 1);
}

TEST_CASE("a frame whose MBAP header is not Modbus closes the connection unanswered", "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  Link link;
  ServerCounters counters;
  bool handled = true;
  // Read holding registers 0..5 with protocol id 1.
  const auto reply = link.raw({0x00, 0x01, 0x00, 0x01, 0x00, 0x06, 0x01, 0x03, 0x00, 0x00, 0x00, 0x06}, kReader,
                              state, counters, &handled);
  CHECK_FALSE(handled);
  CHECK(reply.empty());
  CHECK(counters.malformed == 1);

  // The same request with a length field that does not count its bytes.
  const auto wrong_length = link.raw({0x00, 0x02, 0x00, 0x00, 0x00, 0x09, 0x01, 0x03, 0x00, 0x00, 0x00, 0x06},
                                     kReader, state, counters, &handled);
  CHECK_FALSE(handled);
  CHECK(wrong_length.empty());
  CHECK(counters.malformed == 2);

  // And as it should be: answered.
  const auto good = link.raw({0x00, 0x03, 0x00, 0x00, 0x00, 0x06, 0x01, 0x03, 0x00, 0x00, 0x00, 0x06}, kReader, state,
                             counters, &handled);
  CHECK(handled);
  REQUIRE(good.size() == 9 + 12);
  CHECK(good[1] == 0x03);  // transaction id echoed
  CHECK(good[7] == 0x03);
  CHECK(good[8] == 12);
  CHECK(counters.requests == 1);
}

TEST_CASE("a write with a count the protocol does not allow gets illegal data value and changes nothing",
          "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  const std::vector<std::uint16_t> before = image_of(state);
  Link link;
  ServerCounters counters;
  bool handled = false;
  // Write multiple registers at plc_strip_commit (400), count 0, byte count 0.
  const auto reply = link.raw({0x00, 0x04, 0x00, 0x00, 0x00, 0x07, 0x01, 0x10, 0x01, 0x90, 0x00, 0x00, 0x00}, kWriter,
                              state, counters, &handled);
  CHECK(handled);
  REQUIRE(reply.size() == 9);
  CHECK(reply[7] == 0x90);  // function 0x10 | 0x80
  CHECK(reply[8] == MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE);
  CHECK(image_of(state) == before);
  CHECK(state.take_requests().empty());
}

TEST_CASE("a function the bridge does not serve is answered with illegal function on an open connection",
          "[hmi-bridge][modbus_server]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  Link link;
  ServerCounters counters;
  bool handled = false;

  // Read exception status (07): libmodbus itself does not answer it.
  const auto status = link.raw({0x00, 0x01, 0x00, 0x00, 0x00, 0x02, 0x01, 0x07}, kReader, state, counters, &handled);
  CHECK(handled);
  REQUIRE(status.size() == 9);
  CHECK(status[7] == 0x87);
  CHECK(status[8] == MODBUS_EXCEPTION_ILLEGAL_FUNCTION);

  // Read device identification (2B/0E), a function libmodbus does not size: its MBAP length is
  // right, though longer than what libmodbus read.
  const auto identification =
      link.raw({0x00, 0x02, 0x00, 0x00, 0x00, 0x05, 0x01, 0x2B, 0x0E, 0x01, 0x00}, kReader, state, counters, &handled);
  CHECK(handled);
  REQUIRE(identification.size() == 9);
  CHECK(identification[7] == 0xAB);
  CHECK(identification[8] == MODBUS_EXCEPTION_ILLEGAL_FUNCTION);
  CHECK(counters.malformed == 0);

  // The connection is still in step: the next request is answered.
  std::uint16_t heartbeat = 0xFFFF;
  const auto read = link.exchange([&](modbus_t* ctx) { return modbus_read_registers(ctx, 0, 1, &heartbeat); },
                                  kReader, state, counters);
  CHECK(read.rc == 1);
  CHECK(heartbeat == 0);
}
