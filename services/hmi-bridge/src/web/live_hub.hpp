#pragma once
/// What the operators' page shows live, and its fan-out to every open page.
///
/// The shell feeds the hub (profiles, strip events, speed, health, recorder status); the hub keeps
/// the latest of each and the map of the strip being rolled (so that a page opened or reloaded
/// mid-strip draws it whole), and turns each change into a server-sent event. Events go into one
/// bounded ring shared by every connection: a page that falls further behind than the ring is
/// disconnected (counted) and its browser reconnects and starts again from a snapshot, so a slow
/// browser never holds memory or delays the others. No sockets, no DDS: thread-safe, tested alone.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "flatsight/flatness/profile.hpp"
#include "web_types.hpp"

namespace flatsight::bridge {

/// The words of the FlatnessProfile quality bits set in `flags`, in bit order.
std::vector<std::string> quality_flag_words(std::uint32_t flags);

class LiveHub {
 public:
  /// `map_rows`: profiles of the current strip kept for a snapshot; `ring`: events kept for the
  /// connections. `actions`: whether recorder actions are configured (the page shows buttons).
  LiveHub(int map_rows, int ring, bool actions);

  /// A profile; `bridge_us`: time from its arrival at the bridge to now; `unix_ms`: wall clock now.
  void add_profile(const flatness::FlatnessProfile& p, double bridge_us, std::int64_t unix_ms);
  void add_event(const StripEventInfo& e, std::int64_t unix_ms);
  void set_speed(double speed_mps, bool valid, std::int64_t now_ns);
  void set_health(const ServiceHealthInfo& h, std::int64_t now_ns);
  void set_recorder(const RecorderInfo& r);
  /// Numbers of the bridge itself shown on the page (archive counters, ...).
  void set_bridge_counter(const std::string& name, std::uint64_t value);
  /// Queues a "state" event (line, services, recorder) and forgets services silent for longer
  /// than `silent_s`. Call about once a second.
  void publish_state(std::int64_t now_ns, double silent_s);
  /// Queues a "history" event: the history panel should reload (a strip ended).
  void publish_history();

  /// Everything a new page needs, as JSON text: config, state, latest profile, current map.
  std::string snapshot_json() const;
  /// The latest profile as JSON text ("null" before the first).
  std::string latest_json() const;

  /// A connection's position in the event stream.
  struct Cursor {
    std::uint64_t next = 0;
  };
  /// A cursor at the end of the stream now (events queued after this call are delivered).
  Cursor subscribe() const;
  enum class Wait { kEvents, kTimeout, kOverrun, kClosed };
  /// Appends the SSE text of every event since `cursor` to `out` (waiting up to `timeout_ms` for
  /// one) and advances it. kOverrun: the cursor fell out of the ring (the connection should end).
  Wait wait(Cursor& cursor, int timeout_ms, std::string& out) const;
  /// Wakes every waiting connection and ends them (shutdown).
  void close();

  std::uint64_t events() const;
  std::uint64_t overruns() const;

 private:
  struct Service {
    ServiceHealthInfo info;
    std::int64_t seen_ns = 0;
    double rate_per_s = 0.0;
    std::uint64_t rate_counter = 0;
    std::int64_t rate_ns = 0;
    bool have_rate = false;
  };
  struct Row {
    std::uint32_t interval = 0;
    double start_m = 0.0, end_m = 0.0;
    std::string iunits_json;  ///< the row's I-units, null where invalid
  };
  void push_locked(const std::string& event, const std::string& data);
  std::string state_json_locked() const;
  std::string current_json_locked() const;

  const std::size_t map_rows_;
  const std::size_t ring_;
  const bool actions_;
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  std::deque<std::string> events_;  ///< SSE text of events [first_, first_ + size)
  std::uint64_t first_ = 0;
  bool closed_ = false;
  mutable std::uint64_t overruns_ = 0;

  std::string latest_ = "null";
  std::string current_strip_;
  bool current_tail_ = false;
  double current_width_mm_ = 0.0;
  std::deque<Row> rows_;
  std::uint64_t rows_dropped_ = 0;
  std::uint64_t profiles_ = 0;
  double position_m_ = 0.0;
  bool strip_present_ = false;
  double speed_mps_ = 0.0;
  bool speed_valid_ = false;
  std::int64_t speed_ns_ = 0;
  std::map<std::string, Service> services_;
  std::optional<RecorderInfo> recorder_;
  std::map<std::string, std::uint64_t> bridge_counters_;
};

}  // namespace flatsight::bridge
