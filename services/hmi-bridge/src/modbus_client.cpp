#include "modbus_client.hpp"

#include <modbus.h>

#include <algorithm>
#include <cerrno>
#include <chrono>

#include "flatsight/common/clock.hpp"

namespace flatsight::bridge {

namespace {

/// The holding registers of fields that satisfy `pick`, merged into contiguous ranges.
template <typename Pick>
std::vector<std::pair<int, int>> ranges_of(const RegisterMap& map, Pick pick) {
  std::vector<std::pair<int, int>> r;
  for (const Field& f : map.fields()) {
    if (f.table == Table::kHolding && pick(f)) r.emplace_back(f.address, f.address + f.count);
  }
  std::sort(r.begin(), r.end());
  std::vector<std::pair<int, int>> merged;
  for (const auto& x : r) {
    if (!merged.empty() && merged.back().second == x.first) {
      merged.back().second = x.second;
    } else {
      merged.push_back(x);
    }
  }
  return merged;
}

constexpr std::int64_t kPeriodNs = 100'000'000;

}  // namespace

PlcWriter::PlcWriter(ClientOptions options, BridgeState& state) : options_(std::move(options)), state_(state) {
  status_ranges_ = ranges_of(state_.map(), [](const Field& f) { return !f.in_profile_block && !f.plc_writes; });
  command_ranges_ = ranges_of(state_.map(), [](const Field& f) { return f.plc_writes; });
}

PlcWriter::~PlcWriter() { stop(); }

void PlcWriter::start() { thread_ = std::thread([this] { run(); }); }

void PlcWriter::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (ctx_ != nullptr) {
    modbus_close(ctx_);
    modbus_free(ctx_);
    ctx_ = nullptr;
  }
}

std::string PlcWriter::endpoint() const {
  if (options_.transport == "rtu") return "rtu " + options_.device + " unit " + std::to_string(options_.unit_id);
  return "tcp " + options_.host + ":" + std::to_string(options_.port) + " unit " + std::to_string(options_.unit_id);
}

std::string PlcWriter::last_error() const {
  std::lock_guard lock(error_mutex_);
  return last_error_;
}

bool PlcWriter::connect() {
  ctx_ = options_.transport == "rtu"
             ? modbus_new_rtu(options_.device.c_str(), options_.baud, options_.parity, options_.data_bits,
                              options_.stop_bits)
             : modbus_new_tcp_pi(options_.host.c_str(), std::to_string(options_.port).c_str());
  if (ctx_ == nullptr) return false;
  modbus_set_slave(ctx_, options_.unit_id);
  modbus_set_response_timeout(ctx_, static_cast<std::uint32_t>(options_.timeout_ms / 1000),
                              static_cast<std::uint32_t>((options_.timeout_ms % 1000) * 1000));
  if (modbus_connect(ctx_) == -1) {
    std::lock_guard lock(error_mutex_);
    last_error_ = "cannot connect to the PLC at " + endpoint() + ": " + modbus_strerror(errno);
    modbus_free(ctx_);
    ctx_ = nullptr;
    return false;
  }
  {
    std::lock_guard lock(error_mutex_);
    last_error_.clear();
  }
  return true;
}

void PlcWriter::drop(const char* what) {
  const int e = errno;
  if (e == ETIMEDOUT) {
    ++counters_.timeouts;
  } else {
    ++counters_.errors;
  }
  {
    std::lock_guard lock(error_mutex_);
    last_error_ = std::string(what) + " " + endpoint() + ": " + modbus_strerror(e);
  }
  ++counters_.disconnects;
  modbus_close(ctx_);
  modbus_free(ctx_);
  ctx_ = nullptr;
  state_.set_plc_link(false);
}

bool PlcWriter::write_range(const std::vector<std::uint16_t>& image, int begin, int end) {
  const int base = state_.map().holding_begin();
  for (int a = begin; a < end; a += MODBUS_MAX_WRITE_REGISTERS) {
    const int n = std::min(MODBUS_MAX_WRITE_REGISTERS, end - a);
    ++counters_.requests;
    if (modbus_write_registers(ctx_, a, n, image.data() + (a - base)) != n) return false;
  }
  return true;
}

bool PlcWriter::poll_commands(std::vector<std::uint16_t>& image, std::vector<std::uint8_t>& coils) {
  const RegisterMap& map = state_.map();
  const int base = map.holding_begin();
  for (const auto& [begin, end] : command_ranges_) {
    for (int a = begin; a < end; a += MODBUS_MAX_READ_REGISTERS) {
      const int n = std::min(MODBUS_MAX_READ_REGISTERS, end - a);
      ++counters_.requests;
      if (modbus_read_registers(ctx_, a, n, image.data() + (a - base)) != n) return false;
    }
    state_.apply_plc_write(Table::kHolding, begin, end - begin, image.data(), coils.data(), "plc " + endpoint());
  }
  const int ncoils = map.coil_end() - map.coil_begin();
  if (ncoils > 0) {
    ++counters_.requests;
    if (modbus_read_bits(ctx_, map.coil_begin(), ncoils, coils.data()) != ncoils) return false;
    state_.apply_plc_write(Table::kCoil, map.coil_begin(), ncoils, image.data(), coils.data(), "plc " + endpoint());
  }
  return true;
}

void PlcWriter::run() {
  const RegisterMap& map = state_.map();
  std::vector<std::uint16_t> image(static_cast<std::size_t>(map.holding_end() - map.holding_begin()));
  std::vector<std::uint8_t> coils(static_cast<std::size_t>(std::max(0, map.coil_end() - map.coil_begin())) + 1);
  double backoff_s = options_.reconnect_initial_s;
  std::uint64_t seen = 0;
  std::uint16_t written_sequence = 0;
  std::int64_t next_status_ns = 0;
  while (!stop_) {
    if (ctx_ == nullptr) {
      if (!connect()) {
        ++counters_.connect_failures;
        const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(backoff_s);
        while (!stop_ && std::chrono::steady_clock::now() < until) {
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
        }
        backoff_s = std::min(options_.reconnect_max_s, backoff_s * 2.0);
        continue;
      }
      ++counters_.connects;
      backoff_s = options_.reconnect_initial_s;
      written_sequence = 0;  // a new connection (perhaps a restarted PLC) gets the block again
      next_status_ns = 0;
      state_.set_plc_link(true);
    }
    seen = state_.wait_change(seen, std::chrono::milliseconds(20));
    state_.copy_out(image.data(), nullptr);
    const std::uint16_t sequence = state_.sequence();
    if (sequence != 0 && sequence != written_sequence) {
      // The image may hold a newer block than `sequence` said: both sequence registers come from
      // the same copy, so what is written is one block either way.
      if (!write_range(image, map.block_begin(), map.block_end())) {
        drop("cannot write the profile block to");
        continue;
      }
      const std::uint16_t now_written =
          image[static_cast<std::size_t>(map.field("sequence_begin").address - map.holding_begin())];
      // Sequences run 1..65535: the distance from the last block written, less one, was skipped.
      if (written_sequence != 0) {
        const int distance = (now_written - written_sequence + 65535) % 65535;
        if (distance > 1) counters_.blocks_skipped += static_cast<std::uint64_t>(distance - 1);
      }
      written_sequence = now_written;
      ++counters_.blocks_written;
    }
    const std::int64_t now = common::monotonic_ns();
    if (now >= next_status_ns) {
      next_status_ns = now + kPeriodNs;
      bool ok = true;
      for (const auto& [begin, end] : status_ranges_) ok = ok && write_range(image, begin, end);
      if (!ok) {
        drop("cannot write the status to");
        continue;
      }
      if (options_.read_commands && !poll_commands(image, coils)) {
        drop("cannot read the command registers of");
        continue;
      }
    }
  }
}

}  // namespace flatsight::bridge
