#include "flatsight/common/latency_stats.hpp"

#include <algorithm>
#include <cmath>

namespace flatsight::common {

LatencyStats::LatencyStats(std::size_t window) : ring_(window == 0 ? 1 : window, 0.0) {}

void LatencyStats::record_us(double microseconds) {
  std::lock_guard lock(mutex_);
  if (!std::isfinite(microseconds) || microseconds < 0.0) {
    ++rejected_;
    return;
  }
  ring_[next_] = microseconds;
  next_ = (next_ + 1) % ring_.size();
  filled_ = std::min(filled_ + 1, ring_.size());
  ++count_;
}

LatencyStats::Summary LatencyStats::summary() const {
  std::vector<double> values;
  Summary s;
  {
    std::lock_guard lock(mutex_);
    values.assign(ring_.begin(), ring_.begin() + static_cast<std::ptrdiff_t>(filled_));
    s.count = count_;
  }
  s.window = values.size();
  if (values.empty()) return s;
  double sum = 0.0;
  for (double v : values) sum += v;
  s.mean_us = sum / static_cast<double>(values.size());
  s.max_us = *std::max_element(values.begin(), values.end());
  s.p50_us = percentile(values, 50.0);
  s.p99_us = percentile(std::move(values), 99.0);
  return s;
}

std::uint64_t LatencyStats::rejected() const {
  std::lock_guard lock(mutex_);
  return rejected_;
}

double percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  p = std::clamp(p, 0.0, 100.0);
  // Nearest rank: the smallest value such that at least p % of the samples are <= it.
  auto rank = static_cast<std::size_t>(std::ceil(p / 100.0 * static_cast<double>(values.size())));
  if (rank == 0) rank = 1;
  auto nth = values.begin() + static_cast<std::ptrdiff_t>(rank - 1);
  std::nth_element(values.begin(), nth, values.end());
  return *nth;
}

}  // namespace flatsight::common
