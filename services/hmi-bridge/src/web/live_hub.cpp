#include "live_hub.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>

#include <nlohmann/json.hpp>

namespace flatsight::bridge {

using nlohmann::json;

namespace {

// Every dump replaces bytes that are not UTF-8 (a service name or message from another vendor's
// publisher may hold any): the default would throw.

/// A value or null (invalid or not finite), for per-fibre arrays.
json value_or_null(double v, bool valid) { return valid && std::isfinite(v) ? json(v) : json(nullptr); }

/// I-units of a map row, rounded to 0.01 (what a colour can show) to keep snapshots small.
std::string row_json(const flatness::FlatnessProfile& p) {
  std::string out = "[";
  char buf[32];
  for (std::size_t j = 0; j < p.iunits.size(); ++j) {
    if (j > 0) out += ',';
    const bool ok = j < p.fibre_valid.size() && p.fibre_valid[j] != 0 && std::isfinite(p.iunits[j]);
    if (!ok) {
      out += "null";
      continue;
    }
    std::snprintf(buf, sizeof buf, "%.2f", p.iunits[j]);
    out += buf;
  }
  return out + "]";
}

/// The counter a service's rate is computed from: the items it takes in.
std::optional<std::uint64_t> rate_counter(const ServiceHealthInfo& h) {
  for (const char* name : {"frames", "frames_received", "strip_profiles_received", "profiles_received",
                           "profiles_published"}) {
    for (const auto& [n, v] : h.counters) {
      if (n == name) return v;
    }
  }
  return std::nullopt;
}

std::uint64_t drops(const ServiceHealthInfo& h) {
  std::uint64_t d = 0;
  for (const auto& [n, v] : h.counters) {
    if (n.size() > 8 && (n.ends_with("_dropped") || n.ends_with("_lost"))) d += v;
  }
  return d;
}

}  // namespace

std::vector<std::string> quality_flag_words(std::uint32_t flags) {
  static const char* const kWords[] = {"speed missing",        "speed zero or negative", "time went backwards",
                                       "frames missing",       "fibre gaps interpolated", "some fibres invalid",
                                       "interval not usable",  "strip joined under way"};
  constexpr int kNamed = static_cast<int>(std::size(kWords));
  std::vector<std::string> out;
  for (int b = 0; b < kNamed; ++b) {
    if ((flags & (1u << b)) != 0) out.emplace_back(kWords[b]);
  }
  for (int b = kNamed; b < 32; ++b) {
    if ((flags & (1u << b)) != 0) out.push_back("bit " + std::to_string(b));
  }
  return out;
}

LiveHub::LiveHub(int map_rows, int ring, bool actions)
    : map_rows_(static_cast<std::size_t>(std::max(1, map_rows))),
      ring_(static_cast<std::size_t>(std::max(8, ring))),
      actions_(actions) {}

void LiveHub::push_locked(const std::string& event, const std::string& data) {
  events_.push_back("event: " + event + "\ndata: " + data + "\n\n");
  while (events_.size() > ring_) {
    events_.pop_front();
    ++first_;
  }
  changed_.notify_all();
}

void LiveHub::add_profile(const flatness::FlatnessProfile& p, double bridge_us, std::int64_t unix_ms) {
  json j;
  j["strip_id"] = p.strip_id;
  j["interval"] = p.interval;
  j["start_m"] = p.start_m;
  j["end_m"] = p.end_m;
  json x = json::array(), iu = json::array(), st = json::array(), valid = json::array(), zones = json::array();
  double max_steep = 0.0;
  for (std::size_t i = 0; i < p.iunits.size(); ++i) {
    const bool ok = i < p.fibre_valid.size() && p.fibre_valid[i] != 0;
    iu.push_back(value_or_null(p.iunits[i], ok));
    const double s = i < p.steepness_pct.size() ? p.steepness_pct[i] : 0.0;
    st.push_back(value_or_null(s, ok));
    if (ok && std::isfinite(s)) max_steep = std::max(max_steep, s);
    valid.push_back(ok ? 1 : 0);
  }
  for (float v : p.fibre_x_mm) x.push_back(std::isfinite(v) ? json(v) : json(nullptr));
  for (double v : p.zone_iunits) zones.push_back(std::isfinite(v) ? json(v) : json(nullptr));
  j["fibre_x_mm"] = std::move(x);
  j["iunits"] = std::move(iu);
  j["steepness_pct"] = std::move(st);
  j["fibre_valid"] = std::move(valid);
  j["zone_iunits"] = std::move(zones);
  j["defect"] = flatness::to_string(p.defect);
  j["max_iunits"] = p.max_iunits;
  j["max_steepness_pct"] = max_steep;
  j["quality"] = p.quality.fibre_valid_fraction;
  j["coverage"] = p.quality.coverage;
  j["quality_flags"] = p.quality.flags;
  j["quality_words"] = quality_flag_words(p.quality.flags);
  j["fibres_invalid"] = p.quality.fibres_invalid;
  j["bridge_us"] = bridge_us;
  j["sent_unix_ms"] = unix_ms;
  // The map row as the snapshot carries it, so that the live page and a reloaded one draw the
  // same numbers.
  const std::string row = row_json(p);
  std::string text = j.dump(-1, ' ', false, json::error_handler_t::replace);
  text.pop_back();
  text += ",\"row\":" + row + "}";

  std::lock_guard<std::mutex> lock(mutex_);
  if (p.strip_id != current_strip_) {
    current_strip_ = p.strip_id;
    current_tail_ = false;
    current_width_mm_ = 0.0;
    rows_.clear();
    rows_dropped_ = 0;
  }
  rows_.push_back({p.interval, p.start_m, p.end_m, row});
  while (rows_.size() > map_rows_) {
    rows_.pop_front();
    ++rows_dropped_;
  }
  ++profiles_;
  position_m_ = p.end_m;
  latest_ = text;
  push_locked("profile", text);
}

void LiveHub::add_event(const StripEventInfo& e, std::int64_t unix_ms) {
  json j{{"kind", e.tail ? "tail_out" : "head_in"}, {"strip_id", e.strip_id},   {"length_m", e.length_m},
         {"width_mm", e.width_mm},                  {"intervals", e.intervals}, {"mean_abs_iunits", e.mean_abs_iunits},
         {"max_iunits", e.max_iunits},              {"unix_ms", unix_ms}};
  std::lock_guard<std::mutex> lock(mutex_);
  if (!e.tail && e.strip_id != current_strip_) {
    current_strip_ = e.strip_id;
    rows_.clear();
    rows_dropped_ = 0;
    position_m_ = 0.0;
  }
  if (e.strip_id == current_strip_) {
    current_tail_ = e.tail;
    if (e.width_mm > 0.0) current_width_mm_ = e.width_mm;
  }
  strip_present_ = !e.tail;
  push_locked("strip", j.dump(-1, ' ', false, json::error_handler_t::replace));
}

void LiveHub::set_speed(double speed_mps, bool valid, std::int64_t now_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  speed_mps_ = speed_mps;
  speed_valid_ = valid && std::isfinite(speed_mps);
  speed_ns_ = now_ns;
}

void LiveHub::set_health(const ServiceHealthInfo& h, std::int64_t now_ns) {
  const std::string key = h.service + "@" + h.host + ":" + std::to_string(h.pid);
  std::lock_guard<std::mutex> lock(mutex_);
  Service& s = services_[key];
  s.info = h;
  s.seen_ns = now_ns;
  if (const auto c = rate_counter(h)) {
    if (s.have_rate && now_ns > s.rate_ns && *c >= s.rate_counter) {
      s.rate_per_s = static_cast<double>(*c - s.rate_counter) / (static_cast<double>(now_ns - s.rate_ns) * 1e-9);
    }
    s.rate_counter = *c;
    s.rate_ns = now_ns;
    s.have_rate = true;
  }
}

void LiveHub::set_recorder(const RecorderInfo& r) {
  std::lock_guard<std::mutex> lock(mutex_);
  recorder_ = r;
}

void LiveHub::set_bridge_counter(const std::string& name, std::uint64_t value) {
  std::lock_guard<std::mutex> lock(mutex_);
  bridge_counters_[name] = value;
}

std::string LiveHub::state_json_locked() const {
  json line{{"strip_id", current_strip_},
            {"strip_present", strip_present_},
            {"position_m", position_m_},
            {"speed_mps", speed_valid_ ? json(speed_mps_) : json(nullptr)},
            {"profiles", profiles_}};
  json services = json::array();
  for (const auto& [key, s] : services_) {
    services.push_back({{"service", s.info.service},
                        {"host", s.info.host},
                        {"pid", s.info.pid},
                        {"state", s.info.state},
                        {"message", s.info.message},
                        {"rate_per_s", s.have_rate ? json(s.rate_per_s) : json(nullptr)},
                        {"processing_p99_us", s.info.processing_p99_us},
                        {"latency_p99_us", s.info.latency_p99_us},
                        {"drops", drops(s.info)}});
  }
  json recorder = nullptr;
  if (recorder_) {
    recorder = {{"state", recorder_->state},   {"file", recorder_->file},   {"frames", recorder_->frames},
                {"bytes", recorder_->bytes},   {"dropped", recorder_->dropped}, {"message", recorder_->message}};
  }
  json bridge = json::object();
  for (const auto& [n, v] : bridge_counters_) bridge[n] = v;
  return json{{"line", line}, {"services", services}, {"recorder", recorder}, {"bridge", bridge}}.dump(-1, ' ', false, json::error_handler_t::replace);
}

void LiveHub::publish_state(std::int64_t now_ns, double silent_s) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto it = services_.begin(); it != services_.end();) {
    const bool stopped = it->second.info.state == "stopping";
    const double age_s = static_cast<double>(now_ns - it->second.seen_ns) * 1e-9;
    if (age_s > silent_s) {
      if (stopped || age_s > 60.0) {
        it = services_.erase(it);
        continue;
      }
      it->second.info.state = "silent";
      it->second.info.message = "no health report for " + std::to_string(static_cast<int>(age_s)) + " s";
      it->second.rate_per_s = 0.0;
    }
    ++it;
  }
  if (speed_valid_ && static_cast<double>(now_ns - speed_ns_) * 1e-9 > 1.0) speed_valid_ = false;
  push_locked("state", state_json_locked());
}

void LiveHub::publish_history() {
  std::lock_guard<std::mutex> lock(mutex_);
  push_locked("history", "{}");
}

std::string LiveHub::current_json_locked() const {
  std::string out = "{\"strip_id\":" + json(current_strip_).dump(-1, ' ', false, json::error_handler_t::replace) + ",\"tail\":" + (current_tail_ ? "true" : "false") +
                    ",\"width_mm\":" + json(current_width_mm_).dump(-1, ' ', false, json::error_handler_t::replace) + ",\"rows_dropped\":" +
                    std::to_string(rows_dropped_) + ",\"rows\":[";
  bool first = true;
  for (const Row& r : rows_) {
    if (!first) out += ',';
    first = false;
    out += "{\"interval\":" + std::to_string(r.interval) + ",\"start_m\":" + json(r.start_m).dump(-1, ' ', false, json::error_handler_t::replace) +
           ",\"end_m\":" + json(r.end_m).dump(-1, ' ', false, json::error_handler_t::replace) + ",\"iunits\":";
    out += r.iunits_json;
    out += '}';
  }
  return out + "]}";
}

std::string LiveHub::snapshot_json() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return std::string("{\"config\":{\"actions\":") + (actions_ ? "true" : "false") + "},\"state\":" +
         state_json_locked() + ",\"latest\":" + latest_ + ",\"current\":" + current_json_locked() + "}";
}

std::string LiveHub::latest_json() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return latest_;
}

LiveHub::Cursor LiveHub::subscribe() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return Cursor{first_ + events_.size()};
}

LiveHub::Wait LiveHub::wait(Cursor& cursor, int timeout_ms, std::string& out) const {
  std::unique_lock<std::mutex> lock(mutex_);
  const auto end = [&] { return first_ + events_.size(); };
  changed_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return closed_ || cursor.next < end(); });
  if (closed_) return Wait::kClosed;
  if (cursor.next < first_) {
    ++overruns_;
    return Wait::kOverrun;
  }
  if (cursor.next >= end()) return Wait::kTimeout;
  for (std::uint64_t k = cursor.next; k < end(); ++k) out += events_[static_cast<std::size_t>(k - first_)];
  cursor.next = end();
  return Wait::kEvents;
}

void LiveHub::close() {
  std::lock_guard<std::mutex> lock(mutex_);
  closed_ = true;
  changed_.notify_all();
}

std::uint64_t LiveHub::events() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return first_ + events_.size();
}

std::uint64_t LiveHub::overruns() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return overruns_;
}

}  // namespace flatsight::bridge
