#include "bridge_state.hpp"

#include <algorithm>
#include <cstring>

namespace flatsight::bridge {

namespace {
constexpr std::int64_t kHeartbeatPeriodNs = 100'000'000;  // the heartbeat counts every 100 ms
constexpr std::size_t kGapsKept = 8;
}  // namespace

BridgeState::BridgeState(RegisterMap map, StateOptions options, std::int64_t start_ns)
    : map_(std::move(map)),
      options_(options),
      start_ns_(start_ns),
      holding_(static_cast<std::size_t>(map_.holding_end() - map_.holding_begin()), 0),
      coils_(static_cast<std::size_t>(std::max(0, map_.coil_end() - map_.coil_begin())), 0) {
  std::lock_guard lock(mutex_);
  writer_locked().put_uint16(map_.field("recorder_state"), 0xFFFF);
  update_status_locked(start_ns);
}

void BridgeState::changed_locked() {
  ++version_;
  changed_.notify_all();
}

void BridgeState::set_profile(const ProfileValues& profile, bool usable, double duration_s, std::int64_t now_ns) {
  std::lock_guard lock(mutex_);
  auto w = writer_locked();
  sequence_ = static_cast<std::uint16_t>(sequence_ == 0xFFFF ? 1 : sequence_ + 1);
  w.put_uint16(map_.field("sequence_begin"), sequence_);
  w.put_profile(profile);
  w.put_uint16(map_.field("sequence_end"), sequence_);
  if (have_profile_) {
    gaps_s_.push_back(static_cast<double>(now_ns - last_profile_ns_) * 1e-9);
    if (gaps_s_.size() > kGapsKept) gaps_s_.pop_front();
  }
  first_period_s_ = duration_s > 0.0 ? duration_s : 0.0;
  update_period_locked();
  have_profile_ = true;
  usable_ = usable;
  last_profile_ns_ = now_ns;
  update_status_locked(now_ns);
  changed_locked();
}

void BridgeState::set_speed(double speed_mps, bool valid, std::int64_t now_ns) {
  std::lock_guard lock(mutex_);
  speed_valid_ = valid;
  speed_mps_ = valid ? speed_mps : 0.0;
  speed_ns_ = now_ns;
  writer_locked().put_value(map_.field("line_speed_mps"), speed_mps_);
}

void BridgeState::set_strip_present(bool present) {
  std::lock_guard lock(mutex_);
  if (present != strip_present_) {
    gaps_s_.clear();  // a new strip's period is measured afresh
    update_period_locked();
  }
  strip_present_ = present;
}

void BridgeState::set_recorder_state(int state) {
  std::lock_guard lock(mutex_);
  recorder_state_ = state;
  writer_locked().put_uint16(map_.field("recorder_state"), static_cast<std::uint16_t>(state < 0 ? 0xFFFF : state));
}

void BridgeState::set_service_degraded(bool degraded) {
  std::lock_guard lock(mutex_);
  degraded_ = degraded;
}

void BridgeState::set_plc_link(bool up) {
  std::lock_guard lock(mutex_);
  plc_link_ = up;
}

void BridgeState::acknowledge_strip_data(std::uint16_t commit) {
  std::lock_guard lock(mutex_);
  writer_locked().put_uint16(map_.field("strip_data_ack"), commit);
  changed_locked();
}

void BridgeState::tick(std::int64_t now_ns) {
  std::lock_guard lock(mutex_);
  const std::uint16_t before_status = writer_locked().get_uint16(map_.field("status"));
  const auto beats = static_cast<std::uint16_t>(((now_ns - start_ns_) / kHeartbeatPeriodNs) & 0xFFFF);
  auto w = writer_locked();
  const bool beat = w.get_uint16(map_.field("heartbeat")) != beats;
  w.put_uint16(map_.field("heartbeat"), beats);
  update_status_locked(now_ns);
  if (beat || w.get_uint16(map_.field("status")) != before_status) changed_locked();
}

void BridgeState::update_period_locked() {
  period_s_ = first_period_s_;
  if (gaps_s_.empty()) return;
  std::vector<double> gaps(gaps_s_.begin(), gaps_s_.end());
  std::nth_element(gaps.begin(), gaps.begin() + static_cast<std::ptrdiff_t>(gaps.size() / 2), gaps.end());
  period_s_ = gaps[gaps.size() / 2];
}

void BridgeState::update_status_locked(std::int64_t now_ns) {
  const double stale_after_s = std::max(options_.stale_min_s, options_.stale_periods * period_s_);
  const bool stale = !have_profile_ || static_cast<double>(now_ns - last_profile_ns_) * 1e-9 > stale_after_s;
  const bool speed_fresh =
      speed_valid_ && static_cast<double>(now_ns - speed_ns_) * 1e-9 <= options_.speed_timeout_s;
  std::uint16_t bits = 1u << status_bit::kRunning;
  if (have_profile_ && usable_ && !stale) bits |= 1u << status_bit::kProfileValid;
  if (stale) bits |= 1u << status_bit::kStale;
  if (strip_present_) bits |= 1u << status_bit::kStripPresent;
  if (speed_fresh) bits |= 1u << status_bit::kSpeedValid;
  if (recorder_state_ == 1) bits |= 1u << status_bit::kRecorderRecording;
  if (degraded_) bits |= 1u << status_bit::kServiceDegraded;
  if (plc_link_) bits |= 1u << status_bit::kPlcLinkUp;
  auto w = writer_locked();
  w.put_uint16(map_.field("status"), bits);
  if (!speed_fresh) w.put_value(map_.field("line_speed_mps"), 0.0);
}

void BridgeState::copy_out(std::uint16_t* holding, std::uint8_t* coils) const {
  std::lock_guard lock(mutex_);
  if (holding != nullptr) std::memcpy(holding, holding_.data(), holding_.size() * sizeof(std::uint16_t));
  if (coils != nullptr && !coils_.empty()) std::memcpy(coils, coils_.data(), coils_.size());
}

void BridgeState::apply_plc_write(Table table, int address, int count, const std::uint16_t* holding,
                                  const std::uint8_t* coils, const std::string& client) {
  std::lock_guard lock(mutex_);
  if (table == Table::kCoil) {
    const Field& record = map_.field("recorder_record");
    for (int a = address; a < address + count; ++a) {
      const auto i = static_cast<std::size_t>(a - map_.coil_begin());
      const std::uint8_t v = coils[i] != 0 ? 1 : 0;
      if (a == record.address && v != coils_[i]) {
        PlcRequest r;
        r.kind = v != 0 ? PlcRequest::Kind::kRecorderStart : PlcRequest::Kind::kRecorderStop;
        r.client = client;
        requests_.push_back(std::move(r));
      }
      coils_[i] = v;
    }
    changed_locked();
    return;
  }
  const auto first = static_cast<std::size_t>(address - map_.holding_begin());
  std::memcpy(holding_.data() + first, holding + first, static_cast<std::size_t>(count) * sizeof(std::uint16_t));
  const Field& commit = map_.field("plc_strip_commit");
  auto w = writer_locked();
  const std::uint16_t value = w.get_uint16(commit);
  const bool commit_written = address <= commit.address && commit.address < address + count;
  if (commit_written && value != 0 && value != last_commit_) {
    last_commit_ = value;
    PlcRequest r;
    r.kind = PlcRequest::Kind::kStripData;
    r.commit = value;
    r.strip_id = w.get_ascii(map_.field("plc_strip_id"));
    r.width_mm = w.get_value(map_.field("plc_width_mm"));
    r.thickness_mm = w.get_value(map_.field("plc_thickness_mm"));
    r.client = client;
    requests_.push_back(std::move(r));
  }
  changed_locked();
}

std::vector<PlcRequest> BridgeState::take_requests() {
  std::lock_guard lock(mutex_);
  std::vector<PlcRequest> out;
  out.swap(requests_);
  return out;
}

std::uint16_t BridgeState::sequence() const {
  std::lock_guard lock(mutex_);
  return sequence_;
}

std::uint16_t BridgeState::status() const {
  std::lock_guard lock(mutex_);
  return holding_[static_cast<std::size_t>(map_.field("status").address - map_.holding_begin())];
}

std::uint64_t BridgeState::wait_change(std::uint64_t seen, std::chrono::milliseconds timeout) const {
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, timeout, [&] { return version_ != seen; });
  return version_;
}

}  // namespace flatsight::bridge
