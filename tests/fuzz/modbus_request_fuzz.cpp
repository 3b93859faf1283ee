/// libFuzzer target for the PLC bridge's request handling: libmodbus's modbus_receive framing a
/// byte stream from a client, then flatsight::bridge::handle_request checking the write rules,
/// answering and taking writes into the register image. Built by build_and_run.sh with clang and
/// -fsanitize=fuzzer,address,undefined; never part of the CMake build.
///
/// Input: the first byte chooses the client (bit 0 set: a client on the write allowlist); the rest
/// is what that client sends on its TCP connection, any number of MBAP frames. Besides the
/// sanitizers, every request is checked against the bridge's promises, and a broken promise
/// aborts (a finding):
///  - a client that may not write changes nothing and causes no request to DDS;
///  - an allowed client changes only registers and coils of fields the PLC writes;
///  - a strip-data request always carries a non-zero commit value.

#include <fcntl.h>
#include <modbus.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "bridge_state.hpp"
#include "modbus_server.hpp"
#include "register_map.hpp"

using namespace flatsight::bridge;

namespace {

/// More than this of one input is not sent: it would only fill the socket buffer.
constexpr std::size_t kMaxStreamBytes = 16384;

void require(bool ok, const char* promise) {
  if (!ok) {
    std::fprintf(stderr, "modbus_request_fuzz: broken promise: %s\n", promise);
    std::abort();
  }
}

/// The default map, built once: every input starts from the same image.
const RegisterMap& default_map() {
  static const RegisterMap map = [] {
    std::string error;
    auto built = RegisterMap::build(MapOptions{}, &error);
    if (!built) {
      std::fprintf(stderr, "modbus_request_fuzz: default map: %s\n", error.c_str());
      std::abort();
    }
    return *built;
  }();
  return map;
}

/// Index ranges [begin, end) of the image, holding registers and coils, that no PLC-written field
/// covers: what no request may change. Compared with memcmp, so that the check adds no coverage
/// features of its own.
struct ReadOnly {
  std::size_t holding_size = 0, coil_size = 0;
  std::vector<std::pair<std::size_t, std::size_t>> holding, coils;
};

std::vector<std::pair<std::size_t, std::size_t>> runs_of_false(const std::vector<bool>& writable) {
  std::vector<std::pair<std::size_t, std::size_t>> runs;
  for (std::size_t i = 0; i < writable.size(); ++i) {
    if (writable[i]) continue;
    if (!runs.empty() && runs.back().second == i) {
      runs.back().second = i + 1;
    } else {
      runs.emplace_back(i, i + 1);
    }
  }
  return runs;
}

const ReadOnly& read_only() {
  static const ReadOnly r = [] {
    const RegisterMap& map = default_map();
    std::vector<bool> holding(static_cast<std::size_t>(map.holding_end() - map.holding_begin()), false);
    std::vector<bool> coils(static_cast<std::size_t>(std::max(0, map.coil_end() - map.coil_begin())), false);
    for (const Field& f : map.fields()) {
      if (!f.plc_writes) continue;
      for (int a = f.address; a < f.address + f.count; ++a) {
        if (f.table == Table::kHolding) {
          holding[static_cast<std::size_t>(a - map.holding_begin())] = true;
        } else {
          coils[static_cast<std::size_t>(a - map.coil_begin())] = true;
        }
      }
    }
    ReadOnly out;
    out.holding_size = holding.size();
    out.coil_size = coils.size();
    out.holding = runs_of_false(holding);
    out.coils = runs_of_false(coils);
    return out;
  }();
  return r;
}

/// Reads whatever the server answered, so that its writes never block.
void drain(int fd) {
  char buffer[4096];
  while (read(fd, buffer, sizeof buffer) > 0) {
  }
}

struct Image {
  std::vector<std::uint16_t> holding;
  std::vector<std::uint8_t> coils;
};

void snapshot(const BridgeState& state, Image& image) {
  image.holding.resize(read_only().holding_size);
  image.coils.resize(read_only().coil_size);
  state.copy_out(image.holding.data(), image.coils.data());
}

template <typename T>
bool same(const std::vector<T>& a, const std::vector<T>& b, std::size_t begin, std::size_t end) {
  return std::memcmp(a.data() + begin, b.data() + begin, (end - begin) * sizeof(T)) == 0;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const ClientInfo client{"fuzz", (data[0] & 1u) != 0};
  const std::uint8_t* stream = data + 1;
  const std::size_t stream_size = std::min(size - 1, kMaxStreamBytes);

  int fds[2];
  require(socketpair(AF_UNIX, SOCK_STREAM, 0, fds) == 0, "a socket pair can be made");
  const int peer = fds[0];    // the client's end: the input goes in, the replies come out
  const int server = fds[1];  // the bridge's end
  for (std::size_t sent = 0; sent < stream_size;) {
    const ssize_t n = write(peer, stream + sent, stream_size - sent);
    require(n > 0, "the input fits into the socket buffer");
    sent += static_cast<std::size_t>(n);
  }
  // End of input is end of stream: modbus_receive sees EOF instead of waiting for a time-out.
  shutdown(peer, SHUT_WR);
  fcntl(peer, F_SETFL, fcntl(peer, F_GETFL) | O_NONBLOCK);

  modbus_t* ctx = modbus_new_tcp_pi("127.0.0.1", "0");
  require(ctx != nullptr, "a TCP context can be made");
  modbus_set_socket(ctx, server);
  modbus_set_byte_timeout(ctx, 0, 1000);
  modbus_set_indication_timeout(ctx, 0, 1000);
  // libmodbus sleeps one response time-out before it flushes a bad count or an unknown function.
  modbus_set_response_timeout(ctx, 0, 1);

  BridgeState state(default_map(), StateOptions{}, 0);
  ReplyMapping mapping(state.map());
  ServerCounters counters;
  std::vector<std::uint8_t> request(MODBUS_TCP_MAX_ADU_LENGTH);
  std::uint64_t handled = 0;
  Image before, after;
  for (;;) {
    const int n = modbus_receive(ctx, request.data());
    if (n <= 0) break;
    snapshot(state, before);
    const bool keep = handle_request(ctx, mapping, request.data(), n, client, state, counters);
    ++handled;
    drain(peer);
    snapshot(state, after);
    const std::vector<PlcRequest> requests = state.take_requests();

    if (!client.may_write) {
      require(same(after.holding, before.holding, 0, after.holding.size()) &&
                  same(after.coils, before.coils, 0, after.coils.size()),
              "a client that may not write changes nothing");
      require(requests.empty(), "a client that may not write causes no request");
    }
    for (const auto& [begin, end] : read_only().holding) {
      require(same(after.holding, before.holding, begin, end), "only registers the PLC writes change");
    }
    for (const auto& [begin, end] : read_only().coils) {
      require(same(after.coils, before.coils, begin, end), "only coils the PLC writes change");
    }
    for (const PlcRequest& r : requests) {
      require(r.kind != PlcRequest::Kind::kStripData || r.commit != 0, "a strip-data request has a commit value");
    }
    if (!keep) break;
  }
  require(counters.requests + counters.malformed == handled, "every frame handled is counted");
  require(counters.writes_refused == 0 || !client.may_write, "an allowed client's writes are not refused");

  modbus_set_socket(ctx, -1);
  modbus_free(ctx);
  close(server);
  close(peer);
  return 0;
}
