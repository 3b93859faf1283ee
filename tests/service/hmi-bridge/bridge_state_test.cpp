#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "bridge_state.hpp"
#include "register_map.hpp"

using namespace flatsight::bridge;

namespace {

constexpr std::int64_t kStartNs = 1'000'000'000'000;  // any origin: the state only uses differences

std::int64_t at_s(double seconds) { return kStartNs + std::llround(seconds * 1e9); }

RegisterMap default_map() {
  std::string error;
  auto map = RegisterMap::build(MapOptions{}, &error);
  INFO(error);
  REQUIRE(map.has_value());
  return *map;
}

/// A copy of the state's image, read through the map's encodings.
struct Image {
  explicit Image(const BridgeState& state)
      : map(state.map()),
        holding(static_cast<std::size_t>(map.holding_end() - map.holding_begin())),
        coils(static_cast<std::size_t>(map.coil_end() - map.coil_begin())) {
    state.copy_out(holding.data(), coils.data());
  }
  RegisterWriter view() { return RegisterWriter(map, holding.data(), map.holding_begin()); }
  std::uint16_t u16(const std::string& name) { return view().get_uint16(map.field(name)); }
  double value(const std::string& name) { return view().get_value(map.field(name)); }

  const RegisterMap& map;
  std::vector<std::uint16_t> holding;
  std::vector<std::uint8_t> coils;
};

bool bit(const BridgeState& state, int b) { return (state.status() >> b) & 1u; }

ProfileValues profile(const std::string& strip_id = "S-1") {
  ProfileValues p;
  p.strip_id = strip_id;
  p.interval = 3;
  p.zone_iunits = {1.0f, 2.0f};
  return p;
}

StateOptions options(double stale_periods, double stale_min_s, double speed_timeout_s = 1.0) {
  StateOptions o;
  o.stale_periods = stale_periods;
  o.stale_min_s = stale_min_s;
  o.speed_timeout_s = speed_timeout_s;
  return o;
}

}  // namespace

TEST_CASE("the sequence counts profiles from 1 and wraps from 65535 to 1, never 0", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  CHECK(state.sequence() == 0);
  CHECK(Image(state).u16("sequence_begin") == 0);
  const ProfileValues p = profile();
  state.set_profile(p, true, 0.1, at_s(0.1));
  CHECK(state.sequence() == 1);
  state.set_profile(p, true, 0.1, at_s(0.2));
  CHECK(state.sequence() == 2);
  for (int i = 3; i <= 65535; ++i) state.set_profile(p, true, 0.1, at_s(0.2));
  CHECK(state.sequence() == 65535);
  state.set_profile(p, true, 0.1, at_s(0.3));
  CHECK(state.sequence() == 1);
  Image image(state);
  CHECK(image.u16("sequence_begin") == 1);
  CHECK(image.u16("sequence_end") == 1);
}

TEST_CASE("after a profile both sequence registers hold its counter and the block its values",
          "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  ProfileValues p = profile("C-4711");
  p.speed_mps = 2.5;
  state.set_profile(p, true, 0.4, at_s(1.0));
  state.set_profile(p, true, 0.4, at_s(1.4));
  Image image(state);
  CHECK(image.u16("sequence_begin") == 2);
  CHECK(image.u16("sequence_end") == 2);
  CHECK(image.view().get_ascii(image.map.field("strip_id")) == "C-4711");
  CHECK(image.value("speed_mps") == 2.5);
  CHECK(image.u16("zone_count") == 2);
}

TEST_CASE("the heartbeat counts 100 ms steps since the start and wraps at 65536", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  CHECK(Image(state).u16("heartbeat") == 0);
  state.tick(at_s(0.099));
  CHECK(Image(state).u16("heartbeat") == 0);
  state.tick(at_s(0.1));
  CHECK(Image(state).u16("heartbeat") == 1);
  state.tick(at_s(2.55));
  CHECK(Image(state).u16("heartbeat") == 25);
  state.tick(at_s(6553.5));
  CHECK(Image(state).u16("heartbeat") == 65535);
  state.tick(at_s(6553.6));
  CHECK(Image(state).u16("heartbeat") == 0);
}

TEST_CASE("a tick that moves the heartbeat counts as a change of the image", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  const std::uint64_t v0 = state.wait_change(0, std::chrono::milliseconds(0));
  state.tick(at_s(0.05));  // same count, same status: no change
  CHECK(state.wait_change(v0, std::chrono::milliseconds(0)) == v0);
  state.tick(at_s(0.1));
  const std::uint64_t v1 = state.wait_change(v0, std::chrono::milliseconds(0));
  CHECK(v1 != v0);
  state.set_profile(profile(), true, 0.1, at_s(0.15));
  CHECK(state.wait_change(v1, std::chrono::milliseconds(0)) != v1);
}

TEST_CASE("before the first profile the block is stale and not valid, and the bridge runs",
          "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  state.tick(at_s(0.1));
  CHECK(bit(state, status_bit::kRunning));
  CHECK(bit(state, status_bit::kStale));
  CHECK_FALSE(bit(state, status_bit::kProfileValid));
  CHECK(Image(state).u16("recorder_state") == 0xFFFF);  // no recorder seen yet
}

TEST_CASE("a profile is valid until two median gaps have passed without a new one", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), options(2.0, 0.0), kStartNs);
  // Gaps 1 s, 1 s and 5 s: the median is 1 s (the mean would be 2.3 s); the intervals' own
  // duration (0.2 s) no longer counts once gaps are measured.
  for (const double t : {0.0, 1.0, 2.0, 7.0}) state.set_profile(profile(), true, 0.2, at_s(t));
  CHECK(bit(state, status_bit::kProfileValid));
  CHECK_FALSE(bit(state, status_bit::kStale));
  state.tick(at_s(7.0 + 1.9));
  CHECK(bit(state, status_bit::kProfileValid));
  CHECK_FALSE(bit(state, status_bit::kStale));
  state.tick(at_s(7.0 + 2.1));
  CHECK(bit(state, status_bit::kStale));
  CHECK_FALSE(bit(state, status_bit::kProfileValid));
  // A new profile makes it fresh again.
  state.set_profile(profile(), true, 0.2, at_s(9.5));
  CHECK(bit(state, status_bit::kProfileValid));
  CHECK_FALSE(bit(state, status_bit::kStale));
}

TEST_CASE("with one profile only, its interval's duration is the period", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), options(2.0, 0.1), kStartNs);
  state.set_profile(profile(), true, 0.4, at_s(1.0));
  state.tick(at_s(1.0 + 0.7));
  CHECK_FALSE(bit(state, status_bit::kStale));
  state.tick(at_s(1.0 + 0.9));
  CHECK(bit(state, status_bit::kStale));
}

TEST_CASE("the stale bound is never shorter than stale_min_s", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), options(2.0, 0.5), kStartNs);
  for (const double t : {0.0, 0.1, 0.2, 0.3}) state.set_profile(profile(), true, 0.1, at_s(t));
  state.tick(at_s(0.3 + 0.4));  // two periods (0.2 s) are long gone, the floor is not
  CHECK_FALSE(bit(state, status_bit::kStale));
  CHECK(bit(state, status_bit::kProfileValid));
  state.tick(at_s(0.3 + 0.6));
  CHECK(bit(state, status_bit::kStale));
}

TEST_CASE("a new strip measures its period afresh", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), options(2.0, 0.0), kStartNs);
  for (const double t : {0.0, 1.0, 2.0}) state.set_profile(profile(), true, 0.2, at_s(t));
  state.tick(at_s(2.5));
  CHECK_FALSE(bit(state, status_bit::kStale));  // 2 x 1 s
  state.set_strip_present(true);                // gaps forgotten: 2 x 0.2 s
  state.tick(at_s(2.5));
  CHECK(bit(state, status_bit::kStale));
}

TEST_CASE("an unusable profile is written but does not set profile_valid", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  state.set_profile(profile(), true, 0.5, at_s(1.0));
  CHECK(bit(state, status_bit::kProfileValid));
  state.set_profile(profile("S-2"), false, 0.5, at_s(1.5));
  CHECK_FALSE(bit(state, status_bit::kProfileValid));
  CHECK_FALSE(bit(state, status_bit::kStale));
  CHECK(state.sequence() == 2);
  Image image(state);
  CHECK(image.view().get_ascii(image.map.field("strip_id")) == "S-2");
}

TEST_CASE("speed_valid and the line speed expire after speed_timeout_s", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), options(2.0, 0.5, 1.0), kStartNs);
  state.set_speed(2.5, true, at_s(1.0));
  state.tick(at_s(1.5));
  CHECK(bit(state, status_bit::kSpeedValid));
  CHECK(Image(state).value("line_speed_mps") == 2.5);
  state.tick(at_s(2.1));
  CHECK_FALSE(bit(state, status_bit::kSpeedValid));
  CHECK(Image(state).value("line_speed_mps") == 0.0);

  state.set_speed(3.0, true, at_s(3.0));
  state.tick(at_s(3.1));
  CHECK(bit(state, status_bit::kSpeedValid));
  state.set_speed(3.0, false, at_s(3.2));  // an invalid sample: no speed at once
  state.tick(at_s(3.2));
  CHECK_FALSE(bit(state, status_bit::kSpeedValid));
  CHECK(Image(state).value("line_speed_mps") == 0.0);
}

TEST_CASE("the line state sets its own status bits and registers", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  state.set_strip_present(true);
  state.set_recorder_state(1);
  state.set_service_degraded(true);
  state.set_plc_link(true);
  state.acknowledge_strip_data(9);
  state.tick(at_s(0.1));
  CHECK(bit(state, status_bit::kStripPresent));
  CHECK(bit(state, status_bit::kRecorderRecording));
  CHECK(bit(state, status_bit::kServiceDegraded));
  CHECK(bit(state, status_bit::kPlcLinkUp));
  CHECK(Image(state).u16("recorder_state") == 1);
  CHECK(Image(state).u16("strip_data_ack") == 9);

  state.set_strip_present(false);
  state.set_recorder_state(2);  // playing is not recording
  state.set_service_degraded(false);
  state.set_plc_link(false);
  state.tick(at_s(0.2));
  CHECK_FALSE(bit(state, status_bit::kStripPresent));
  CHECK_FALSE(bit(state, status_bit::kRecorderRecording));
  CHECK_FALSE(bit(state, status_bit::kServiceDegraded));
  CHECK_FALSE(bit(state, status_bit::kPlcLinkUp));
  CHECK(bit(state, status_bit::kRunning));
  CHECK(Image(state).u16("recorder_state") == 2);
  state.set_recorder_state(-1);
  CHECK(Image(state).u16("recorder_state") == 0xFFFF);
}

TEST_CASE("a new non-zero strip commit yields one request with the strip data, a repeat none",
          "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  const RegisterMap& map = state.map();
  Image written(state);
  auto w = written.view();
  const Field& commit = map.field("plc_strip_commit");
  const Field& thickness = map.field("plc_thickness_mm");
  const int count = thickness.address + thickness.count - commit.address;
  w.put_ascii(map.field("plc_strip_id"), "C-4711");
  w.put_value(map.field("plc_width_mm"), 1250.0);
  w.put_value(thickness, 2.5);
  w.put_uint16(commit, 5);
  state.apply_plc_write(Table::kHolding, commit.address, count, written.holding.data(), written.coils.data(),
                        "127.0.0.1:50122");
  auto requests = state.take_requests();
  REQUIRE(requests.size() == 1);
  CHECK(requests[0].kind == PlcRequest::Kind::kStripData);
  CHECK(requests[0].commit == 5);
  CHECK(requests[0].strip_id == "C-4711");
  CHECK(requests[0].width_mm == 1250.0);
  CHECK(requests[0].thickness_mm == 2.5);
  CHECK(requests[0].client == "127.0.0.1:50122");
  CHECK(Image(state).view().get_ascii(map.field("plc_strip_id")) == "C-4711");  // taken into the image
  CHECK(state.take_requests().empty());  // taken once

  state.apply_plc_write(Table::kHolding, commit.address, 1, written.holding.data(), written.coils.data(), "x");
  CHECK(state.take_requests().empty());  // the same value again

  w.put_uint16(commit, 0);
  state.apply_plc_write(Table::kHolding, commit.address, 1, written.holding.data(), written.coils.data(), "x");
  CHECK(state.take_requests().empty());  // zero is never a commit

  w.put_uint16(commit, 6);
  w.put_ascii(map.field("plc_strip_id"), "C-4712");
  // Only the id registers written: the commit register is not, so nothing is committed yet.
  state.apply_plc_write(Table::kHolding, map.field("plc_strip_id").address, map.field("plc_strip_id").count,
                        written.holding.data(), written.coils.data(), "x");
  CHECK(state.take_requests().empty());
  state.apply_plc_write(Table::kHolding, commit.address, 1, written.holding.data(), written.coils.data(), "x");
  requests = state.take_requests();
  REQUIRE(requests.size() == 1);
  CHECK(requests[0].commit == 6);
  CHECK(requests[0].strip_id == "C-4712");
}

TEST_CASE("the recorder coil starts a recording on 0 to 1 and stops it on 1 to 0", "[hmi-bridge][bridge_state]") {
  BridgeState state(default_map(), StateOptions{}, kStartNs);
  const Field& record = state.map().field("recorder_record");
  Image written(state);
  const auto write_coil = [&](std::uint8_t v) {
    written.coils[static_cast<std::size_t>(record.address - state.map().coil_begin())] = v;
    state.apply_plc_write(Table::kCoil, record.address, 1, written.holding.data(), written.coils.data(), "plc");
    return state.take_requests();
  };
  auto requests = write_coil(1);
  REQUIRE(requests.size() == 1);
  CHECK(requests[0].kind == PlcRequest::Kind::kRecorderStart);
  CHECK(requests[0].client == "plc");
  CHECK(Image(state).coils[0] == 1);
  CHECK(write_coil(1).empty());
  requests = write_coil(0);
  REQUIRE(requests.size() == 1);
  CHECK(requests[0].kind == PlcRequest::Kind::kRecorderStop);
  CHECK(write_coil(0).empty());
  CHECK(Image(state).coils[0] == 0);
}
