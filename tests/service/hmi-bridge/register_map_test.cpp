#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "register_map.hpp"

using namespace flatsight::bridge;

namespace {

RegisterMap build_map(const MapOptions& options) {
  std::string error;
  auto map = RegisterMap::build(options, &error);
  INFO(error);
  REQUIRE(map.has_value());
  return *map;
}

std::string build_error(const MapOptions& options) {
  std::string error;
  const auto map = RegisterMap::build(options, &error);
  CHECK_FALSE(map.has_value());
  return error;
}

/// Holding registers for a RegisterWriter over the whole map.
std::vector<std::uint16_t> registers_for(const RegisterMap& map) {
  return std::vector<std::uint16_t>(static_cast<std::size_t>(map.holding_end() - map.holding_begin()), 0);
}

std::uint16_t reg(const RegisterMap& map, const std::vector<std::uint16_t>& registers, int address) {
  return registers[static_cast<std::size_t>(address - map.holding_begin())];
}

/// The fields of one area of the default layout, in map order.
std::vector<Field> area(const RegisterMap& map, bool profile_block, bool plc_writes, Table table) {
  std::vector<Field> out;
  for (const Field& f : map.fields()) {
    if (f.table == table && f.in_profile_block == profile_block && f.plc_writes == plc_writes) out.push_back(f);
  }
  return out;
}

void check_contiguous(const std::vector<Field>& fields, int start) {
  REQUIRE_FALSE(fields.empty());
  int next = start;
  for (const Field& f : fields) {
    INFO(f.name);
    CHECK(f.address == next);
    next = f.address + f.count;
  }
}

}  // namespace

TEST_CASE("the default layout puts each area's fields one after another from its start address",
          "[hmi-bridge][register_map]") {
  const RegisterMap map = build_map(MapOptions{});
  check_contiguous(area(map, false, false, Table::kHolding), 0);  // status
  check_contiguous(area(map, true, false, Table::kHolding), 100);  // profile block
  check_contiguous(area(map, false, true, Table::kHolding), 400);  // what the PLC writes
  check_contiguous(area(map, false, true, Table::kCoil), 0);       // coils

  // The documented addresses of the default float32 map.
  CHECK(map.field("heartbeat").address == 0);
  CHECK(map.field("status").address == 1);
  CHECK(map.field("line_speed_mps").address == 2);
  CHECK(map.field("strip_data_ack").address == 4);
  CHECK(map.field("recorder_state").address == 5);
  CHECK(map.field("strip_id").address == 101);
  CHECK(map.field("zone_iunits").address == 142);
  CHECK(map.field("zone_iunits").count == 32);
  CHECK(map.field("sequence_end").address == 198);
  CHECK(map.field("plc_strip_commit").address == 400);
  CHECK(map.field("plc_strip_id").address == 401);
  CHECK(map.field("plc_thickness_mm").address == 435);
  CHECK(map.field("recorder_record").table == Table::kCoil);
  CHECK(map.field("recorder_record").address == 0);
  CHECK(map.holding_begin() == 0);
  CHECK(map.holding_end() == 437);
  CHECK(map.coil_begin() == 0);
  CHECK(map.coil_end() == 1);
}

TEST_CASE("sequence_begin and sequence_end are the first and last registers of the profile block",
          "[hmi-bridge][register_map]") {
  const RegisterMap map = build_map(MapOptions{});
  const Field& begin = map.field("sequence_begin");
  const Field& end = map.field("sequence_end");
  CHECK(map.block_begin() == begin.address);
  CHECK(map.block_end() == end.address + 1);
  CHECK(map.block_end() - map.block_begin() == 99);
  for (const Field& f : map.fields()) {
    if (!f.in_profile_block || &f == &begin || &f == &end) continue;
    INFO(f.name);
    CHECK(f.address > begin.address);
    CHECK(f.address + f.count <= end.address);
  }
}

TEST_CASE("the int16 format gives one register per value and scales it", "[hmi-bridge][register_map]") {
  MapOptions options;
  options.format = ValueFormat::kInt16;
  const RegisterMap map = build_map(options);
  const Field& zones = map.field("zone_iunits");
  CHECK(zones.type == ValueType::kInt16);
  CHECK(zones.count == 16);
  CHECK(zones.elements == 16);
  CHECK(zones.scale == Approx(0.1));
  CHECK(map.field("line_speed_mps").count == 1);
  CHECK(map.field("line_speed_mps").scale == Approx(0.01));
  CHECK(map.field("interval").type == ValueType::kUint16);
  CHECK(map.field("interval").count == 1);
  CHECK(map.field("shape_coefficients").count == 8);
  CHECK(map.field("plc_thickness_mm").scale == Approx(0.001));
  CHECK(map.block_end() - map.block_begin() == 68);
  CHECK(map.field("sequence_end").address == 167);
  CHECK(map.holding_end() == 435);

  const RegisterMap f32 = build_map(MapOptions{});
  CHECK(f32.field("zone_iunits").type == ValueType::kFloat32);
  CHECK(f32.field("zone_iunits").count == 32);
  CHECK(f32.field("interval").type == ValueType::kUint32);
  CHECK(f32.field("interval").count == 2);
}

TEST_CASE("the zone slots set the size of zone_iunits and the fields after it move",
          "[hmi-bridge][register_map]") {
  MapOptions options;
  options.zone_slots = 64;
  const RegisterMap map = build_map(options);
  CHECK(map.field("zone_iunits").count == 128);
  CHECK(map.field("max_iunits").address == map.field("zone_iunits").address + 128);
  CHECK(map.block_end() - map.block_begin() == 99 + 96);
}

TEST_CASE("a per-field address moves that field and the fields that follow it", "[hmi-bridge][register_map]") {
  MapOptions options;
  options.addresses["plc_strip_commit"] = 500;
  const RegisterMap map = build_map(options);
  CHECK(map.field("plc_strip_commit").address == 500);
  CHECK(map.field("plc_strip_id").address == 501);
  CHECK(map.field("plc_thickness_mm").address == 535);
  CHECK(map.holding_end() == 537);
  // Other areas keep their places.
  CHECK(map.field("heartbeat").address == 0);
  CHECK(map.field("sequence_begin").address == 100);

  MapOptions areas;
  areas.status_address = 1000;
  areas.profile_address = 2000;
  areas.command_address = 3000;
  areas.coil_address = 10;
  const RegisterMap moved = build_map(areas);
  CHECK(moved.field("heartbeat").address == 1000);
  CHECK(moved.field("sequence_begin").address == 2000);
  CHECK(moved.field("plc_strip_commit").address == 3000);
  CHECK(moved.field("recorder_record").address == 10);
  CHECK(moved.holding_begin() == 1000);
  CHECK(moved.coil_begin() == 10);
}

TEST_CASE("overlapping fields are refused naming both fields and their registers", "[hmi-bridge][register_map]") {
  MapOptions options;
  options.addresses["recorder_state"] = 1;  // onto `status`
  const std::string error = build_error(options);
  CHECK(error.find("'status'") != std::string::npos);
  CHECK(error.find("'recorder_state'") != std::string::npos);
  CHECK(error.find("holding 1..1") != std::string::npos);
  CHECK(error.find("overlap") != std::string::npos);

  MapOptions across;
  across.command_address = 190;  // the commands run into the end of the profile block
  const std::string across_error = build_error(across);
  CHECK(across_error.find("overlap") != std::string::npos);
  CHECK(across_error.find("'plc_strip_commit'") != std::string::npos);
}

TEST_CASE("an address for a field the map does not have is refused", "[hmi-bridge][register_map]") {
  MapOptions options;
  options.addresses["zone_count_typo"] = 300;
  const std::string error = build_error(options);
  CHECK(error.find("'zone_count_typo'") != std::string::npos);
}

TEST_CASE("zone slots outside 1..64 are refused", "[hmi-bridge][register_map]") {
  MapOptions many;
  many.zone_slots = 65;
  const std::string error = build_error(many);
  CHECK(error.find("zone_slots") != std::string::npos);
  CHECK(error.find("65") != std::string::npos);

  MapOptions none;
  none.zone_slots = 0;
  CHECK(build_error(none).find("zone_slots") != std::string::npos);
}

TEST_CASE("a field past register 65535 is refused", "[hmi-bridge][register_map]") {
  MapOptions options;
  options.command_address = 65535;  // plc_strip_id would start at 65536
  const std::string error = build_error(options);
  CHECK(error.find("'plc_strip_id'") != std::string::npos);
  CHECK(error.find("0..65535") != std::string::npos);
}

TEST_CASE("the profile block must lie between the sequence registers and hold nothing else",
          "[hmi-bridge][register_map]") {
  MapOptions early_end;
  early_end.addresses["sequence_end"] = 99;  // before sequence_begin: the block is outside it
  const std::string error = build_error(early_end);
  CHECK(error.find("must lie between sequence_begin") != std::string::npos);

  // strip_id moved up leaves a gap inside the block; a status field put there is refused.
  MapOptions intruder;
  intruder.addresses["strip_id"] = 300;
  intruder.addresses["strip_data_ack"] = 200;
  const std::string intruder_error = build_error(intruder);
  CHECK(intruder_error.find("'strip_data_ack'") != std::string::npos);
  CHECK(intruder_error.find("inside the profile block") != std::string::npos);

  // The gap alone is fine: the block may have holes.
  MapOptions gap;
  gap.addresses["strip_id"] = 300;
  CHECK(build_map(gap).field("sequence_end").address > 300);
}

TEST_CASE("32-bit values are split high word first (ABCD) or low word first (CDAB)",
          "[hmi-bridge][register_map]") {
  MapOptions abcd_options;
  const RegisterMap abcd = build_map(abcd_options);
  auto registers = registers_for(abcd);
  RegisterWriter w(abcd, registers.data(), abcd.holding_begin());
  const Field& speed = abcd.field("line_speed_mps");
  w.put_value(speed, 1.5);  // 1.5f is 0x3FC00000
  CHECK(reg(abcd, registers, speed.address) == 0x3FC0);
  CHECK(reg(abcd, registers, speed.address + 1) == 0x0000);
  CHECK(w.get_value(speed) == 1.5);

  MapOptions cdab_options;
  cdab_options.word_order = WordOrder::kCDAB;
  const RegisterMap cdab = build_map(cdab_options);
  auto swapped = registers_for(cdab);
  RegisterWriter ws(cdab, swapped.data(), cdab.holding_begin());
  ws.put_value(cdab.field("line_speed_mps"), 1.5);
  CHECK(reg(cdab, swapped, speed.address) == 0x0000);
  CHECK(reg(cdab, swapped, speed.address + 1) == 0x3FC0);
  CHECK(ws.get_value(cdab.field("line_speed_mps")) == 1.5);

  ws.put_uint32(cdab.field("interval"), 0x12345678u);
  CHECK(reg(cdab, swapped, cdab.field("interval").address) == 0x5678);
  CHECK(reg(cdab, swapped, cdab.field("interval").address + 1) == 0x1234);
  CHECK(ws.get_uint32(cdab.field("interval")) == 0x12345678u);
}

TEST_CASE("split_u32 and join_u32 are inverse in both word orders", "[hmi-bridge][register_map]") {
  for (const WordOrder order : {WordOrder::kABCD, WordOrder::kCDAB}) {
    std::uint16_t words[2] = {0, 0};
    split_u32(0xDEADBEEFu, order, words);
    CHECK(words[0] == (order == WordOrder::kABCD ? 0xDEAD : 0xBEEF));
    CHECK(join_u32(words, order) == 0xDEADBEEFu);
  }
}

TEST_CASE("int16 values are counts of the field's scale, rounded and clamped", "[hmi-bridge][register_map]") {
  MapOptions options;
  options.format = ValueFormat::kInt16;
  const RegisterMap map = build_map(options);
  auto registers = registers_for(map);
  RegisterWriter w(map, registers.data(), map.holding_begin());
  const Field& zones = map.field("zone_iunits");  // 0.1 I-unit per count

  w.put_value(zones, 12.34, 0);
  CHECK(reg(map, registers, zones.address) == 123);
  CHECK(w.get_value(zones, 0) == Approx(12.3));
  w.put_value(zones, -5.0, 1);
  CHECK(reg(map, registers, zones.address + 1) == 0xFFCE);  // -50
  CHECK(w.get_value(zones, 1) == Approx(-5.0));
  w.put_value(zones, 1e6, 2);
  CHECK(reg(map, registers, zones.address + 2) == 32767);
  w.put_value(zones, -1e6, 3);
  CHECK(reg(map, registers, zones.address + 3) == 0x8000);  // -32768
  w.put_value(zones, std::numeric_limits<double>::quiet_NaN(), 4);
  CHECK(reg(map, registers, zones.address + 4) == 0);

  CHECK(to_counts(0.26, 0.1) == 3);
  CHECK(to_counts(-0.26, 0.1) == -3);
  CHECK(to_counts(4000.0, 0.1) == 32767);
  CHECK(to_counts(-4000.0, 0.1) == -32768);
  CHECK(to_counts(1.0, 0.0) == 0);
  CHECK(to_counts(std::numeric_limits<double>::infinity(), 0.1) == 32767);
  CHECK(to_counts(-std::numeric_limits<double>::infinity(), 0.1) == -32768);
  CHECK(to_counts(std::numeric_limits<double>::quiet_NaN(), 0.1) == 0);
}

TEST_CASE("ASCII fields hold two characters per register, high byte first, NUL padded",
          "[hmi-bridge][register_map]") {
  const RegisterMap map = build_map(MapOptions{});
  auto registers = registers_for(map);
  RegisterWriter w(map, registers.data(), map.holding_begin());
  const Field& id = map.field("strip_id");
  std::fill(registers.begin(), registers.end(), 0xFFFF);  // the padding must overwrite this

  w.put_ascii(id, "AB-123");
  CHECK(reg(map, registers, id.address) == 0x4142);      // "AB"
  CHECK(reg(map, registers, id.address + 1) == 0x2D31);  // "-1"
  CHECK(reg(map, registers, id.address + 2) == 0x3233);  // "23"
  for (int r = 3; r < id.count; ++r) CHECK(reg(map, registers, id.address + r) == 0);
  CHECK(w.get_ascii(id) == "AB-123");

  w.put_ascii(id, "C-4711");
  CHECK(w.get_ascii(id) == "C-4711");
  w.put_ascii(id, "XYZ");  // odd length: the last register's low byte is NUL
  CHECK(reg(map, registers, id.address + 1) == 0x5A00);
  CHECK(w.get_ascii(id) == "XYZ");

  const std::string longest(64, 'Q');
  w.put_ascii(id, longest + "overflow");
  CHECK(w.get_ascii(id) == longest);
  // The register after the field is not touched.
  CHECK(reg(map, registers, id.address + id.count) == 0xFFFF);
}

TEST_CASE("put_profile fills the block, zeroes unused zone slots and cuts surplus zones",
          "[hmi-bridge][register_map]") {
  const RegisterMap map = build_map(MapOptions{});
  auto registers = registers_for(map);
  RegisterWriter w(map, registers.data(), map.holding_begin());
  ProfileValues p;
  p.strip_id = "S1";
  p.interval = 70000;
  p.start_m = 10.0;
  p.end_m = 12.5;
  p.speed_mps = 3.25;
  p.zone_iunits = {1.0f, -2.0f, 3.5f};
  p.max_iunits = 7.5f;
  p.defect_class = 5;
  p.shape_coefficients = {0.5f, 1.5f};
  p.quality = 0.75f;
  p.quality_flags = 0x10;
  w.put_profile(p);
  CHECK(w.get_ascii(map.field("strip_id")) == "S1");
  CHECK(w.get_uint32(map.field("interval")) == 70000u);
  CHECK(w.get_value(map.field("end_m")) == 12.5);
  CHECK(w.get_value(map.field("speed_mps")) == 3.25);
  CHECK(w.get_uint16(map.field("zone_count")) == 3);
  CHECK(w.get_value(map.field("zone_iunits"), 1) == -2.0);
  CHECK(w.get_value(map.field("zone_iunits"), 2) == 3.5);
  CHECK(w.get_value(map.field("zone_iunits"), 3) == 0.0);
  CHECK(w.get_value(map.field("max_iunits")) == 7.5);
  CHECK(w.get_uint16(map.field("defect_class")) == 5);
  CHECK(w.get_value(map.field("shape_coefficients"), 1) == 1.5);
  CHECK(w.get_value(map.field("shape_coefficients"), 7) == 0.0);
  CHECK(w.get_value(map.field("quality")) == 0.75);
  CHECK(w.get_uint16(map.field("quality_flags")) == 0x10);
  CHECK(w.get_uint16(map.field("sequence_begin")) == 0);  // the state writes the sequence

  p.zone_iunits.assign(40, 1.0f);  // more zones than the 16 slots
  w.put_profile(p);
  CHECK(w.get_uint16(map.field("zone_count")) == 16);
  CHECK(w.get_value(map.field("zone_iunits"), 15) == 1.0);
  CHECK(w.get_value(map.field("max_iunits")) == 7.5);  // the next field is intact
}

TEST_CASE("the PLC may write only inside the fields it writes", "[hmi-bridge][register_map]") {
  const RegisterMap map = build_map(MapOptions{});
  const Field& commit = map.field("plc_strip_commit");
  const Field& thickness = map.field("plc_thickness_mm");
  CHECK(map.plc_may_write(Table::kHolding, commit.address, 1));
  CHECK(map.plc_may_write(Table::kHolding, map.field("plc_strip_id").address + 3, 10));
  // The whole command area at once: several fields, all PLC-written.
  CHECK(map.plc_may_write(Table::kHolding, commit.address, thickness.address + thickness.count - commit.address));
  CHECK(map.plc_may_write(Table::kCoil, map.field("recorder_record").address, 1));

  CHECK_FALSE(map.plc_may_write(Table::kHolding, commit.address - 1, 2));  // starts before
  CHECK_FALSE(map.plc_may_write(Table::kHolding, thickness.address + 1, 2));  // runs past the end
  CHECK_FALSE(map.plc_may_write(Table::kHolding, map.field("heartbeat").address, 1));
  CHECK_FALSE(map.plc_may_write(Table::kHolding, map.field("sequence_begin").address, 1));
  CHECK_FALSE(map.plc_may_write(Table::kHolding, map.field("strip_data_ack").address, 1));
  CHECK_FALSE(map.plc_may_write(Table::kHolding, 300, 1));  // no field at all
  CHECK_FALSE(map.plc_may_write(Table::kCoil, 1, 1));
  CHECK_FALSE(map.plc_may_write(Table::kCoil, commit.address, 1));  // right address, wrong table
  CHECK_FALSE(map.plc_may_write(Table::kHolding, commit.address, 0));
}

TEST_CASE("the map as JSON lists every field with its address, encoding and bits", "[hmi-bridge][register_map]") {
  MapOptions options;
  options.word_order = WordOrder::kCDAB;
  const RegisterMap map = build_map(options);
  const nlohmann::json j = map.to_json();
  REQUIRE(j.is_array());
  REQUIRE(j.size() == map.fields().size());
  for (const auto& entry : j) {
    INFO(entry.dump());
    for (const char* key : {"name", "table", "address", "count", "type", "unit", "scale", "word_order", "access"}) {
      CHECK(entry.contains(key));
    }
  }
  const auto find = [&](const std::string& name) {
    for (const auto& entry : j) {
      if (entry["name"] == name) return entry;
    }
    FAIL("no field " << name << " in the JSON");
    return nlohmann::json();
  };
  const auto zones = find("zone_iunits");
  CHECK(zones["table"] == "holding");
  CHECK(zones["address"] == 142);
  CHECK(zones["count"] == 32);
  CHECK(zones["type"] == "float32");
  CHECK(zones["unit"] == "I-units");
  CHECK(zones["word_order"] == "CDAB");
  CHECK(zones["access"] == "read");
  CHECK(find("heartbeat")["word_order"].is_null());
  CHECK(find("plc_strip_commit")["access"] == "read/write");
  CHECK(find("recorder_record")["table"] == "coil");

  const auto status = find("status");
  REQUIRE(status.contains("bits"));
  CHECK(status["bits"].size() == 8);
  CHECK(status["bits"][1]["bit"] == 1);
  CHECK(status["bits"][1]["name"] == "profile_valid");
  CHECK(status["bits"][7]["name"] == "plc_link_up");
  CHECK_FALSE(zones.contains("bits"));
}

TEST_CASE("the map for people has one line per field and per bit", "[hmi-bridge][register_map]") {
  const RegisterMap map = build_map(MapOptions{});
  const std::string text = map.describe();
  CHECK(text.find("zone_iunits") != std::string::npos);
  CHECK(text.find("bit  2 stale") != std::string::npos);
  CHECK(text.find("read/write") != std::string::npos);
  std::size_t lines = 0;
  for (const char c : text) lines += c == '\n' ? 1 : 0;
  std::size_t bits = 0;
  for (const Field& f : map.fields()) bits += f.bits.size();
  CHECK(lines == 1 + map.fields().size() + bits);
}
