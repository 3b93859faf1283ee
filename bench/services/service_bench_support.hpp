#pragma once
// What the end-to-end service benchmarks share: the machine's load, the health counters of a
// service, percentiles for the JSON report.

#include <sched.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <cstdint>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <flatsight/idl/Health.h>

#include "flatsight/common/latency_stats.hpp"
#include "../common/proc_stats.hpp"

namespace flatsight::bench {

/// The health counter `name` of a report, 0 when absent.
inline std::uint64_t counter(const idl::Health& h, const std::string& name) {
  for (std::size_t i = 0; i < h.counter_names().size(); ++i) {
    if (h.counter_names()[i].to_string() == name) return h.counter_values()[i];
  }
  return 0;
}

/// {count, p50, p99, max} of `v` (nearest rank, as the services' own statistics).
inline nlohmann::json percentiles(std::vector<double> v) {
  if (v.empty()) return nlohmann::json{{"count", 0}};
  const double max = *std::max_element(v.begin(), v.end());
  return {{"count", v.size()},
          {"p50", common::percentile(v, 50)},
          {"p99", common::percentile(v, 99)},
          {"max", max}};
}

/// SCHED_FIFO at `priority` for this thread and the threads it creates after (`--rt-priority`);
/// false, with the reason on stderr under `bench`'s name, when the system refuses.
inline bool set_fifo_priority(int priority, const char* bench) {
  sched_param param{};
  param.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_FIFO, &param) == 0) return true;
  std::fprintf(stderr, "%s: --rt-priority %d: SCHED_FIFO refused (%s)\n", bench, priority, std::strerror(errno));
  return false;
}

}  // namespace flatsight::bench
