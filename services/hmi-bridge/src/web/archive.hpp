#pragma once
/// The coil archive: every strip's profiles and events in an embedded SQLite database (schema:
/// docs/archive.md). Writes go through a bounded queue to one writer thread, so that a slow disk
/// never delays the PLC's profile block; reads (the web page, `flatsight archive`) use their own
/// connection (WAL mode: readers never wait for the writer).
///
/// Strip ids are not unique over time (the integration's default ids start again at strip-1 after
/// a restart), so each strip gets an archive id; `find` picks the latest strip of an id.
/// Samples delivered twice (DDS transient local history after a bridge restart) are recognised by
/// their stamps and kept once.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "flatsight/flatness/profile.hpp"
#include "web_types.hpp"

struct sqlite3;

namespace flatsight::bridge {

/// A strip as the archive lists it.
struct ArchivedStrip {
  std::int64_t id = 0;            ///< archive id (rowid), rising
  std::string strip_id;
  std::int64_t head_unix_ms = 0;  ///< when the bridge saw the head (or the strip's first profile)
  std::int64_t tail_unix_ms = 0;  ///< 0: no tail seen (the strip is being rolled, or was cut off)
  bool complete = false;          ///< the tail was seen
  double length_m = 0.0;          ///< from the tail event, else the last profile's end
  double width_mm = 0.0;
  std::uint32_t intervals = 0;    ///< profiles stored
  double mean_abs_iunits = 0.0;   ///< from the tail event (0 before it)
  double max_iunits = 0.0;        ///< the largest of the profiles' max_iunits
  int fibres = 0;
  /// Defect classes of its profiles with their counts, most frequent first.
  std::vector<std::pair<std::string, int>> defects;
};

class Archive {
 public:
  /// Opens (creating if needed) the database at `options.path` for writing, with its writer
  /// thread. Null with the reason in `error` (naming the file) when it cannot.
  static std::unique_ptr<Archive> open(const ArchiveOptions& options, std::string* error);
  /// Opens an existing database read-only (the command line); adding to it is refused.
  static std::unique_ptr<Archive> open_read_only(const std::string& path, std::string* error);
  ~Archive();
  Archive(const Archive&) = delete;
  Archive& operator=(const Archive&) = delete;

  /// Queues a profile (never blocks; dropped and counted when the queue is full). `unix_ms`:
  /// when the bridge received it (wall clock).
  void add_profile(const flatness::FlatnessProfile& profile, std::int64_t unix_ms);
  void add_event(const StripEventInfo& event, std::int64_t unix_ms);
  /// Called on the writer thread after each strip tail is written (set before adding anything).
  void on_tail_written(std::function<void()> f) { on_tail_ = std::move(f); }
  /// Waits until everything queued so far is written (tests, shutdown).
  void flush();
  /// Deletes the strips older than the retention at `now_unix_ms`; the number deleted.
  int prune(std::int64_t now_unix_ms);

  /// The last `limit` strips, newest first. Empty with `error` set on a database error.
  std::vector<ArchivedStrip> list(int limit, std::string* error = nullptr) const;
  std::optional<ArchivedStrip> strip(std::int64_t id, std::string* error = nullptr) const;
  /// The archive id of the latest strip called `strip_id`.
  std::optional<std::int64_t> find(const std::string& strip_id) const;
  /// The strip's profiles in interval order (fibre positions, I-units, steepness, validity, zones,
  /// defect, max, quality). False with `error` on a database error.
  bool profiles(std::int64_t id, std::vector<flatness::FlatnessProfile>& out, std::string* error) const;

  std::uint64_t written() const { return written_.load(); }
  std::uint64_t dropped() const { return dropped_.load(); }
  std::uint64_t duplicates() const { return duplicates_.load(); }
  std::uint64_t errors() const { return errors_.load(); }
  std::uint64_t pruned() const { return pruned_.load(); }
  /// The last write error ("" when none).
  std::string last_error() const;
  const std::string& path() const { return options_.path; }

 private:
  struct Item {
    bool is_event = false;
    flatness::FlatnessProfile profile;
    StripEventInfo event;
    std::int64_t unix_ms = 0;
  };
  explicit Archive(ArchiveOptions options);
  bool open_connections(bool writable, std::string* error);
  void run();
  void write(const Item& item);
  void write_profile(const flatness::FlatnessProfile& p, std::int64_t unix_ms);
  void write_event(const StripEventInfo& e, std::int64_t unix_ms);
  std::int64_t open_strip(const std::string& strip_id, std::int64_t unix_ms, std::int64_t head_stamp_ns);
  void fail(const std::string& what);
  void push(Item&& item);

  ArchiveOptions options_;
  sqlite3* writer_db_ = nullptr;
  sqlite3* reader_db_ = nullptr;
  mutable std::mutex db_mutex_;
  std::mutex mutex_;
  std::condition_variable wake_, idle_;
  std::deque<Item> queue_;
  bool busy_ = false;
  bool stop_ = false;
  std::thread thread_;
  std::atomic<std::uint64_t> written_{0}, dropped_{0}, duplicates_{0}, errors_{0}, pruned_{0};
  mutable std::mutex error_mutex_;
  std::string last_error_;
  std::function<void()> on_tail_;
};

/// The strip's profiles as a profiles CSV (the integration's strips/<id>/profiles.csv format,
/// libs/flatness write_profiles_csv_rows).
std::string profiles_csv(const std::vector<flatness::FlatnessProfile>& profiles);
/// Draws the strip's map as the integration does (libs/flatness render_map_png) into `png_path`;
/// `width_mm` 0: 1500. False with `error` for an empty strip or a write error.
bool render_strip_png(const ArchivedStrip& strip, const std::vector<flatness::FlatnessProfile>& profiles,
                      const std::string& png_path, std::string* error);

}  // namespace flatsight::bridge
