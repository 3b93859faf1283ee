// The strip speed from a Modbus TCP register of a velocimeter or the PLC (libmodbus).
#include <modbus.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "flatsight/acquisition/sources.hpp"
#include "flatsight/common/clock.hpp"

namespace flatsight::acquisition {

double decode_registers(const std::uint16_t* r, const std::string& format, const std::string& word_order) {
  if (format == "uint16") return static_cast<double>(r[0]);
  if (format == "int16") return static_cast<double>(static_cast<std::int16_t>(r[0]));
  const std::uint32_t hi = word_order == "big" ? r[0] : r[1];
  const std::uint32_t lo = word_order == "big" ? r[1] : r[0];
  const std::uint32_t bits = (hi << 16) | lo;
  if (format == "uint32") return static_cast<double>(bits);
  if (format == "int32") return static_cast<double>(static_cast<std::int32_t>(bits));
  float f = 0.0f;
  std::memcpy(&f, &bits, sizeof(f));
  return static_cast<double>(f);
}

namespace {

class ModbusSpeed final : public SpeedSource {
 public:
  explicit ModbusSpeed(const ModbusConfig& config)
      : config_(config),
        count_(config.format == "uint16" || config.format == "int16" ? 1 : 2),
        name_("modbus:" + config.host + ":" + std::to_string(config.port) + "/" + config.table + ":" +
              std::to_string(config.address)) {
    if (name_.size() > 64) name_.resize(64);
  }
  ~ModbusSpeed() override { disconnect(); }

  std::string name() const override { return name_; }

  SpeedReadout read() override {
    SpeedReadout out;
    if (ctx_ == nullptr && !connect(&out.error)) {
      out.stamp_ns = common::monotonic_ns();
      return out;
    }
    std::uint16_t registers[2] = {0, 0};
    const std::int64_t before = common::monotonic_ns();
    const int rc = config_.table == "holding" ? modbus_read_registers(ctx_, config_.address, count_, registers)
                                              : modbus_read_input_registers(ctx_, config_.address, count_, registers);
    const std::int64_t after = common::monotonic_ns();
    out.stamp_ns = before + (after - before) / 2;
    if (rc != count_) {
      out.error = std::string("no answer from ") + name_ + ": " + modbus_strerror(errno);
      // A late answer must not be taken for the next request's: start a fresh connection.
      disconnect();
      return out;
    }
    const double raw = decode_registers(registers, config_.format, config_.word_order);
    out.speed_mps = raw * config_.scale + config_.offset;
    if (!std::isfinite(out.speed_mps) || std::abs(out.speed_mps) > config_.max_speed_mps) {
      out.error = "implausible speed " + std::to_string(out.speed_mps) + " m/s from " + name_;
      return out;
    }
    out.valid = true;
    return out;
  }

 private:
  bool connect(std::string* error) {
    ctx_ = modbus_new_tcp_pi(config_.host.c_str(), std::to_string(config_.port).c_str());
    if (ctx_ == nullptr) {
      *error = "cannot create Modbus context for " + name_ + ": " + modbus_strerror(errno);
      return false;
    }
    modbus_set_slave(ctx_, config_.unit_id);
    const auto sec = static_cast<std::uint32_t>(config_.timeout_ms / 1000);
    const auto usec = static_cast<std::uint32_t>((config_.timeout_ms % 1000) * 1000);
    modbus_set_response_timeout(ctx_, sec, usec);
    if (modbus_connect(ctx_) == -1) {
      *error = "cannot connect to " + name_ + ": " + modbus_strerror(errno);
      modbus_free(ctx_);
      ctx_ = nullptr;
      return false;
    }
    return true;
  }

  void disconnect() {
    if (ctx_ == nullptr) return;
    modbus_close(ctx_);
    modbus_free(ctx_);
    ctx_ = nullptr;
  }

  ModbusConfig config_;
  int count_;
  std::string name_;
  modbus_t* ctx_ = nullptr;
};

}  // namespace

std::unique_ptr<SpeedSource> make_modbus_speed(const ModbusConfig& config) {
  return std::make_unique<ModbusSpeed>(config);
}

}  // namespace flatsight::acquisition
