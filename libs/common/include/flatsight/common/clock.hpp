#pragma once
/// The one clock of the system: monotonic nanoseconds, shared by every time stamp on every topic.

#include <cstdint>

namespace flatsight::common {

/// CLOCK_MONOTONIC in integer nanoseconds. Comparable between processes on one host.
std::int64_t monotonic_ns();

/// CLOCK_REALTIME in integer nanoseconds (wall clock, for file names and reports only).
std::int64_t wall_clock_ns();

}  // namespace flatsight::common
