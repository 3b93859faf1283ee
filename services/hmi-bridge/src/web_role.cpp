#include "web_role.hpp"

#include <chrono>
#include <cstdio>

#include "flatsight/common/clock.hpp"

namespace flatsight::bridge {

namespace {

std::int64_t unix_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

flatness::FlatnessProfile from_idl(const idl::FlatnessProfile& in) {
  flatness::FlatnessProfile p;
  p.strip_id = in.strip_id().to_string();
  p.interval = in.interval();
  p.start_m = in.start_m();
  p.end_m = in.end_m();
  p.start_stamp_ns = in.start_stamp_ns();
  p.end_stamp_ns = in.end_stamp_ns();
  p.fibre_x_mm.assign(in.fibre_x_mm().begin(), in.fibre_x_mm().end());
  p.iunits.assign(in.iunits().begin(), in.iunits().end());
  p.steepness_pct.assign(in.steepness_pct().begin(), in.steepness_pct().end());
  p.fibre_valid.assign(in.fibre_valid().begin(), in.fibre_valid().end());
  p.steepness_pct.resize(p.iunits.size());
  p.fibre_valid.resize(p.iunits.size());
  p.zone_iunits.assign(in.zone_iunits().begin(), in.zone_iunits().end());
  p.shape_coefficients.assign(in.shape_coefficients().begin(), in.shape_coefficients().end());
  const auto defect = static_cast<int>(in.defect());
  p.defect = defect >= 0 && defect <= static_cast<int>(flatness::DefectClass::kUnknown)
                 ? static_cast<flatness::DefectClass>(defect)
                 : flatness::DefectClass::kUnknown;
  p.max_iunits = in.max_iunits();
  p.defect_score = in.defect_score();
  p.quality.flags = in.quality_flags();
  p.quality.fibre_valid_fraction = in.quality();
  p.quality.coverage = in.coverage();
  p.quality.frames = in.frames();
  p.quality.points_interpolated = in.points_interpolated();
  p.quality.points_despiked = in.points_despiked();
  p.quality.fibres_invalid = in.fibres_invalid();
  p.rigid_motion_mm = in.rigid_motion_mm();
  p.rigid_reference_fibres = in.rigid_reference_fibres();
  return p;
}

const char* state_name(idl::HealthState s) {
  switch (s) {
    case idl::HealthState::STARTING: return "starting";
    case idl::HealthState::OK: return "ok";
    case idl::HealthState::WARNING: return "warning";
    case idl::HealthState::ERROR: return "error";
    case idl::HealthState::STOPPING: return "stopping";
  }
  return "unknown";
}

const char* recorder_name(idl::RecorderState s) {
  switch (s) {
    case idl::RecorderState::IDLE: return "idle";
    case idl::RecorderState::RECORDING: return "recording";
    case idl::RecorderState::PLAYING: return "playing";
    case idl::RecorderState::FAILED: return "failed";
  }
  return "unknown";
}

}  // namespace

std::unique_ptr<WebRole> WebRole::start(const BridgeConfig& config, std::string* error) {
  std::unique_ptr<WebRole> r(new WebRole());
  r->config_ = config;
  if (!config.archive.path.empty()) {
    r->archive_ = Archive::open(config.archive, error);
    if (!r->archive_) return nullptr;
    const int pruned = r->archive_->prune(unix_ms());
    if (pruned > 0) {
      std::fprintf(stderr, "flatsight-hmi-bridge: archive: %d strip(s) older than %g days deleted\n", pruned,
                   config.archive.retention_days);
    }
  }
  const bool actions = !config.web.token.empty();
  r->hub_ = std::make_unique<LiveHub>(config.web.map_rows, 512, actions);
  // The history panel reloads once a strip's tail is in the archive.
  if (r->archive_) r->archive_->on_tail_written([hub = r->hub_.get()] { hub->publish_history(); });
  if (config.web.enabled) {
    r->server_ = std::make_unique<WebServer>(config.web, config.web.token, *r->hub_, r->archive_.get());
    if (!r->server_->start(error)) return nullptr;
  }
  return r;
}

WebRole::~WebRole() { stop(); }

void WebRole::stop() {
  if (server_) server_->stop();
  server_.reset();
  if (archive_) archive_->flush();
}

void WebRole::profile(const idl::FlatnessProfile& in, std::int64_t received_ns) {
  const flatness::FlatnessProfile p = from_idl(in);
  const std::int64_t now_ms = unix_ms();
  if (archive_) archive_->add_profile(p, now_ms);
  hub_->add_profile(p, static_cast<double>(common::monotonic_ns() - received_ns) / 1000.0, now_ms);
}

void WebRole::event(const idl::StripEvent& in) {
  StripEventInfo e;
  e.tail = in.kind() == idl::StripEventKind::TAIL_OUT;
  e.strip_id = in.strip_id().to_string();
  e.stamp_ns = in.stamp_ns();
  e.length_m = in.length_m();
  e.width_mm = in.width_mm();
  e.intervals = in.intervals();
  e.mean_abs_iunits = in.mean_abs_iunits();
  e.max_iunits = in.max_iunits();
  const std::int64_t now_ms = unix_ms();
  if (archive_) archive_->add_event(e, now_ms);
  hub_->add_event(e, now_ms);
  if (e.tail && !archive_) hub_->publish_history();
}

void WebRole::speed(double speed_mps, bool valid, std::int64_t now_ns) { hub_->set_speed(speed_mps, valid, now_ns); }

void WebRole::health(const idl::Health& in, std::int64_t now_ns) {
  ServiceHealthInfo h;
  h.service = in.service().to_string();
  h.host = in.host().to_string();
  h.pid = in.pid();
  h.state = state_name(in.state());
  h.message = in.message().to_string();
  h.processing_p99_us = in.processing_p99_us();
  h.latency_p99_us = in.latency_p99_us();
  for (std::size_t i = 0; i < in.counter_names().size() && i < in.counter_values().size(); ++i) {
    h.counters.emplace_back(in.counter_names()[i].to_string(), in.counter_values()[i]);
  }
  hub_->set_health(h, now_ns);
}

void WebRole::recorder(const idl::RecorderStatus& in) {
  RecorderInfo r;
  r.state = recorder_name(in.state());
  r.file = in.file().to_string();
  r.message = in.message().to_string();
  r.frames = in.frames();
  r.bytes = in.bytes();
  r.dropped = in.dropped();
  hub_->set_recorder(r);
}

void WebRole::tick(std::int64_t now_ns) {
  if (now_ns - last_state_ns_ >= 1'000'000'000) {
    last_state_ns_ = now_ns;
    if (archive_) {
      hub_->set_bridge_counter("archive_written", archive_->written());
      hub_->set_bridge_counter("archive_dropped", archive_->dropped());
      hub_->set_bridge_counter("archive_errors", archive_->errors());
    }
    if (server_) hub_->set_bridge_counter("live_pages", server_->counters().live_clients.load());
    hub_->publish_state(now_ns, config_.service_silent_s);
  }
  if (archive_ && now_ns - last_prune_ns_ >= 3600LL * 1'000'000'000) {
    if (last_prune_ns_ != 0) archive_->prune(unix_ms());
    last_prune_ns_ = now_ns;
  }
}

std::vector<WebAction> WebRole::take_actions() { return server_ ? server_->take_actions() : std::vector<WebAction>{}; }

void WebRole::report(dds::HealthPublisher& h) const {
  if (server_) {
    const auto& c = server_->counters();
    h.set_counter("web_requests", c.requests.load());
    h.set_counter("web_live_pages", c.live_clients.load());
    h.set_counter("web_refused", c.forbidden.load() + c.live_refused.load());
  }
  // Live pages that fell behind the event ring and were cut off (they reconnect with a snapshot).
  if (hub_) h.set_counter("web_overruns", hub_->overruns());
  if (archive_) {
    h.set_counter("archive_written", archive_->written());
    h.set_counter("archive_dropped", archive_->dropped());
    h.set_counter("archive_errors", archive_->errors());
  }
}

std::string WebRole::endpoint() const { return server_ ? server_->endpoint() : std::string(); }

}  // namespace flatsight::bridge
