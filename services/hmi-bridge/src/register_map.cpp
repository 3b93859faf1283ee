#include "register_map.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <set>

namespace flatsight::bridge {

const char* name_of(Table table) { return table == Table::kHolding ? "holding" : "coil"; }

const char* name_of(ValueType type) {
  switch (type) {
    case ValueType::kUint16: return "uint16";
    case ValueType::kInt16: return "int16";
    case ValueType::kUint32: return "uint32";
    case ValueType::kFloat32: return "float32";
    case ValueType::kAscii: return "ascii";
    case ValueType::kBits: return "bits16";
    case ValueType::kCoil: return "bool";
  }
  return "?";
}

const char* name_of(WordOrder order) { return order == WordOrder::kABCD ? "ABCD" : "CDAB"; }

namespace {

constexpr int kStripIdRegisters = 32;  // 64 characters: the IDL's string<64>
constexpr int kCoefficientSlots = 8;   // the IDL's MAX_COEFFICIENTS

enum class Area { kStatus, kProfile, kCommand, kCoils };

struct Spec {
  Area area;
  Field field;
};

/// A measured value: float32, or int16 counts of `int16_scale`.
Field value(const MapOptions& o, std::string name, std::string unit, double int16_scale, int elements,
            std::string description) {
  Field f;
  f.name = std::move(name);
  f.unit = std::move(unit);
  f.elements = elements;
  if (o.format == ValueFormat::kFloat32) {
    f.type = ValueType::kFloat32;
    f.count = 2 * elements;
  } else {
    f.type = ValueType::kInt16;
    f.count = elements;
    f.scale = int16_scale;
  }
  f.description = std::move(description);
  return f;
}

Field plain(std::string name, ValueType type, int count, std::string description) {
  Field f;
  f.name = std::move(name);
  f.type = type;
  f.count = count;
  f.description = std::move(description);
  return f;
}

std::vector<Spec> specs(const MapOptions& o) {
  std::vector<Spec> s;
  const bool f32 = o.format == ValueFormat::kFloat32;
  s.push_back({Area::kStatus, plain("heartbeat", ValueType::kUint16, 1,
                                    "counts up every 100 ms while the bridge runs (wraps at 65535)")});
  Field status = plain("status", ValueType::kBits, 1, "state of the line and of the bridge");
  status.bits = {{status_bit::kRunning, "running"},
                 {status_bit::kProfileValid, "profile_valid"},
                 {status_bit::kStale, "stale"},
                 {status_bit::kStripPresent, "strip_present"},
                 {status_bit::kSpeedValid, "speed_valid"},
                 {status_bit::kRecorderRecording, "recorder_recording"},
                 {status_bit::kServiceDegraded, "service_degraded"},
                 {status_bit::kPlcLinkUp, "plc_link_up"}};
  s.push_back({Area::kStatus, status});
  s.push_back({Area::kStatus, value(o, "line_speed_mps", "m/s", 0.01, 1,
                                    "latest strip speed (flatsight/speed); 0 when not valid")});
  s.push_back({Area::kStatus, plain("strip_data_ack", ValueType::kUint16, 1,
                                    "the plc_strip_commit value last published on DDS")});
  s.push_back({Area::kStatus, plain("recorder_state", ValueType::kUint16, 1,
                                    "0 idle, 1 recording, 2 playing, 3 failed, 65535 no recorder seen")});

  s.push_back({Area::kProfile, plain("sequence_begin", ValueType::kUint16, 1,
                                     "profile counter, 1..65535 then 1 again; 0 before the first profile; "
                                     "equal to sequence_end when the block was read whole")});
  s.push_back({Area::kProfile, plain("strip_id", ValueType::kAscii, kStripIdRegisters,
                                     "strip id, 2 characters per register, high byte first, NUL padded")});
  s.push_back({Area::kProfile, f32 ? plain("interval", ValueType::kUint32, 2, "interval index within the strip")
                                   : plain("interval", ValueType::kUint16, 1,
                                           "interval index within the strip (wraps at 65535)")});
  s.push_back({Area::kProfile, value(o, "start_m", "m", 0.1, 1, "interval start, from the strip's head")});
  s.push_back({Area::kProfile, value(o, "end_m", "m", 0.1, 1, "interval end, from the strip's head")});
  s.push_back({Area::kProfile, value(o, "speed_mps", "m/s", 0.01, 1, "mean strip speed over the interval")});
  s.push_back({Area::kProfile, plain("zone_count", ValueType::kUint16, 1,
                                     "zones of this profile in zone_iunits (at most the zone slots)")});
  s.push_back({Area::kProfile, value(o, "zone_iunits", "I-units", 0.1, o.zone_slots,
                                     "mean I-units per actuator zone, operator side first; 0 past zone_count")});
  s.push_back({Area::kProfile, value(o, "max_iunits", "I-units", 0.1, 1, "largest I-units of a valid fibre")});
  s.push_back({Area::kProfile, value(o, "max_steepness_pct", "%", 0.01, 1, "largest steepness of a valid fibre")});
  s.push_back({Area::kProfile, plain("defect_class", ValueType::kUint16, 1,
                                     "0 flat, 1 tilt, 2 wavy edge left, 3 wavy edge right, 4 wavy edges, "
                                     "5 centre buckle, 6 quarter buckle, 7 herringbone/mixed, 8 unknown")});
  s.push_back({Area::kProfile, value(o, "shape_coefficients", "I-units", 0.1, kCoefficientSlots,
                                     "orthogonal polynomial terms: tilt, bending, cubic, quarter, ...")});
  s.push_back({Area::kProfile, value(o, "quality", "", 0.001, 1, "fraction of fibres valid, 0..1")});
  Field flags = plain("quality_flags", ValueType::kBits, 1, "why the profile may not be usable");
  flags.bits = {{0, "speed_missing"},       {1, "speed_nonpositive"}, {2, "time_backwards"},
                {3, "frame_gap"},           {4, "fibres_interpolated"}, {5, "fibres_invalid"},
                {6, "interval_invalid"},    {7, "head_missed"}};
  s.push_back({Area::kProfile, flags});
  s.push_back({Area::kProfile, plain("sequence_end", ValueType::kUint16, 1, "the same counter as sequence_begin")});

  Field commit = plain("plc_strip_commit", ValueType::kUint16, 1,
                       "write a new non-zero value after the fields below: the bridge publishes them "
                       "(flatsight/strip_data) and echoes the value in strip_data_ack");
  commit.plc_writes = true;
  s.push_back({Area::kCommand, commit});
  Field id = plain("plc_strip_id", ValueType::kAscii, kStripIdRegisters,
                   "id of the next strip (coil), 2 characters per register, high byte first");
  id.plc_writes = true;
  s.push_back({Area::kCommand, id});
  Field width = value(o, "plc_width_mm", "mm", 1.0, 1, "nominal width of the next strip (0: unknown)");
  width.plc_writes = true;
  s.push_back({Area::kCommand, width});
  Field thickness = value(o, "plc_thickness_mm", "mm", 0.001, 1, "nominal thickness of the next strip (0: unknown)");
  thickness.plc_writes = true;
  s.push_back({Area::kCommand, thickness});

  Field record = plain("recorder_record", ValueType::kCoil, 1,
                       "0 -> 1 starts a recording, 1 -> 0 stops it (flatsight/recorder/command)");
  record.table = Table::kCoil;
  record.plc_writes = true;
  s.push_back({Area::kCoils, record});
  return s;
}

std::string range_text(const Field& f) {
  return std::string(name_of(f.table)) + " " + std::to_string(f.address) + ".." +
         std::to_string(f.address + f.count - 1);
}

}  // namespace

std::optional<RegisterMap> RegisterMap::build(const MapOptions& options, std::string* error) {
  auto fail = [error](const std::string& message) {
    if (error != nullptr) *error = message;
    return std::optional<RegisterMap>();
  };
  if (options.zone_slots < 1 || options.zone_slots > 64) {
    return fail("zone_slots: expected 1..64 (the IDL's MAX_ZONES), got " + std::to_string(options.zone_slots));
  }
  RegisterMap map;
  map.options_ = options;
  std::set<std::string> overridden;
  int next[4] = {options.status_address, options.profile_address, options.command_address, options.coil_address};
  for (auto& [area, field] : specs(options)) {
    int& cursor = next[static_cast<int>(area)];
    if (auto it = options.addresses.find(field.name); it != options.addresses.end()) {
      cursor = it->second;
      overridden.insert(field.name);
    }
    field.address = cursor;
    field.in_profile_block = area == Area::kProfile;
    cursor += field.count;
    if (field.address < 0 || field.address + field.count > 65536) {
      return fail("field '" + field.name + "' at " + range_text(field) + ": outside the addresses 0..65535");
    }
    map.index_[field.name] = map.fields_.size();
    map.fields_.push_back(field);
  }
  for (const auto& [name, address] : options.addresses) {
    if (overridden.count(name) == 0) {
      return fail("addresses: no field named '" + name + "' (see --print-register-map)");
    }
    (void)address;
  }
  // No two fields share a register.
  for (std::size_t i = 0; i < map.fields_.size(); ++i) {
    for (std::size_t j = i + 1; j < map.fields_.size(); ++j) {
      const Field& a = map.fields_[i];
      const Field& b = map.fields_[j];
      if (a.table != b.table) continue;
      if (a.address < b.address + b.count && b.address < a.address + a.count) {
        return fail("fields '" + a.name + "' (" + range_text(a) + ") and '" + b.name + "' (" + range_text(b) +
                    ") overlap");
      }
    }
  }
  // The sequence registers bracket the block: first and last of it, nothing else inside.
  const Field& begin = map.field("sequence_begin");
  const Field& end = map.field("sequence_end");
  for (const Field& f : map.fields_) {
    if (f.table != Table::kHolding || &f == &begin || &f == &end) continue;
    const bool inside = f.address > begin.address && f.address < end.address;
    if (f.in_profile_block && !inside) {
      return fail("field '" + f.name + "' (" + range_text(f) + ") must lie between sequence_begin (" +
                  std::to_string(begin.address) + ") and sequence_end (" + std::to_string(end.address) + ")");
    }
    if (!f.in_profile_block && inside) {
      return fail("field '" + f.name + "' (" + range_text(f) + ") lies inside the profile block " +
                  std::to_string(begin.address) + ".." + std::to_string(end.address));
    }
  }
  map.block_begin_ = begin.address;
  map.block_end_ = end.address + 1;
  map.holding_begin_ = 65536;
  map.coil_begin_ = 65536;
  for (const Field& f : map.fields_) {
    if (f.table == Table::kHolding) {
      map.holding_begin_ = std::min(map.holding_begin_, f.address);
      map.holding_end_ = std::max(map.holding_end_, f.address + f.count);
    } else {
      map.coil_begin_ = std::min(map.coil_begin_, f.address);
      map.coil_end_ = std::max(map.coil_end_, f.address + f.count);
    }
  }
  return map;
}

const Field& RegisterMap::field(const std::string& name) const {
  const auto it = index_.find(name);
  assert(it != index_.end());
  return fields_[it->second];
}

bool RegisterMap::plc_may_write(Table table, int address, int count) const {
  if (count <= 0) return false;
  int covered = 0;
  for (const Field& f : fields_) {
    if (f.table != table || !f.plc_writes) continue;
    const int lo = std::max(address, f.address);
    const int hi = std::min(address + count, f.address + f.count);
    if (hi > lo) covered += hi - lo;
  }
  return covered == count;
}

std::string RegisterMap::describe() const {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof line, "%-20s %-7s %7s %5s %-7s %-5s %-8s %-6s %s\n", "name", "table", "address",
                "count", "type", "word", "unit", "scale", "access");
  out += line;
  for (const Field& f : fields_) {
    const bool wide = f.type == ValueType::kUint32 || f.type == ValueType::kFloat32;
    char scale[16] = "";
    if (f.type == ValueType::kInt16) std::snprintf(scale, sizeof scale, "%g", f.scale);
    std::snprintf(line, sizeof line, "%-20s %-7s %7d %5d %-7s %-5s %-8s %-6s %s\n", f.name.c_str(), name_of(f.table),
                  f.address, f.count, name_of(f.type), wide ? name_of(options_.word_order) : "-",
                  f.unit.empty() ? "-" : f.unit.c_str(), scale[0] != '\0' ? scale : "-",
                  f.plc_writes ? "read/write" : "read");
    out += line;
    for (const auto& [bit, name] : f.bits) {
      std::snprintf(line, sizeof line, "    bit %2d %s\n", bit, name.c_str());
      out += line;
    }
  }
  return out;
}

nlohmann::json RegisterMap::to_json() const {
  nlohmann::json list = nlohmann::json::array();
  for (const Field& f : fields_) {
    const bool wide = f.type == ValueType::kUint32 || f.type == ValueType::kFloat32;
    nlohmann::json j = {{"name", f.name},
                        {"table", name_of(f.table)},
                        {"address", f.address},
                        {"count", f.count},
                        {"type", name_of(f.type)},
                        {"elements", f.elements},
                        {"unit", f.unit},
                        {"scale", f.scale},
                        {"word_order", wide ? nlohmann::json(name_of(options_.word_order)) : nlohmann::json()},
                        {"access", f.plc_writes ? "read/write" : "read"},
                        {"profile_block", f.in_profile_block},
                        {"description", f.description}};
    if (!f.bits.empty()) {
      nlohmann::json bits = nlohmann::json::array();
      for (const auto& [bit, name] : f.bits) bits.push_back({{"bit", bit}, {"name", name}});
      j["bits"] = bits;
    }
    list.push_back(j);
  }
  return list;
}

void split_u32(std::uint32_t v, WordOrder order, std::uint16_t out[2]) {
  const auto hi = static_cast<std::uint16_t>(v >> 16);
  const auto lo = static_cast<std::uint16_t>(v & 0xFFFFu);
  out[0] = order == WordOrder::kABCD ? hi : lo;
  out[1] = order == WordOrder::kABCD ? lo : hi;
}

std::uint32_t join_u32(const std::uint16_t in[2], WordOrder order) {
  const std::uint32_t hi = order == WordOrder::kABCD ? in[0] : in[1];
  const std::uint32_t lo = order == WordOrder::kABCD ? in[1] : in[0];
  return (hi << 16) | lo;
}

std::int16_t to_counts(double value, double scale) {
  if (std::isnan(value) || scale <= 0.0) return 0;
  const double counts = std::round(value / scale);
  return static_cast<std::int16_t>(std::clamp(counts, -32768.0, 32767.0));
}

std::uint16_t* RegisterWriter::at(const Field& f, int offset) const {
  assert(f.table == Table::kHolding);
  assert(offset >= 0 && offset < f.count);
  return registers_ + (f.address - base_ + offset);
}

void RegisterWriter::put_uint16(const Field& f, std::uint16_t v, int element) { *at(f, element) = v; }

void RegisterWriter::put_uint32(const Field& f, std::uint32_t v, int element) {
  std::uint16_t words[2];
  split_u32(v, map_.options().word_order, words);
  *at(f, 2 * element) = words[0];
  *at(f, 2 * element + 1) = words[1];
}

void RegisterWriter::put_value(const Field& f, double v, int element) {
  if (f.type == ValueType::kFloat32) {
    const float x = static_cast<float>(v);
    std::uint32_t bits = 0;
    std::memcpy(&bits, &x, sizeof bits);
    put_uint32(f, bits, element);
  } else {
    *at(f, element) = static_cast<std::uint16_t>(to_counts(v, f.scale));
  }
}

void RegisterWriter::put_ascii(const Field& f, const std::string& text) {
  for (int r = 0; r < f.count; ++r) {
    const std::size_t i = 2 * static_cast<std::size_t>(r);
    const auto hi = static_cast<std::uint8_t>(i < text.size() ? text[i] : '\0');
    const auto lo = static_cast<std::uint8_t>(i + 1 < text.size() ? text[i + 1] : '\0');
    *at(f, r) = static_cast<std::uint16_t>((hi << 8) | lo);
  }
}

void RegisterWriter::put_profile(const ProfileValues& p) {
  const bool f32 = map_.options().format == ValueFormat::kFloat32;
  put_ascii(map_.field("strip_id"), p.strip_id);
  if (f32) {
    put_uint32(map_.field("interval"), p.interval);
  } else {
    put_uint16(map_.field("interval"), static_cast<std::uint16_t>(p.interval & 0xFFFFu));
  }
  put_value(map_.field("start_m"), p.start_m);
  put_value(map_.field("end_m"), p.end_m);
  put_value(map_.field("speed_mps"), p.speed_mps);
  const Field& zones = map_.field("zone_iunits");
  const int n = std::min<int>(zones.elements, static_cast<int>(p.zone_iunits.size()));
  put_uint16(map_.field("zone_count"), static_cast<std::uint16_t>(n));
  for (int z = 0; z < zones.elements; ++z) put_value(zones, z < n ? p.zone_iunits[static_cast<std::size_t>(z)] : 0.0, z);
  put_value(map_.field("max_iunits"), p.max_iunits);
  put_value(map_.field("max_steepness_pct"), p.max_steepness_pct);
  put_uint16(map_.field("defect_class"), p.defect_class);
  const Field& coefficients = map_.field("shape_coefficients");
  for (int c = 0; c < coefficients.elements; ++c) {
    const auto i = static_cast<std::size_t>(c);
    put_value(coefficients, i < p.shape_coefficients.size() ? p.shape_coefficients[i] : 0.0, c);
  }
  put_value(map_.field("quality"), p.quality);
  put_uint16(map_.field("quality_flags"), p.quality_flags);
}

std::uint16_t RegisterWriter::get_uint16(const Field& f, int element) const { return *at(f, element); }

std::uint32_t RegisterWriter::get_uint32(const Field& f, int element) const {
  const std::uint16_t words[2] = {*at(f, 2 * element), *at(f, 2 * element + 1)};
  return join_u32(words, map_.options().word_order);
}

double RegisterWriter::get_value(const Field& f, int element) const {
  if (f.type == ValueType::kFloat32) {
    const std::uint32_t bits = get_uint32(f, element);
    float x = 0.0f;
    std::memcpy(&x, &bits, sizeof x);
    return x;
  }
  return static_cast<std::int16_t>(*at(f, element)) * f.scale;
}

std::string RegisterWriter::get_ascii(const Field& f) const {
  std::string out;
  for (int r = 0; r < f.count; ++r) {
    const std::uint16_t w = *at(f, r);
    for (const int c : {w >> 8, w & 0xFF}) {
      if (c < 0x20 || c > 0x7E) return out;
      out.push_back(static_cast<char>(c));
    }
  }
  return out;
}

}  // namespace flatsight::bridge
