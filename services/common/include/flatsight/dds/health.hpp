#pragma once
/// The health of a service, published once a second on `flatsight/health`.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "flatsight/common/latency_stats.hpp"
#include "flatsight/dds/participant.hpp"

namespace flatsight::idl {
class HealthPubSubType;
}

namespace flatsight::dds {

template <typename PubSubT>
class Writer;

/// Health state, in order of severity (mirrors flatsight::idl::HealthState).
enum class ServiceState { kStarting, kOk, kWarning, kError, kStopping };

/// Counters, timings and state of one service, published at a fixed period by a thread of its own.
class HealthPublisher {
 public:
  HealthPublisher(Participant& participant, std::string service,
                  std::chrono::milliseconds period = std::chrono::milliseconds(1000));
  ~HealthPublisher();  ///< publishes a last STOPPING report (without calling the refresh callback)

  /// Sets a counter (creating it); the value is published as is.
  void set_counter(const std::string& name, std::uint64_t value);
  /// Adds to a counter (creating it at 0).
  void add_counter(const std::string& name, std::uint64_t delta = 1);
  /// Called before each report to refresh counters kept elsewhere (queue drops, ...).
  void on_report(std::function<void(HealthPublisher&)> refresh);
  /// The state and the reason it is not OK.
  void set_state(ServiceState state, const std::string& message = "");

  common::LatencyStats& processing() { return processing_; }
  common::LatencyStats& latency() { return latency_; }

  /// Publishes one report now (also done by the thread every period).
  void publish_now();

 private:
  void run();
  void publish(bool refresh_counters);

  Participant& participant_;
  std::string service_;
  std::string host_;
  std::chrono::milliseconds period_;
  std::unique_ptr<Writer<idl::HealthPubSubType>> writer_;
  common::LatencyStats processing_{1024};
  common::LatencyStats latency_{1024};
  std::mutex mutex_;
  std::map<std::string, std::uint64_t> counters_;
  std::function<void(HealthPublisher&)> refresh_;
  ServiceState state_ = ServiceState::kStarting;
  std::string message_;
  std::condition_variable wake_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace flatsight::dds
