#pragma once
/// The Modbus register map of the PLC bridge: which value lives at which address, in which
/// encoding. Pure data and arithmetic (no sockets, no libmodbus, no DDS), so that the map printed
/// by `flatsight-hmi-bridge --print-register-map`, the registers served and the registers written
/// into a PLC all come from one description. docs/modbus.md documents the default map.
///
/// Addresses are protocol addresses, from 0 (a PLC manual's holding register 40001 is address 0).
/// The holding registers of the map are also served, read-only, as input registers at the same
/// addresses (function 04), for PLCs that read process data from that table.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace flatsight::bridge {

/// The Modbus table a field lives in.
enum class Table { kHolding, kCoil };
/// How a field's registers encode its value.
enum class ValueType { kUint16, kInt16, kUint32, kFloat32, kAscii, kBits, kCoil };
/// Order of the two 16-bit words of a 32-bit value: ABCD high word first (Modbus "big endian"),
/// CDAB low word first (many PLCs, e.g. "word swapped" float). Bytes within a word are always
/// big endian, as Modbus sends them.
enum class WordOrder { kABCD, kCDAB };
/// Encoding of the measured values: float32 (2 registers each) or int16 scaled (1 register each,
/// e.g. 0.1 I-unit per count; values out of range are clamped to -32768..32767).
enum class ValueFormat { kFloat32, kInt16 };

const char* name_of(Table table);
const char* name_of(ValueType type);
const char* name_of(WordOrder order);

/// One named value of the map.
struct Field {
  std::string name;           ///< e.g. "zone_iunits"
  Table table = Table::kHolding;
  int address = 0;            ///< first register (or coil), 0-based
  int count = 1;              ///< registers (or coils) it spans
  ValueType type = ValueType::kUint16;
  int elements = 1;           ///< values in the field (zone_iunits: the zone slots)
  std::string unit;           ///< "I-units", "m", "m/s", "%", "mm" or "" for counts and bits
  double scale = 1.0;         ///< physical value = register value * scale (int16 values; 1 otherwise)
  bool plc_writes = false;    ///< written by the PLC (everything else is read-only for clients)
  bool in_profile_block = false;  ///< between sequence_begin and sequence_end
  std::string description;
  std::vector<std::pair<int, std::string>> bits;  ///< bit fields: (bit number, name)
};

/// What can be set about the map in the configuration (section `registers`).
struct MapOptions {
  ValueFormat format = ValueFormat::kFloat32;
  WordOrder word_order = WordOrder::kABCD;
  /// Zone slots in the block, 1..64 (the IDL's MAX_ZONES): the PLC's actuator zones.
  int zone_slots = 16;
  /// Start of each area; the fields of an area follow one another from it.
  int status_address = 0;     ///< heartbeat, status and the live values
  int profile_address = 100;  ///< sequence_begin ... sequence_end
  int command_address = 400;  ///< what the PLC writes: strip data
  int coil_address = 0;       ///< coils: recorder
  /// Per-field addresses that override the area's sequence (field name -> address).
  std::map<std::string, int> addresses;
};

/// Values of one flatness profile as the block carries them.
struct ProfileValues {
  std::string strip_id;
  std::uint32_t interval = 0;
  double start_m = 0.0;
  double end_m = 0.0;
  double speed_mps = 0.0;             ///< mean speed over the interval
  std::vector<float> zone_iunits;     ///< the profile's zones (more than the slots: cut)
  float max_iunits = 0.0f;
  float max_steepness_pct = 0.0f;
  std::uint16_t defect_class = 0;     ///< the IDL's DefectClass, in its order
  std::vector<float> shape_coefficients;
  float quality = 0.0f;               ///< fraction of fibres valid
  std::uint16_t quality_flags = 0;    ///< the IDL's QUALITY_* bits
};

/// Bits of the `status` register.
namespace status_bit {
inline constexpr int kRunning = 0;          ///< the bridge runs (always set while it does)
inline constexpr int kProfileValid = 1;     ///< the block holds a usable, fresh profile
inline constexpr int kStale = 2;            ///< no profile for longer than the stale bound
inline constexpr int kStripPresent = 3;     ///< between a strip's head and its tail
inline constexpr int kSpeedValid = 4;       ///< a valid speed sample within speed_timeout_s
inline constexpr int kRecorderRecording = 5;  ///< the recorder reports RECORDING
inline constexpr int kServiceDegraded = 6;  ///< a service reports WARNING or ERROR, or went silent
inline constexpr int kPlcLinkUp = 7;        ///< client role: connected to the PLC
}  // namespace status_bit

/// The map: every field with its address, built from MapOptions and validated.
class RegisterMap {
 public:
  /// Builds the map. On a problem (overlap, out of 0..65535, unknown field in `addresses`,
  /// sequence_begin not first or sequence_end not last in the block) returns nothing and sets
  /// `error` to one line naming the field(s) and addresses.
  static std::optional<RegisterMap> build(const MapOptions& options, std::string* error);

  const MapOptions& options() const { return options_; }
  const std::vector<Field>& fields() const { return fields_; }
  /// The field `name`; asserts it exists (names are fixed by the code).
  const Field& field(const std::string& name) const;

  /// Span of the holding registers used: [holding_begin, holding_end).
  int holding_begin() const { return holding_begin_; }
  int holding_end() const { return holding_end_; }
  /// Span of the coils used: [coil_begin, coil_end).
  int coil_begin() const { return coil_begin_; }
  int coil_end() const { return coil_end_; }
  /// Span of the profile block, sequence_begin to sequence_end inclusive: [begin, end).
  int block_begin() const { return block_begin_; }
  int block_end() const { return block_end_; }

  /// True if every register of [address, address + count) of `table` belongs to a field the PLC
  /// writes.
  bool plc_may_write(Table table, int address, int count) const;

  /// The map as a table for people (docs/modbus.md has the same columns).
  std::string describe() const;
  /// The map as JSON: a list of {name, table, address, count, type, unit, scale, word_order,
  /// access, description} and, for bit fields, "bits": [{bit, name}].
  nlohmann::json to_json() const;

 private:
  MapOptions options_;
  std::vector<Field> fields_;
  std::map<std::string, std::size_t> index_;
  int holding_begin_ = 0, holding_end_ = 0, coil_begin_ = 0, coil_end_ = 0;
  int block_begin_ = 0, block_end_ = 0;
};

/// A view of holding registers starting at protocol address `base` (the map's holding_begin).
/// Writes and reads of a field go through it, in the map's encodings.
class RegisterWriter {
 public:
  RegisterWriter(const RegisterMap& map, std::uint16_t* registers, int base)
      : map_(map), registers_(registers), base_(base) {}

  void put_uint16(const Field& f, std::uint16_t v, int element = 0);
  void put_uint32(const Field& f, std::uint32_t v, int element = 0);
  /// A measured value in the map's format: float32 or int16 counts of f.scale (clamped).
  void put_value(const Field& f, double v, int element = 0);
  /// ASCII, two characters per register, first character in the high byte; padded with NUL.
  void put_ascii(const Field& f, const std::string& text);
  /// The whole profile block but the two sequence registers.
  void put_profile(const ProfileValues& p);

  std::uint16_t get_uint16(const Field& f, int element = 0) const;
  std::uint32_t get_uint32(const Field& f, int element = 0) const;
  double get_value(const Field& f, int element = 0) const;
  /// Characters up to the first NUL; non-printable characters end it too.
  std::string get_ascii(const Field& f) const;

 private:
  std::uint16_t* at(const Field& f, int offset) const;
  const RegisterMap& map_;
  std::uint16_t* registers_;
  int base_;
};

/// 32-bit value to two registers in `order`, and back.
void split_u32(std::uint32_t v, WordOrder order, std::uint16_t out[2]);
std::uint32_t join_u32(const std::uint16_t in[2], WordOrder order);
/// A physical value to int16 counts of `scale`, rounded and clamped (infinities too); NaN gives 0.
std::int16_t to_counts(double value, double scale);

}  // namespace flatsight::bridge
