#pragma once
/// A bounded multi-producer queue handing work from DDS callbacks to a worker thread.
///
/// A full queue never blocks the producer: depending on the policy the newest item is refused or
/// the oldest is evicted, and either way the drop is counted. The counter is what a service
/// publishes in `flatsight/health`, so that nothing is lost silently.

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <utility>

namespace flatsight::common {

/// What a full queue does with a new item.
enum class OverflowPolicy {
  kDropNewest,  ///< refuse the new item (keeps the oldest pending work: reliable streams)
  kDropOldest,  ///< evict the oldest item (keeps the freshest data: camera frames)
};

template <typename T>
class BoundedQueue {
 public:
  /// @param capacity maximum number of pending items, at least 1.
  explicit BoundedQueue(std::size_t capacity, OverflowPolicy policy = OverflowPolicy::kDropOldest)
      : capacity_(capacity == 0 ? 1 : capacity), policy_(policy) {}

  BoundedQueue(const BoundedQueue&) = delete;
  BoundedQueue& operator=(const BoundedQueue&) = delete;

  /// Adds an item without blocking. Returns false if an item (this one or the oldest) was dropped.
  /// After close() every push is refused and counted as dropped.
  bool push(T item) {
    bool dropped = false;
    {
      std::lock_guard lock(mutex_);
      ++pushed_;
      if (closed_) {
        ++dropped_;
        return false;
      }
      if (items_.size() >= capacity_) {
        ++dropped_;
        dropped = true;
        if (policy_ == OverflowPolicy::kDropNewest) return false;
        items_.pop_front();
      }
      items_.push_back(std::move(item));
      high_water_ = std::max(high_water_, items_.size());
    }
    cv_.notify_one();
    return !dropped;
  }

  /// Waits up to `timeout` for an item. Returns nothing on timeout or when closed and drained.
  template <typename Rep, typename Period>
  std::optional<T> pop_for(std::chrono::duration<Rep, Period> timeout) {
    std::unique_lock lock(mutex_);
    if (!cv_.wait_for(lock, timeout, [this] { return !items_.empty() || closed_; })) return {};
    if (items_.empty()) return {};
    T item = std::move(items_.front());
    items_.pop_front();
    return item;
  }

  /// Takes an item if one is pending, without waiting.
  std::optional<T> try_pop() {
    std::lock_guard lock(mutex_);
    if (items_.empty()) return {};
    T item = std::move(items_.front());
    items_.pop_front();
    return item;
  }

  /// Refuses further pushes and wakes every waiting consumer; pending items can still be popped.
  void close() {
    {
      std::lock_guard lock(mutex_);
      closed_ = true;
    }
    cv_.notify_all();
  }

  std::size_t size() const {
    std::lock_guard lock(mutex_);
    return items_.size();
  }
  std::size_t capacity() const { return capacity_; }
  /// Items offered to push() since construction.
  std::uint64_t pushed() const {
    std::lock_guard lock(mutex_);
    return pushed_;
  }
  /// Items lost to overflow or offered after close().
  std::uint64_t dropped() const {
    std::lock_guard lock(mutex_);
    return dropped_;
  }
  /// Largest number of pending items seen.
  std::size_t high_water() const {
    std::lock_guard lock(mutex_);
    return high_water_;
  }

 private:
  const std::size_t capacity_;
  const OverflowPolicy policy_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<T> items_;
  bool closed_ = false;
  std::uint64_t pushed_ = 0;
  std::uint64_t dropped_ = 0;
  std::size_t high_water_ = 0;
};

}  // namespace flatsight::common
