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

namespace flatsight::bench {

inline std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// /proc/loadavg's 1, 5 and 15 minute load averages.
inline nlohmann::json load_average() {
  double a = 0, b = 0, c = 0;
  std::istringstream(read_text("/proc/loadavg")) >> a >> b >> c;
  return nlohmann::json::array({a, b, c});
}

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

/// The Fast DDS shared-memory files (data sharing pools, SHM transport segments) that process
/// `pid` has mapped, with the bytes mapped of each, from /proc/<pid>/maps.
inline nlohmann::json shm_mappings(int pid) {
  std::map<std::string, std::uint64_t> mapped;
  std::istringstream maps(read_text("/proc/" + std::to_string(pid) + "/maps"));
  std::string line;
  while (std::getline(maps, line)) {
    const auto at = line.find("/dev/shm/");
    if (at == std::string::npos) continue;
    unsigned long long begin = 0, end = 0;
    if (std::sscanf(line.c_str(), "%llx-%llx", &begin, &end) != 2) continue;
    mapped[line.substr(at + 9)] += end - begin;
  }
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [name, bytes] : mapped) out.push_back({{"file", name}, {"mapped_bytes", bytes}});
  return out;
}

}  // namespace flatsight::bench
