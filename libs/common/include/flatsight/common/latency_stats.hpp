#pragma once
/// Rolling statistics of a duration (processing time, latency) for the health topic.

#include <cstddef>
#include <cstdint>
#include <mutex>
#include <vector>

namespace flatsight::common {

/// Percentiles over the most recent `window` samples, plus totals since construction.
/// Thread-safe: one thread records, another reads a summary.
class LatencyStats {
 public:
  struct Summary {
    std::uint64_t count = 0;  ///< samples recorded since construction
    std::size_t window = 0;   ///< samples the percentiles are computed over
    double mean_us = 0.0;     ///< over the window; 0 when empty
    double p50_us = 0.0;      ///< nearest-rank percentiles over the window; 0 when empty
    double p99_us = 0.0;
    double max_us = 0.0;
  };

  /// @param window number of most recent samples kept (at least 1).
  explicit LatencyStats(std::size_t window = 1024);

  /// Records one duration in microseconds. Negative or non-finite values are ignored and counted
  /// in rejected() (a clock going backwards must not poison the percentiles).
  void record_us(double microseconds);

  Summary summary() const;
  std::uint64_t rejected() const;

 private:
  mutable std::mutex mutex_;
  std::vector<double> ring_;
  std::size_t next_ = 0;
  std::size_t filled_ = 0;
  std::uint64_t count_ = 0;
  std::uint64_t rejected_ = 0;
};

/// Nearest-rank percentile (p in [0, 100]) of unsorted values; 0 for an empty set.
double percentile(std::vector<double> values, double p);

}  // namespace flatsight::common
