#pragma once
/// Speed sources: one interface, one implementation per kind (the emulator's velocimeter, a
/// Modbus TCP register of a velocimeter or the PLC). Every read is a fresh reading or an invalid
/// one: a source never repeats an old value.

#include <cstdint>
#include <string>

namespace flatsight::acquisition {

/// One reading.
struct SpeedReadout {
  std::int64_t stamp_ns = 0;  ///< when the reading was taken, CLOCK_MONOTONIC ns
  double speed_mps = 0.0;     ///< strip speed along the line, m/s; meaningless when !valid
  bool valid = false;         ///< false: no answer, a dropout, or an implausible value
  std::string error;          ///< why it is not valid (one line)
};

/// A speed source. Calls come from one thread (the service's speed worker).
class SpeedSource {
 public:
  virtual ~SpeedSource() = default;
  /// Name published in SpeedSample.source, e.g. "emulator:clean", "modbus:10.0.0.5:502/holding:100".
  virtual std::string name() const = 0;
  /// Takes one reading now. May block for the source's own timeout; never throws.
  virtual SpeedReadout read() = 0;
};

}  // namespace flatsight::acquisition
