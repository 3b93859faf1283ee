#pragma once
/// The register image the PLC sees, and the rules that keep it true: the heartbeat, the status
/// bits, the stale bound, the profile block written as one piece. Thread-safe; no sockets and no
/// DDS (the Modbus server and client copy the image out and in, the DDS shell feeds it), and every
/// rule takes the time as an argument so that tests drive it.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include "register_map.hpp"

namespace flatsight::bridge {

/// Rules of the status bits (configuration section `status`).
struct StateOptions {
  /// `stale` is set when no profile came for stale_periods times the profile period (measured:
  /// the median gap between the last profiles of the strip; before two profiles, the interval's
  /// own duration), and never sooner than stale_min_s.
  double stale_periods = 2.0;
  double stale_min_s = 0.5;
  /// `speed_valid` needs a valid speed sample at most this old.
  double speed_timeout_s = 1.0;
};

/// Something the PLC asked for, to be published on DDS by the shell.
struct PlcRequest {
  enum class Kind { kStripData, kRecorderStart, kRecorderStop };
  Kind kind = Kind::kStripData;
  std::uint16_t commit = 0;  ///< kStripData: the plc_strip_commit value written
  std::string strip_id;
  double width_mm = 0.0;
  double thickness_mm = 0.0;
  std::string client;  ///< who wrote it, e.g. "127.0.0.1:50122" or "rtu"
};

class BridgeState {
 public:
  BridgeState(RegisterMap map, StateOptions options, std::int64_t start_ns);

  const RegisterMap& map() const { return map_; }

  // --- fed from DDS (or the tests) ---
  /// A new profile: the whole block and the sequence registers change under one lock, so that no
  /// Modbus read served from the image sees part of it. `usable` is false for a profile flagged
  /// interval-invalid. `duration_s` is the interval's own duration (first period estimate).
  void set_profile(const ProfileValues& profile, bool usable, double duration_s, std::int64_t now_ns);
  void set_speed(double speed_mps, bool valid, std::int64_t now_ns);
  void set_strip_present(bool present);
  /// The recorder's state as the IDL numbers it (0 idle, 1 recording, 2 playing, 3 failed);
  /// -1: no recorder seen.
  void set_recorder_state(int state);
  void set_service_degraded(bool degraded);
  void set_plc_link(bool up);
  /// The strip data with this commit value was published: echoed in strip_data_ack.
  void acknowledge_strip_data(std::uint16_t commit);
  /// Heartbeat (one count per 100 ms since start), stale and speed bits. Call at least every
  /// 100 ms; cheap.
  void tick(std::int64_t now_ns);

  // --- the Modbus side ---
  /// Copies the whole image: holding registers [map.holding_begin, map.holding_end) and coils
  /// [map.coil_begin, map.coil_end). Either pointer may be null.
  void copy_out(std::uint16_t* holding, std::uint8_t* coils) const;
  /// Takes what a client wrote into `holding`/`coils` (images as copy_out lays them out) for the
  /// range [address, address + count) of `table`, and turns a new strip commit or a change of the
  /// recorder coil into a request. The caller has checked that the PLC may write there.
  void apply_plc_write(Table table, int address, int count, const std::uint16_t* holding,
                       const std::uint8_t* coils, const std::string& client);
  /// The requests since the last call, oldest first.
  std::vector<PlcRequest> take_requests();

  /// Profile counter in the sequence registers (0: none yet).
  std::uint16_t sequence() const;
  /// Bumps on every change of the image; waits up to `timeout` for it to differ from `seen`.
  std::uint64_t wait_change(std::uint64_t seen, std::chrono::milliseconds timeout) const;
  std::uint16_t status() const;

 private:
  void update_status_locked(std::int64_t now_ns);
  /// The profile period from the gaps (median) or the first interval's duration; computed when
  /// they change, not at every tick.
  void update_period_locked();
  void changed_locked();
  RegisterWriter writer_locked() { return RegisterWriter(map_, holding_.data(), map_.holding_begin()); }

  const RegisterMap map_;
  const StateOptions options_;
  const std::int64_t start_ns_;
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  std::uint64_t version_ = 0;
  std::vector<std::uint16_t> holding_;
  std::vector<std::uint8_t> coils_;
  std::uint16_t sequence_ = 0;
  bool have_profile_ = false;
  bool usable_ = false;
  std::int64_t last_profile_ns_ = 0;
  double first_period_s_ = 0.0;
  double period_s_ = 0.0;
  std::deque<double> gaps_s_;
  bool strip_present_ = false;
  double speed_mps_ = 0.0;
  bool speed_valid_ = false;
  std::int64_t speed_ns_ = 0;
  int recorder_state_ = -1;
  bool degraded_ = false;
  bool plc_link_ = false;
  std::uint16_t last_commit_ = 0;
  std::vector<PlcRequest> requests_;
};

}  // namespace flatsight::bridge
