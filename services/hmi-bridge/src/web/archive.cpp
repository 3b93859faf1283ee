#include "archive.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "flatsight/flatness/map.hpp"

namespace flatsight::bridge {

namespace {

constexpr int kSchemaVersion = 1;

// The schema; docs/archive.md explains each column. Per-fibre values are JSON arrays (null where
// a fibre is not valid) so that the sqlite3 shell's json_each() reads them.
constexpr const char* kSchema = R"SQL(
CREATE TABLE IF NOT EXISTS meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS strips(
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  strip_id TEXT NOT NULL,
  head_unix_ms INTEGER NOT NULL,
  head_stamp_ns INTEGER,
  tail_unix_ms INTEGER,
  tail_stamp_ns INTEGER,
  length_m REAL NOT NULL DEFAULT 0,
  width_mm REAL NOT NULL DEFAULT 0,
  intervals INTEGER NOT NULL DEFAULT 0,
  mean_abs_iunits REAL NOT NULL DEFAULT 0,
  max_iunits REAL NOT NULL DEFAULT 0,
  fibres INTEGER NOT NULL DEFAULT 0);
CREATE INDEX IF NOT EXISTS strips_by_strip_id ON strips(strip_id, id);
CREATE TABLE IF NOT EXISTS profiles(
  strip INTEGER NOT NULL,
  strip_id TEXT NOT NULL,
  interval INTEGER NOT NULL,
  start_m REAL NOT NULL,
  end_m REAL NOT NULL,
  start_stamp_ns INTEGER NOT NULL,
  end_stamp_ns INTEGER NOT NULL,
  received_unix_ms INTEGER NOT NULL,
  defect TEXT NOT NULL,
  max_iunits REAL NOT NULL,
  max_steepness_pct REAL NOT NULL,
  quality REAL NOT NULL,
  coverage REAL NOT NULL,
  quality_flags INTEGER NOT NULL,
  fibres INTEGER NOT NULL,
  fibre_x_mm TEXT NOT NULL,
  iunits TEXT NOT NULL,
  steepness_pct TEXT NOT NULL,
  fibre_valid TEXT NOT NULL,
  zone_iunits TEXT NOT NULL,
  PRIMARY KEY(strip, interval));
CREATE UNIQUE INDEX IF NOT EXISTS profiles_once ON profiles(strip_id, interval, start_stamp_ns);
CREATE TABLE IF NOT EXISTS events(
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  strip INTEGER NOT NULL,
  strip_id TEXT NOT NULL,
  kind TEXT NOT NULL,
  stamp_ns INTEGER NOT NULL,
  unix_ms INTEGER NOT NULL,
  length_m REAL NOT NULL,
  width_mm REAL NOT NULL,
  intervals INTEGER NOT NULL,
  mean_abs_iunits REAL NOT NULL,
  max_iunits REAL NOT NULL);
CREATE UNIQUE INDEX IF NOT EXISTS events_once ON events(strip_id, kind, stamp_ns);
)SQL";

/// A prepared statement that finalises itself.
class Statement {
 public:
  Statement(sqlite3* db, const char* sql) { rc_ = sqlite3_prepare_v2(db, sql, -1, &s_, nullptr); }
  ~Statement() { sqlite3_finalize(s_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  bool ok() const { return rc_ == SQLITE_OK && s_ != nullptr; }
  Statement& bind(int i, std::int64_t v) { sqlite3_bind_int64(s_, i, v); return *this; }
  Statement& bind(int i, double v) { sqlite3_bind_double(s_, i, v); return *this; }
  Statement& bind(int i, const std::string& v) {
    sqlite3_bind_text(s_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Statement& bind_null(int i) { sqlite3_bind_null(s_, i); return *this; }
  /// SQLITE_ROW, SQLITE_DONE or an error code.
  int step() { return ok() ? sqlite3_step(s_) : SQLITE_ERROR; }
  std::int64_t integer(int c) const { return sqlite3_column_int64(s_, c); }
  double number(int c) const { return sqlite3_column_double(s_, c); }
  bool null(int c) const { return sqlite3_column_type(s_, c) == SQLITE_NULL; }
  std::string text(int c) const {
    const auto* t = sqlite3_column_text(s_, c);
    return t != nullptr ? std::string(reinterpret_cast<const char*>(t)) : std::string();
  }

 private:
  sqlite3_stmt* s_ = nullptr;
  int rc_ = SQLITE_ERROR;
};

template <typename T>
std::string json_array(const std::vector<T>& values, const std::vector<std::uint8_t>* valid) {
  std::string out = "[";
  char buf[32];
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) out += ',';
    const double v = static_cast<double>(values[i]);
    if ((valid != nullptr && (i >= valid->size() || (*valid)[i] == 0)) || !std::isfinite(v)) {
      out += "null";
      continue;
    }
    std::snprintf(buf, sizeof buf, "%.9g", v);
    out += buf;
  }
  return out + "]";
}

template <typename T>
std::vector<T> read_array(const std::string& text) {
  std::vector<T> out;
  const auto j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_array()) return out;
  out.reserve(j.size());
  for (const auto& v : j) out.push_back(v.is_number() ? v.get<T>() : T{});
  return out;
}

double max_steepness(const flatness::FlatnessProfile& p) {
  double m = 0.0;
  for (std::size_t i = 0; i < p.steepness_pct.size() && i < p.fibre_valid.size(); ++i) {
    if (p.fibre_valid[i] != 0 && std::isfinite(p.steepness_pct[i])) m = std::max(m, p.steepness_pct[i]);
  }
  return m;
}

bool exec(sqlite3* db, const char* sql, std::string* error) {
  char* message = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &message) == SQLITE_OK) return true;
  if (error != nullptr) *error = message != nullptr ? message : sqlite3_errmsg(db);
  sqlite3_free(message);
  return false;
}

ArchivedStrip strip_from_row(const Statement& s) {
  ArchivedStrip a;
  a.id = s.integer(0);
  a.strip_id = s.text(1);
  a.head_unix_ms = s.integer(2);
  a.tail_unix_ms = s.null(3) ? 0 : s.integer(3);
  a.complete = !s.null(3);
  a.length_m = s.number(4);
  a.width_mm = s.number(5);
  a.intervals = static_cast<std::uint32_t>(s.integer(6));
  a.mean_abs_iunits = s.number(7);
  a.max_iunits = s.number(8);
  a.fibres = static_cast<int>(s.integer(9));
  return a;
}

constexpr const char* kStripColumns =
    "id, strip_id, head_unix_ms, tail_unix_ms, length_m, width_mm, intervals, mean_abs_iunits, max_iunits, fibres";

}  // namespace

Archive::Archive(ArchiveOptions options) : options_(std::move(options)) {}

Archive::~Archive() {
  if (thread_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    thread_.join();
  }
  sqlite3_close_v2(writer_db_);
  sqlite3_close_v2(reader_db_);
}

bool Archive::open_connections(bool writable, std::string* error) {
  const std::string& path = options_.path;
  auto failed = [&](sqlite3* db, const std::string& what) {
    if (error != nullptr) *error = path + ": " + what + (db != nullptr ? std::string(": ") + sqlite3_errmsg(db) : "");
    return false;
  };
  if (writable) {
    const auto dir = std::filesystem::path(path).parent_path();
    std::error_code ec;
    if (!dir.empty()) std::filesystem::create_directories(dir, ec);
    if (sqlite3_open_v2(path.c_str(), &writer_db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX,
                        nullptr) != SQLITE_OK) {
      return failed(writer_db_, "cannot open the archive");
    }
    sqlite3_busy_timeout(writer_db_, 5000);
    std::string e;
    if (!exec(writer_db_, "PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL;", &e) ||
        !exec(writer_db_, kSchema, &e)) {
      return failed(nullptr, "not a usable archive (" + e + ")");
    }
    Statement version(writer_db_, "SELECT value FROM meta WHERE key = 'schema_version'");
    if (version.step() == SQLITE_ROW) {
      if (version.text(0) != std::to_string(kSchemaVersion)) {
        return failed(nullptr, "archive schema version " + version.text(0) + ", this bridge writes version " +
                                   std::to_string(kSchemaVersion));
      }
    } else {
      Statement set(writer_db_, "INSERT INTO meta(key, value) VALUES('schema_version', ?)");
      set.bind(1, std::to_string(kSchemaVersion));
      if (set.step() != SQLITE_DONE) return failed(writer_db_, "cannot write the schema version");
    }
  } else if (!std::filesystem::exists(path)) {
    return failed(nullptr, "no such archive");
  }
  const int flags = (writable ? SQLITE_OPEN_READWRITE : SQLITE_OPEN_READONLY) | SQLITE_OPEN_FULLMUTEX;
  if (sqlite3_open_v2(path.c_str(), &reader_db_, flags, nullptr) != SQLITE_OK) {
    return failed(reader_db_, "cannot open the archive");
  }
  sqlite3_busy_timeout(reader_db_, 5000);
  Statement check(reader_db_, "SELECT value FROM meta WHERE key = 'schema_version'");
  if (!check.ok() || check.step() != SQLITE_ROW) return failed(reader_db_, "not a Flatsight archive");
  if (check.text(0) != std::to_string(kSchemaVersion)) {
    return failed(nullptr, "archive schema version " + check.text(0) + ", expected " + std::to_string(kSchemaVersion));
  }
  return true;
}

std::unique_ptr<Archive> Archive::open(const ArchiveOptions& options, std::string* error) {
  std::unique_ptr<Archive> a(new Archive(options));
  if (!a->open_connections(true, error)) return nullptr;
  a->thread_ = std::thread([p = a.get()] { p->run(); });
  return a;
}

std::unique_ptr<Archive> Archive::open_read_only(const std::string& path, std::string* error) {
  ArchiveOptions o;
  o.path = path;
  std::unique_ptr<Archive> a(new Archive(o));
  if (!a->open_connections(false, error)) return nullptr;
  return a;
}

void Archive::push(Item&& item) {
  if (writer_db_ == nullptr) {
    ++dropped_;
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (static_cast<int>(queue_.size()) >= options_.queue) {
      ++dropped_;
      return;
    }
    queue_.push_back(std::move(item));
  }
  wake_.notify_one();
}

void Archive::add_profile(const flatness::FlatnessProfile& profile, std::int64_t unix_ms) {
  Item item;
  item.profile = profile;
  item.unix_ms = unix_ms;
  push(std::move(item));
}

void Archive::add_event(const StripEventInfo& event, std::int64_t unix_ms) {
  Item item;
  item.is_event = true;
  item.event = event;
  item.unix_ms = unix_ms;
  push(std::move(item));
}

void Archive::flush() {
  std::unique_lock<std::mutex> lock(mutex_);
  idle_.wait(lock, [&] { return (queue_.empty() && !busy_) || !thread_.joinable(); });
}

void Archive::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    wake_.wait(lock, [&] { return stop_ || !queue_.empty(); });
    if (queue_.empty() && stop_) break;
    Item item = std::move(queue_.front());
    queue_.pop_front();
    busy_ = true;
    lock.unlock();
    write(item);
    lock.lock();
    busy_ = false;
    if (queue_.empty()) idle_.notify_all();
  }
  idle_.notify_all();
}

void Archive::fail(const std::string& what) {
  ++errors_;
  std::lock_guard<std::mutex> lock(error_mutex_);
  last_error_ = options_.path + ": " + what + ": " + sqlite3_errmsg(writer_db_);
}

std::string Archive::last_error() const {
  std::lock_guard<std::mutex> lock(error_mutex_);
  return last_error_;
}

void Archive::write(const Item& item) {
  std::lock_guard<std::mutex> lock(db_mutex_);  // prune() runs on the writer connection too
  exec(writer_db_, "BEGIN IMMEDIATE", nullptr);
  if (item.is_event) {
    write_event(item.event, item.unix_ms);
  } else {
    write_profile(item.profile, item.unix_ms);
  }
  if (!exec(writer_db_, "COMMIT", nullptr)) {
    fail("commit");
    exec(writer_db_, "ROLLBACK", nullptr);
  } else if (item.is_event && item.event.tail && on_tail_) {
    on_tail_();
  }
}

std::int64_t Archive::open_strip(const std::string& strip_id, std::int64_t unix_ms, std::int64_t head_stamp_ns) {
  Statement s(writer_db_, "INSERT INTO strips(strip_id, head_unix_ms, head_stamp_ns) VALUES(?, ?, ?)");
  s.bind(1, strip_id).bind(2, unix_ms);
  if (head_stamp_ns != 0) {
    s.bind(3, head_stamp_ns);
  } else {
    s.bind_null(3);
  }
  if (s.step() != SQLITE_DONE) {
    fail("cannot add strip " + strip_id);
    return 0;
  }
  return sqlite3_last_insert_rowid(writer_db_);
}

void Archive::write_profile(const flatness::FlatnessProfile& p, std::int64_t unix_ms) {
  {
    Statement seen(writer_db_, "SELECT 1 FROM profiles WHERE strip_id = ? AND interval = ? AND start_stamp_ns = ?");
    seen.bind(1, p.strip_id).bind(2, static_cast<std::int64_t>(p.interval)).bind(3, p.start_stamp_ns);
    if (seen.step() == SQLITE_ROW) {
      ++duplicates_;
      return;
    }
  }
  // The strip it belongs to: the latest of its id, if still open, or ended after this profile
  // (the tail event overtook the strip's last profiles), and without this interval yet.
  std::int64_t strip = 0;
  {
    Statement latest(writer_db_,
                     "SELECT id, tail_stamp_ns, (SELECT COUNT(*) FROM profiles WHERE strip = strips.id AND interval = ?) "
                     "FROM strips WHERE strip_id = ? ORDER BY id DESC LIMIT 1");
    latest.bind(1, static_cast<std::int64_t>(p.interval)).bind(2, p.strip_id);
    if (latest.step() == SQLITE_ROW && latest.integer(2) == 0 &&
        (latest.null(1) || latest.integer(1) >= p.end_stamp_ns)) {
      strip = latest.integer(0);
    }
  }
  if (strip == 0) strip = open_strip(p.strip_id, unix_ms, 0);
  if (strip == 0) return;
  const double steep = max_steepness(p);
  Statement s(writer_db_,
              "INSERT INTO profiles(strip, strip_id, interval, start_m, end_m, start_stamp_ns, end_stamp_ns, "
              "received_unix_ms, defect, max_iunits, max_steepness_pct, quality, coverage, quality_flags, fibres, "
              "fibre_x_mm, iunits, steepness_pct, fibre_valid, zone_iunits) "
              "VALUES(?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  s.bind(1, strip).bind(2, p.strip_id).bind(3, static_cast<std::int64_t>(p.interval)).bind(4, p.start_m);
  s.bind(5, p.end_m).bind(6, p.start_stamp_ns).bind(7, p.end_stamp_ns).bind(8, unix_ms);
  s.bind(9, std::string(flatness::to_string(p.defect))).bind(10, p.max_iunits).bind(11, steep);
  s.bind(12, p.quality.fibre_valid_fraction).bind(13, p.quality.coverage);
  s.bind(14, static_cast<std::int64_t>(p.quality.flags)).bind(15, static_cast<std::int64_t>(p.iunits.size()));
  s.bind(16, json_array(p.fibre_x_mm, nullptr)).bind(17, json_array(p.iunits, &p.fibre_valid));
  s.bind(18, json_array(p.steepness_pct, &p.fibre_valid));
  std::vector<int> valid(p.fibre_valid.begin(), p.fibre_valid.end());
  s.bind(19, json_array(valid, nullptr)).bind(20, json_array(p.zone_iunits, nullptr));
  if (s.step() != SQLITE_DONE) {
    fail("cannot add profile " + std::to_string(p.interval) + " of " + p.strip_id);
    return;
  }
  Statement u(writer_db_,
              "UPDATE strips SET intervals = intervals + 1, max_iunits = MAX(max_iunits, ?), "
              "length_m = MAX(length_m, ?), fibres = ? WHERE id = ?");
  u.bind(1, p.max_iunits).bind(2, p.end_m).bind(3, static_cast<std::int64_t>(p.iunits.size())).bind(4, strip);
  if (u.step() != SQLITE_DONE) fail("cannot update strip " + p.strip_id);
  ++written_;
}

void Archive::write_event(const StripEventInfo& e, std::int64_t unix_ms) {
  const std::string kind = e.tail ? "tail_out" : "head_in";
  {
    Statement seen(writer_db_, "SELECT 1 FROM events WHERE strip_id = ? AND kind = ? AND stamp_ns = ?");
    seen.bind(1, e.strip_id).bind(2, kind).bind(3, e.stamp_ns);
    if (seen.step() == SQLITE_ROW) {
      ++duplicates_;
      return;
    }
  }
  std::int64_t strip = 0;
  {
    Statement latest(writer_db_,
                     "SELECT id, tail_unix_ms, head_stamp_ns, intervals FROM strips WHERE strip_id = ? "
                     "ORDER BY id DESC LIMIT 1");
    latest.bind(1, e.strip_id);
    if (latest.step() == SQLITE_ROW && latest.null(1)) {
      // Open: a head adopts it only if it has no head and no profile yet (else it is an earlier
      // strip of the same id that never ended); a tail always ends it.
      if (e.tail || (latest.null(2) && latest.integer(3) == 0)) strip = latest.integer(0);
    }
  }
  if (strip == 0) strip = open_strip(e.strip_id, unix_ms, e.tail ? 0 : e.stamp_ns);
  if (strip == 0) return;
  if (!e.tail) {
    Statement h(writer_db_, "UPDATE strips SET head_stamp_ns = ? WHERE id = ?");
    h.bind(1, e.stamp_ns).bind(2, strip);
    if (h.step() != SQLITE_DONE) fail("cannot update strip " + e.strip_id);
  } else {
    Statement t(writer_db_,
                "UPDATE strips SET tail_unix_ms = ?, tail_stamp_ns = ?, length_m = MAX(length_m, ?), width_mm = ?, "
                "mean_abs_iunits = ?, max_iunits = MAX(max_iunits, ?) WHERE id = ?");
    t.bind(1, unix_ms).bind(2, e.stamp_ns).bind(3, e.length_m).bind(4, e.width_mm).bind(5, e.mean_abs_iunits);
    t.bind(6, e.max_iunits).bind(7, strip);
    if (t.step() != SQLITE_DONE) fail("cannot end strip " + e.strip_id);
  }
  Statement s(writer_db_,
              "INSERT INTO events(strip, strip_id, kind, stamp_ns, unix_ms, length_m, width_mm, intervals, "
              "mean_abs_iunits, max_iunits) VALUES(?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  s.bind(1, strip).bind(2, e.strip_id).bind(3, kind).bind(4, e.stamp_ns).bind(5, unix_ms).bind(6, e.length_m);
  s.bind(7, e.width_mm).bind(8, static_cast<std::int64_t>(e.intervals)).bind(9, e.mean_abs_iunits);
  s.bind(10, e.max_iunits);
  if (s.step() != SQLITE_DONE) {
    fail("cannot add the " + kind + " event of " + e.strip_id);
    return;
  }
  ++written_;
}

int Archive::prune(std::int64_t now_unix_ms) {
  if (writer_db_ == nullptr || !(options_.retention_days > 0.0)) return 0;
  const auto cutoff = now_unix_ms - static_cast<std::int64_t>(options_.retention_days * 86400e3);
  std::lock_guard<std::mutex> lock(db_mutex_);
  exec(writer_db_, "BEGIN IMMEDIATE", nullptr);
  const char* old = "SELECT id FROM strips WHERE COALESCE(tail_unix_ms, head_unix_ms) < ?";
  for (const char* table : {"profiles", "events"}) {
    const std::string sql = std::string("DELETE FROM ") + table + " WHERE strip IN (" + old + ")";
    Statement d(writer_db_, sql.c_str());
    d.bind(1, cutoff);
    if (d.step() != SQLITE_DONE) fail(std::string("cannot prune ") + table);
  }
  Statement d(writer_db_, "DELETE FROM strips WHERE COALESCE(tail_unix_ms, head_unix_ms) < ?");
  d.bind(1, cutoff);
  int n = 0;
  if (d.step() != SQLITE_DONE) {
    fail("cannot prune strips");
  } else {
    n = sqlite3_changes(writer_db_);
  }
  if (!exec(writer_db_, "COMMIT", nullptr)) {
    fail("commit");
    exec(writer_db_, "ROLLBACK", nullptr);
    return 0;
  }
  pruned_ += static_cast<std::uint64_t>(n);
  return n;
}

std::vector<ArchivedStrip> Archive::list(int limit, std::string* error) const {
  std::vector<ArchivedStrip> out;
  std::lock_guard<std::mutex> lock(db_mutex_);
  const std::string sql = std::string("SELECT ") + kStripColumns + " FROM strips ORDER BY id DESC LIMIT ?";
  Statement s(reader_db_, sql.c_str());
  s.bind(1, static_cast<std::int64_t>(limit));
  int rc;
  while ((rc = s.step()) == SQLITE_ROW) out.push_back(strip_from_row(s));
  if (rc != SQLITE_DONE) {
    if (error != nullptr) *error = options_.path + ": " + sqlite3_errmsg(reader_db_);
    out.clear();
    return out;
  }
  for (auto& a : out) {
    Statement d(reader_db_,
                "SELECT defect, COUNT(*) AS n FROM profiles WHERE strip = ? GROUP BY defect ORDER BY n DESC, defect");
    d.bind(1, a.id);
    while (d.step() == SQLITE_ROW) a.defects.emplace_back(d.text(0), static_cast<int>(d.integer(1)));
  }
  return out;
}

std::optional<ArchivedStrip> Archive::strip(std::int64_t id, std::string* error) const {
  std::lock_guard<std::mutex> lock(db_mutex_);
  const std::string sql = std::string("SELECT ") + kStripColumns + " FROM strips WHERE id = ?";
  Statement s(reader_db_, sql.c_str());
  s.bind(1, id);
  const int rc = s.step();
  if (rc != SQLITE_ROW) {
    if (rc != SQLITE_DONE && error != nullptr) *error = options_.path + ": " + sqlite3_errmsg(reader_db_);
    return std::nullopt;
  }
  ArchivedStrip a = strip_from_row(s);
  Statement d(reader_db_,
              "SELECT defect, COUNT(*) AS n FROM profiles WHERE strip = ? GROUP BY defect ORDER BY n DESC, defect");
  d.bind(1, a.id);
  while (d.step() == SQLITE_ROW) a.defects.emplace_back(d.text(0), static_cast<int>(d.integer(1)));
  return a;
}

std::optional<std::int64_t> Archive::find(const std::string& strip_id) const {
  std::lock_guard<std::mutex> lock(db_mutex_);
  Statement s(reader_db_, "SELECT id FROM strips WHERE strip_id = ? ORDER BY id DESC LIMIT 1");
  s.bind(1, strip_id);
  if (s.step() != SQLITE_ROW) return std::nullopt;
  return s.integer(0);
}

bool Archive::profiles(std::int64_t id, std::vector<flatness::FlatnessProfile>& out, std::string* error) const {
  out.clear();
  std::lock_guard<std::mutex> lock(db_mutex_);
  Statement s(reader_db_,
              "SELECT strip_id, interval, start_m, end_m, start_stamp_ns, end_stamp_ns, defect, max_iunits, quality, "
              "coverage, quality_flags, fibre_x_mm, iunits, steepness_pct, fibre_valid, zone_iunits "
              "FROM profiles WHERE strip = ? ORDER BY interval");
  s.bind(1, id);
  int rc;
  while ((rc = s.step()) == SQLITE_ROW) {
    flatness::FlatnessProfile p;
    p.strip_id = s.text(0);
    p.interval = static_cast<std::uint32_t>(s.integer(1));
    p.start_m = s.number(2);
    p.end_m = s.number(3);
    p.start_stamp_ns = s.integer(4);
    p.end_stamp_ns = s.integer(5);
    const std::string defect = s.text(6);
    for (int d = 0; d <= static_cast<int>(flatness::DefectClass::kUnknown); ++d) {
      if (defect == flatness::to_string(static_cast<flatness::DefectClass>(d))) {
        p.defect = static_cast<flatness::DefectClass>(d);
      }
    }
    p.max_iunits = s.number(7);
    p.quality.fibre_valid_fraction = s.number(8);
    p.quality.coverage = s.number(9);
    p.quality.flags = static_cast<std::uint32_t>(s.integer(10));
    p.fibre_x_mm = read_array<float>(s.text(11));
    p.iunits = read_array<double>(s.text(12));
    p.steepness_pct = read_array<double>(s.text(13));
    const auto valid = read_array<int>(s.text(14));
    p.fibre_valid.assign(valid.begin(), valid.end());
    p.zone_iunits = read_array<double>(s.text(15));
    p.steepness_pct.resize(p.iunits.size());
    p.fibre_valid.resize(p.iunits.size());
    out.push_back(std::move(p));
  }
  if (rc != SQLITE_DONE) {
    if (error != nullptr) *error = options_.path + ": " + sqlite3_errmsg(reader_db_);
    return false;
  }
  return true;
}

std::string profiles_csv(const std::vector<flatness::FlatnessProfile>& profiles) {
  std::ostringstream os;
  flatness::write_profiles_csv_header(os);
  for (const auto& p : profiles) flatness::write_profiles_csv_rows(os, p);
  return os.str();
}

bool render_strip_png(const ArchivedStrip& strip, const std::vector<flatness::FlatnessProfile>& profiles,
                      const std::string& png_path, std::string* error) {
  flatness::FlatnessMap map;
  map.strip_id = strip.strip_id;
  for (const auto& p : profiles) {
    if (!flatness::append_to_map(p, map)) {
      if (error != nullptr) *error = "profile " + std::to_string(p.interval) + " of " + strip.strip_id + " has " +
                                     std::to_string(p.iunits.size()) + " fibres, the map " +
                                     std::to_string(map.fibre_count);
      return false;
    }
  }
  flatness::MapRenderParams render;
  render.width_mm = strip.width_mm > 0.0 ? strip.width_mm : 1500.0;
  return flatness::render_map_png(map, render, png_path, error);
}

}  // namespace flatsight::bridge
