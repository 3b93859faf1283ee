#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <limits>

#include "flatsight/acquisition/rate_control.hpp"
#include "flatsight/acquisition/sources.hpp"

using namespace flatsight::acquisition;

TEST_CASE("the frame rate is the speed times the frames per metre inside the camera's limits",
          "[acquisition]") {
  const RateLimits limits{5.0, 250.0};
  CHECK(frame_rate_for_speed(2.0, 20.0, limits) == Approx(40.0));
  CHECK(frame_rate_for_speed(3.3334, 20.0, limits) == Approx(66.668));
  CHECK(frame_rate_for_speed(0.1, 20.0, limits) == Approx(5.0));    // below: clamped up
  CHECK(frame_rate_for_speed(50.0, 20.0, limits) == Approx(250.0));  // above: clamped down
}

TEST_CASE("a standing, reversing or unknown speed gives the camera's lowest rate", "[acquisition]") {
  const RateLimits limits{7.5, 100.0};
  CHECK(frame_rate_for_speed(0.0, 20.0, limits) == Approx(7.5));
  CHECK(frame_rate_for_speed(-1.0, 20.0, limits) == Approx(7.5));
  CHECK(frame_rate_for_speed(std::numeric_limits<double>::quiet_NaN(), 20.0, limits) == Approx(7.5));
  CHECK(frame_rate_for_speed(std::numeric_limits<double>::infinity(), 20.0, limits) == Approx(7.5));
  CHECK(frame_rate_for_speed(2.0, 0.0, limits) == Approx(7.5));
}

TEST_CASE("the rate is re-programmed only when it moves by more than the tolerance", "[acquisition]") {
  CHECK(rate_change_needed(0.0, 40.0, 0.02));  // nothing set yet
  CHECK_FALSE(rate_change_needed(40.0, 40.5, 0.02));
  CHECK(rate_change_needed(40.0, 41.0, 0.02));
  CHECK(rate_change_needed(40.0, 39.0, 0.02));
  CHECK(rate_change_needed(40.0, 40.01, 0.0));
}

TEST_CASE("reconnection delays double up to the maximum and start again after a success",
          "[acquisition]") {
  Backoff backoff(0.5, 3.0);
  CHECK(backoff.next_s() == Approx(0.5));
  CHECK(backoff.next_s() == Approx(1.0));
  CHECK(backoff.next_s() == Approx(2.0));
  CHECK(backoff.next_s() == Approx(3.0));
  CHECK(backoff.next_s() == Approx(3.0));
  CHECK(backoff.attempts() == 5);
  backoff.reset();
  CHECK(backoff.attempts() == 0);
  CHECK(backoff.next_s() == Approx(0.5));
}

TEST_CASE("Modbus registers decode in every format and word order", "[acquisition][modbus]") {
  const std::uint16_t one[2] = {0xFFFE, 0};
  CHECK(decode_registers(one, "uint16", "big") == 65534.0);
  CHECK(decode_registers(one, "int16", "big") == -2.0);
  const std::uint16_t big[2] = {0x0001, 0x0002};
  CHECK(decode_registers(big, "uint32", "big") == 65538.0);
  CHECK(decode_registers(big, "uint32", "little") == 131073.0);
  const std::uint16_t neg[2] = {0xFFFF, 0xFFFF};
  CHECK(decode_registers(neg, "int32", "big") == -1.0);
  // 2.5f = 0x40200000
  const std::uint16_t f[2] = {0x4020, 0x0000};
  CHECK(decode_registers(f, "float32", "big") == 2.5);
  const std::uint16_t fl[2] = {0x0000, 0x4020};
  CHECK(decode_registers(fl, "float32", "little") == 2.5);
}
