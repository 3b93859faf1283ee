#include "flatsight/dds/health.hpp"

#include <unistd.h>

#include <flatsight/idl/HealthPubSubTypes.h>

#include "flatsight/common/clock.hpp"
#include "flatsight/dds/endpoints.hpp"

namespace flatsight::dds {

namespace {
std::string host_name() {
  char buffer[256] = {};
  if (gethostname(buffer, sizeof(buffer) - 1) != 0) return "unknown";
  return buffer;
}

std::string clip(const std::string& text, std::size_t n) { return text.substr(0, n); }
}  // namespace

HealthPublisher::HealthPublisher(Participant& participant, std::string service,
                                 std::chrono::milliseconds period)
    : participant_(participant),
      service_(std::move(service)),
      host_(host_name()),
      period_(period),
      writer_(std::make_unique<Writer<idl::HealthPubSubType>>(participant, kHealthTopic)) {
  thread_ = std::thread([this] { run(); });
}

HealthPublisher::~HealthPublisher() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
    state_ = ServiceState::kStopping;
    message_ = "shutting down";
  }
  wake_.notify_all();
  thread_.join();
  // The last report carries the counters as last refreshed: what the refresh callback reads may
  // already be gone (it usually belongs to the service, destroyed before its health publisher).
  publish(false);
}

void HealthPublisher::set_counter(const std::string& name, std::uint64_t value) {
  std::lock_guard lock(mutex_);
  counters_[name] = value;
}

void HealthPublisher::add_counter(const std::string& name, std::uint64_t delta) {
  std::lock_guard lock(mutex_);
  counters_[name] += delta;
}

void HealthPublisher::on_report(std::function<void(HealthPublisher&)> refresh) {
  std::lock_guard lock(mutex_);
  refresh_ = std::move(refresh);
}

void HealthPublisher::set_state(ServiceState state, const std::string& message) {
  std::lock_guard lock(mutex_);
  state_ = state;
  message_ = message;
}

void HealthPublisher::publish_now() { publish(true); }

void HealthPublisher::publish(bool refresh_counters) {
  std::function<void(HealthPublisher&)> refresh;
  {
    std::lock_guard lock(mutex_);
    refresh = refresh_;
  }
  if (refresh && refresh_counters) refresh(*this);

  idl::Health health;
  health.service(clip(service_, 48));
  health.host(clip(host_, 64));
  health.pid(static_cast<std::uint32_t>(getpid()));
  health.stamp_ns(common::monotonic_ns());
  {
    std::lock_guard lock(mutex_);
    health.state(static_cast<idl::HealthState>(state_));
    health.message(clip(message_, 256));
    for (const auto& [name, value] : counters_) {
      if (health.counter_names().size() >= idl::HEALTH_MAX_COUNTERS) break;
      health.counter_names().push_back(clip(name, 48));
      health.counter_values().push_back(value);
    }
  }
  const auto processing = processing_.summary();
  const auto latency = latency_.summary();
  health.processing_p50_us(processing.p50_us);
  health.processing_p99_us(processing.p99_us);
  health.latency_p50_us(latency.p50_us);
  health.latency_p99_us(latency.p99_us);
  writer_->write(health);
}

void HealthPublisher::run() {
  std::unique_lock lock(mutex_);
  while (!stop_) {
    lock.unlock();
    publish_now();
    lock.lock();
    wake_.wait_for(lock, period_, [this] { return stop_; });
  }
}

}  // namespace flatsight::dds
