#pragma once
/// Typed writers and readers. A Reader's DDS listener only moves samples into a bounded queue;
/// the service's worker thread pops them. Queue overflow is counted, never silent.

#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "flatsight/common/bounded_queue.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/participant.hpp"
#include "flatsight/dds/topics.hpp"

namespace flatsight::dds {

/// The name of a Fast DDS return code (eprosima::fastrtps::types::ReturnCode_t), for messages.
inline const char* return_code_name(std::uint32_t code) {
  static const char* const kNames[] = {"RETCODE_OK", "RETCODE_ERROR", "RETCODE_UNSUPPORTED",
                                       "RETCODE_BAD_PARAMETER", "RETCODE_PRECONDITION_NOT_MET",
                                       "RETCODE_OUT_OF_RESOURCES", "RETCODE_NOT_ENABLED",
                                       "RETCODE_IMMUTABLE_POLICY", "RETCODE_INCONSISTENT_POLICY",
                                       "RETCODE_ALREADY_DELETED", "RETCODE_TIMEOUT", "RETCODE_NO_DATA",
                                       "RETCODE_ILLEGAL_OPERATION", "RETCODE_NOT_ALLOWED_BY_SECURITY"};
  return code < sizeof(kNames) / sizeof(kNames[0]) ? kNames[code] : "an unknown return code";
}

/// Writes samples of `PubSubT::type` on one topic with the QoS of that topic.
template <typename PubSubT>
class Writer {
 public:
  using Sample = typename PubSubT::type;

  /// Throws std::runtime_error when the topic or writer cannot be created (start-up only).
  Writer(Participant& participant, const std::string& topic_name)
      : participant_(participant), topic_name_(topic_name) {
    auto* topic = participant.topic<PubSubT>(topic_name);
    if (topic == nullptr) throw std::runtime_error("cannot create DDS topic " + topic_name);
    writer_ = participant.publisher()->create_datawriter(topic, writer_qos(qos_of(topic_name)),
                                                         &listener_);
    if (writer_ == nullptr) throw std::runtime_error("cannot create DDS writer on " + topic_name);
  }
  ~Writer() { participant_.publisher()->delete_datawriter(writer_); }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  /// Publishes one sample. Returns false (and counts it) if DDS refused it; the 1st, 10th,
  /// 100th ... refusal is said on stderr with DDS' return code and the topic. An exception from
  /// DDS is such a refusal too (Fast DDS 2.9 throws boost::interprocess::interprocess_exception
  /// when a reader process was killed holding a lock of the shared memory it notifies): the
  /// writing process goes on instead of terminating.
  bool write(const Sample& sample) {
    std::uint32_t code = 0;
    std::string what;
    try {
      const auto rc = writer_->write(const_cast<Sample*>(&sample), eprosima::fastrtps::rtps::InstanceHandle_t());
      if (rc == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
        ++written_;
        return true;
      }
      code = rc();
    } catch (const std::exception& e) {
      code = kException;
      what = e.what();
    }
    const std::uint64_t n = ++failed_;
    last_error_.store(code);
    if (n == 1 || n == 10 || n == 100 || n == 1000 || n % 10000 == 0) {
      if (code == kException) {
        std::fprintf(stderr, "flatsight: DDS failed writing a sample on %s: %s (%llu refused so far)\n",
                     topic_name_.c_str(), what.c_str(), static_cast<unsigned long long>(n));
      } else {
        std::fprintf(stderr, "flatsight: DDS refused a sample on %s: %s (%llu refused so far)\n",
                     topic_name_.c_str(), return_code_name(code), static_cast<unsigned long long>(n));
      }
    }
    return false;
  }
  /// last_error() of a write that threw.
  static constexpr std::uint32_t kException = 0xffffffffU;
  /// DDS' return code of the last refused write (eprosima::fastrtps::types::ReturnCode_t values;
  /// kException: it threw), 0: none.
  std::uint32_t last_error() const { return last_error_.load(); }

  /// Number of readers currently matched.
  int matched() const { return listener_.matched.load(); }
  /// Waits until at least `count` readers are matched; false on timeout.
  bool wait_for_readers(int count, std::chrono::milliseconds timeout) const {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (matched() < count) {
      if (std::chrono::steady_clock::now() > until) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }
  std::uint64_t written() const { return written_.load(); }
  std::uint64_t failed() const { return failed_.load(); }
  eprosima::fastdds::dds::DataWriter* get() const { return writer_; }

 private:
  struct Listener : eprosima::fastdds::dds::DataWriterListener {
    void on_publication_matched(eprosima::fastdds::dds::DataWriter*,
                                const eprosima::fastdds::dds::PublicationMatchedStatus& s) override {
      matched.store(s.current_count);
    }
    std::atomic<int> matched{0};
  };

  Participant& participant_;
  std::string topic_name_;
  Listener listener_;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
  std::atomic<std::uint64_t> written_{0};
  std::atomic<std::uint64_t> failed_{0};
  std::atomic<std::uint32_t> last_error_{0};
};

/// A received sample and when it arrived (CLOCK_MONOTONIC ns, for latency statistics).
template <typename Sample>
struct Received {
  Sample sample;
  std::int64_t received_ns = 0;
};

/// Reads samples of `PubSubT::type` from one topic into a bounded queue.
template <typename PubSubT>
class Reader {
 public:
  using Sample = typename PubSubT::type;

  /// Throws std::runtime_error when the topic or reader cannot be created (start-up only).
  Reader(Participant& participant, const std::string& topic_name, std::size_t queue_capacity,
         common::OverflowPolicy policy = common::OverflowPolicy::kDropOldest)
      : participant_(participant), listener_(queue_capacity, policy) {
    auto* topic = participant.topic<PubSubT>(topic_name);
    if (topic == nullptr) throw std::runtime_error("cannot create DDS topic " + topic_name);
    reader_ = participant.subscriber()->create_datareader(topic, reader_qos(qos_of(topic_name)),
                                                          &listener_);
    if (reader_ == nullptr) throw std::runtime_error("cannot create DDS reader on " + topic_name);
  }
  ~Reader() {
    reader_->set_listener(nullptr);
    participant_.subscriber()->delete_datareader(reader_);
  }
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  /// The next sample, waiting up to `timeout`.
  template <typename Rep, typename Period>
  std::optional<Received<Sample>> pop_for(std::chrono::duration<Rep, Period> timeout) {
    return listener_.queue.pop_for(timeout);
  }
  /// Hands a popped sample back once done with it: the next sample is taken into its storage.
  /// Optional; for large samples (frames) it saves an allocation, its page faults and the zeroing
  /// of the pixel sequence on every sample. At most the queue's capacity is kept.
  void recycle(Received<Sample>&& item) { listener_.recycle(std::move(item)); }
  /// Fills the pool of spare samples to `count` copies of `prototype` now, at start, and keeps up to
  /// `count` recycled samples from then on. With `count` >= the queue's capacity + 2 (the queue
  /// full, one sample in the worker's hands, one being taken), every sample is taken into storage
  /// made here: the memory a burst after a stall needs is resident from the start instead of
  /// growing the process by one sample at each new high-water mark.
  void fill_spares(const Sample& prototype, std::size_t count) { listener_.fill_spares(prototype, count); }
  /// Stops queueing; waiting workers wake up.
  void close() { listener_.queue.close(); }

  int matched() const { return listener_.matched.load(); }
  bool wait_for_writers(int count, std::chrono::milliseconds timeout) const {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (matched() < count) {
      if (std::chrono::steady_clock::now() > until) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }
  /// Samples taken from DDS.
  std::uint64_t received() const { return listener_.queue.pushed(); }
  /// Samples lost: queue overflow, plus samples DDS reports as lost (best-effort gaps).
  std::uint64_t dropped() const { return listener_.queue.dropped() + listener_.lost.load(); }
  /// The two parts of dropped(): queue overflow (the worker fell behind), and samples DDS reported
  /// lost (overwritten in the writer's history before they were taken, or lost on a link).
  std::uint64_t queue_dropped() const { return listener_.queue.dropped(); }
  std::uint64_t dds_lost() const { return listener_.lost.load(); }
  std::size_t queue_high_water() const { return listener_.queue.high_water(); }

 private:
  struct Listener : eprosima::fastdds::dds::DataReaderListener {
    Listener(std::size_t capacity, common::OverflowPolicy policy)
        : queue(capacity, policy), max_spares(capacity) {}
    void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
      // Runs on a DDS thread: take, stamp, queue; nothing else, and nothing may throw.
      try {
        eprosima::fastdds::dds::SampleInfo info;
        while (true) {
          Received<Sample> item = spare();
          if (reader->take_next_sample(&item.sample, &info) != ReturnCode_t::RETCODE_OK) {
            recycle(std::move(item));
            break;
          }
          if (!info.valid_data) {
            recycle(std::move(item));
            continue;
          }
          item.received_ns = common::monotonic_ns();
          queue.push(std::move(item));
        }
      } catch (...) {
        lost.fetch_add(1);
      }
    }
    void on_subscription_matched(eprosima::fastdds::dds::DataReader*,
                                 const eprosima::fastdds::dds::SubscriptionMatchedStatus& s) override {
      matched.store(s.current_count);
    }
    void on_sample_lost(eprosima::fastdds::dds::DataReader*,
                        const eprosima::fastdds::dds::SampleLostStatus& s) override {
      lost.fetch_add(static_cast<std::uint64_t>(s.total_count_change));
    }
    Received<Sample> spare() {
      std::lock_guard lock(spares_mutex);
      if (spares.empty()) return {};
      Received<Sample> item = std::move(spares.back());
      spares.pop_back();
      return item;
    }
    void recycle(Received<Sample>&& item) {
      std::lock_guard lock(spares_mutex);
      if (spares.size() < max_spares) spares.push_back(std::move(item));
    }
    void fill_spares(const Sample& prototype, std::size_t count) {
      // Made outside the lock: the DDS thread takes samples meanwhile.
      std::vector<Received<Sample>> made(count, Received<Sample>{prototype, 0});
      std::lock_guard lock(spares_mutex);
      max_spares = std::max(max_spares, count);
      while (spares.size() < count && !made.empty()) {
        spares.push_back(std::move(made.back()));
        made.pop_back();
      }
    }
    common::BoundedQueue<Received<Sample>> queue;
    std::mutex spares_mutex;
    std::vector<Received<Sample>> spares;
    std::size_t max_spares;  // guarded by spares_mutex
    std::atomic<int> matched{0};
    std::atomic<std::uint64_t> lost{0};
  };

  using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;
  Participant& participant_;
  Listener listener_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
};

}  // namespace flatsight::dds
