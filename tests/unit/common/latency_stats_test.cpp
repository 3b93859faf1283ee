#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "flatsight/common/latency_stats.hpp"

using flatsight::common::LatencyStats;
using flatsight::common::percentile;

TEST_CASE("percentiles of 1..100 are the nearest ranks", "[stats]") {
  LatencyStats stats(1000);
  for (int i = 100; i >= 1; --i) stats.record_us(i);
  const auto s = stats.summary();
  CHECK(s.count == 100);
  CHECK(s.p50_us == 50.0);
  CHECK(s.p99_us == 99.0);
  CHECK(s.max_us == 100.0);
  CHECK(s.mean_us == Approx(50.5));
}

TEST_CASE("the window keeps only the most recent samples", "[stats]") {
  LatencyStats stats(10);
  for (int i = 0; i < 10; ++i) stats.record_us(1000.0);
  for (int i = 0; i < 10; ++i) stats.record_us(1.0);
  const auto s = stats.summary();
  CHECK(s.count == 20);
  CHECK(s.window == 10);
  CHECK(s.max_us == 1.0);
  CHECK(s.p99_us == 1.0);
}

TEST_CASE("negative and non-finite durations are rejected, not averaged", "[stats]") {
  LatencyStats stats(10);
  stats.record_us(5.0);
  stats.record_us(-3.0);
  stats.record_us(std::numeric_limits<double>::quiet_NaN());
  stats.record_us(std::numeric_limits<double>::infinity());
  CHECK(stats.rejected() == 3);
  CHECK(stats.summary().count == 1);
  CHECK(stats.summary().mean_us == 5.0);
}

TEST_CASE("an empty window summarises to zeros", "[stats]") {
  LatencyStats stats(10);
  const auto s = stats.summary();
  CHECK(s.count == 0);
  CHECK(s.p99_us == 0.0);
  CHECK(percentile({}, 50) == 0.0);
}

TEST_CASE("a single sample is every percentile", "[stats]") {
  CHECK(percentile({7.0}, 1) == 7.0);
  CHECK(percentile({7.0}, 99) == 7.0);
}
