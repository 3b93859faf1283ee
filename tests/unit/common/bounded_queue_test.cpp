#include <catch2/catch.hpp>

#include <thread>

#include "flatsight/common/bounded_queue.hpp"

using flatsight::common::BoundedQueue;
using flatsight::common::OverflowPolicy;

TEST_CASE("a queue within its bound drops nothing and keeps the order", "[queue]") {
  BoundedQueue<int> q(4);
  for (int i = 0; i < 4; ++i) CHECK(q.push(i));
  CHECK(q.dropped() == 0);
  for (int i = 0; i < 4; ++i) CHECK(q.try_pop() == i);
  CHECK_FALSE(q.try_pop());
}

TEST_CASE("a full drop-oldest queue evicts the oldest item and counts it", "[queue]") {
  BoundedQueue<int> q(3, OverflowPolicy::kDropOldest);
  for (int i = 0; i < 5; ++i) q.push(i);
  CHECK(q.dropped() == 2);
  CHECK(q.pushed() == 5);
  CHECK(q.try_pop() == 2);
  CHECK(q.try_pop() == 3);
  CHECK(q.try_pop() == 4);
}

TEST_CASE("a full drop-newest queue refuses the new item and counts it", "[queue]") {
  BoundedQueue<int> q(2, OverflowPolicy::kDropNewest);
  CHECK(q.push(1));
  CHECK(q.push(2));
  CHECK_FALSE(q.push(3));
  CHECK(q.dropped() == 1);
  CHECK(q.try_pop() == 1);
  CHECK(q.try_pop() == 2);
  CHECK(q.high_water() == 2);
}

TEST_CASE("pushes after close are refused and counted, pending items still drain", "[queue]") {
  BoundedQueue<int> q(4);
  q.push(7);
  q.close();
  CHECK_FALSE(q.push(8));
  CHECK(q.dropped() == 1);
  CHECK(q.pop_for(std::chrono::milliseconds(10)) == 7);
  CHECK_FALSE(q.pop_for(std::chrono::milliseconds(10)));
}

TEST_CASE("close wakes a consumer waiting on an empty queue", "[queue]") {
  BoundedQueue<int> q(4);
  std::thread closer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    q.close();
  });
  const auto start = std::chrono::steady_clock::now();
  CHECK_FALSE(q.pop_for(std::chrono::seconds(10)));
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(5));
  closer.join();
}

TEST_CASE("items pushed by several producers are all either delivered or counted as dropped", "[queue]") {
  BoundedQueue<int> q(16);
  std::atomic<int> popped{0};
  std::atomic<bool> done{false};
  std::thread consumer([&] {
    while (!done || q.size() > 0) {
      if (q.pop_for(std::chrono::milliseconds(1))) ++popped;
    }
  });
  std::vector<std::thread> producers;
  for (int p = 0; p < 4; ++p) {
    producers.emplace_back([&] {
      for (int i = 0; i < 5000; ++i) q.push(i);
    });
  }
  for (auto& t : producers) t.join();
  done = true;
  consumer.join();
  CHECK(static_cast<std::uint64_t>(popped.load()) + q.dropped() == 20000);
}
