#pragma once
// What every end-to-end bench reads of the machine and of the processes it starts, from /proc:
// the load average, a process's CPU time, resident memory and Fast DDS shared-memory mappings.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

namespace flatsight::bench {

/// The whole file, or "" when it cannot be read.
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

/// utime + stime of process `pid` so far, s (fields 14 and 15 of /proc/<pid>/stat); -1 when it is
/// gone or the file cannot be read.
inline double cpu_seconds(int pid) {
  const std::string stat = read_text("/proc/" + std::to_string(pid) + "/stat");
  const auto close = stat.rfind(')');
  if (close == std::string::npos || close + 2 > stat.size()) return -1.0;
  std::istringstream in(stat.substr(close + 2));
  std::string field;
  unsigned long long utime = 0, stime = 0;
  int i = 3;
  for (; i <= 15 && in >> field; ++i) {
    if (i == 14) utime = std::stoull(field);
    if (i == 15) stime = std::stoull(field);
  }
  if (i <= 15) return -1.0;
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

struct Memory {
  double rss_kb = 0;
  double pss_kb = 0;
};

/// Rss and Pss of process `pid` from /proc/<pid>/smaps_rollup (kB).
inline Memory memory_of(int pid) {
  Memory m;
  std::istringstream in(read_text("/proc/" + std::to_string(pid) + "/smaps_rollup"));
  std::string line;
  while (std::getline(in, line)) {
    double v = 0;
    if (std::sscanf(line.c_str(), "Rss: %lf kB", &v) == 1) m.rss_kb = v;
    if (std::sscanf(line.c_str(), "Pss: %lf kB", &v) == 1) m.pss_kb = v;
  }
  return m;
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
