// The service with fake sources and outputs: what it publishes, the rate it asks of the camera,
// what it does when the camera goes away or the speed source stops answering.
#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>
#include <vector>

#include <flatsight/idl/Frame.h>
#include <flatsight/idl/SpeedSample.h>

#include "flatsight/acquisition/service.hpp"
#include "flatsight/common/clock.hpp"

using namespace flatsight::acquisition;
namespace idl = flatsight::idl;
using flatsight::dds::ServiceState;

namespace {

/// What the fakes share with the test (the service owns the fakes themselves).
struct Shared {
  std::mutex mutex;
  std::vector<double> rates_set;
  std::atomic<bool> present{true};  // the camera is there
  std::atomic<int> opens{0};
  std::atomic<double> speed_mps{1.0};
  std::atomic<bool> speed_answers{true};
};

class FakeCamera final : public CameraSource {
 public:
  explicit FakeCamera(Shared& s) : s_(s) {}
  std::string name() const override { return "fake"; }
  bool open(std::string* error) override {
    if (!s_.present) {
      *error = "not there";
      return false;
    }
    ++s_.opens;
    open_ = true;
    return true;
  }
  void close() override { open_ = false; }
  RateLimits rate_limits() const override { return {5.0, 100.0}; }
  double set_frame_rate(double hz, std::string*) override {
    std::lock_guard lock(s_.mutex);
    s_.rates_set.push_back(hz);
    return hz;
  }
  GrabResult grab(idl::Frame& frame, std::chrono::milliseconds) override {
    if (!open_ || !s_.present) return {GrabStatus::kLost, "unplugged"};
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    frame.width(4);
    frame.height(2);
    frame.step(4);
    frame.pixels().assign(8, 7);
    frame.stamp_ns(flatsight::common::monotonic_ns());
    return {GrabStatus::kFrame, ""};
  }

 private:
  Shared& s_;
  bool open_ = false;
};

class FakeSpeed final : public SpeedSource {
 public:
  explicit FakeSpeed(Shared& s) : s_(s) {}
  std::string name() const override { return "fake-speed"; }
  SpeedReadout read() override {
    SpeedReadout r;
    r.stamp_ns = flatsight::common::monotonic_ns();
    if (!s_.speed_answers) {
      r.error = "timeout";
      return r;
    }
    r.valid = true;
    r.speed_mps = s_.speed_mps;
    return r;
  }

 private:
  Shared& s_;
};

class FakeOutputs final : public Outputs {
 public:
  bool write_frame(const idl::Frame& f) override {
    std::lock_guard lock(mutex);
    frame_seqs.push_back(f.seq());
    frame_rates.push_back(f.rate_hz());
    return true;
  }
  bool write_speed(const idl::SpeedSample& s) override {
    std::lock_guard lock(mutex);
    speeds.push_back(s);
    return true;
  }
  std::mutex mutex;
  std::vector<std::uint64_t> frame_seqs;
  std::vector<double> frame_rates;
  std::vector<idl::SpeedSample> speeds;
};

CameraConfig camera_config() {
  CameraConfig c;
  c.frames_per_m = 20.0;
  c.rate_hz = 40.0;
  c.min_rate_hz = 1.0;
  c.max_rate_hz = 1000.0;
  c.reconnect_initial_s = 0.05;
  c.reconnect_max_s = 0.2;
  c.grab_timeout_ms = 50;
  return c;
}

SpeedConfig speed_config() {
  SpeedConfig s;
  s.poll_hz = 200.0;
  return s;
}

template <typename Pred>
bool eventually(Pred pred, double seconds = 5.0) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < until) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return pred();
}

}  // namespace

TEST_CASE("frames are published with sequence numbers rising by one and the rate set",
          "[acquisition][service]") {
  Shared shared;
  FakeOutputs out;
  AcquisitionService service(camera_config(), speed_config(), std::make_unique<FakeCamera>(shared),
                             std::make_unique<FakeSpeed>(shared), out);
  service.start();
  REQUIRE(eventually([&] { return service.status().counters.frames >= 20; }));
  service.stop();
  std::lock_guard lock(out.mutex);
  for (std::size_t i = 0; i < out.frame_seqs.size(); ++i) REQUIRE(out.frame_seqs[i] == i);
  // 1 m/s * 20 frames/m, inside the fake camera's [5, 100] Hz
  CHECK(out.frame_rates.back() == Approx(20.0));
  CHECK(service.status().state == ServiceState::kOk);
}

TEST_CASE("the camera rate follows the speed and is clamped to the camera's limits",
          "[acquisition][service]") {
  Shared shared;
  FakeOutputs out;
  AcquisitionService service(camera_config(), speed_config(), std::make_unique<FakeCamera>(shared),
                             std::make_unique<FakeSpeed>(shared), out);
  service.start();
  REQUIRE(eventually([&] { return std::abs(service.status().rate_hz - 20.0) < 1e-9; }));
  shared.speed_mps = 2.0;
  REQUIRE(eventually([&] { return std::abs(service.status().rate_hz - 40.0) < 1e-9; }));
  shared.speed_mps = 30.0;  // 600 Hz wanted, the camera stops at 100
  REQUIRE(eventually([&] { return std::abs(service.status().rate_hz - 100.0) < 1e-9; }));
  shared.speed_mps = 2.01;  // back down from the limit: 40.2 Hz
  REQUIRE(eventually([&] { return std::abs(service.status().rate_hz - 40.2) < 1e-9; }));
  const auto changes = service.status().counters.rate_changes;
  shared.speed_mps = 2.02;  // 40.4 Hz: within 2 % of 40.2, not re-programmed
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  CHECK(service.status().counters.rate_changes == changes);
  service.stop();
}

TEST_CASE("a camera that disappears is reopened with backoff and the reconnection is counted",
          "[acquisition][service]") {
  Shared shared;
  FakeOutputs out;
  AcquisitionService service(camera_config(), speed_config(), std::make_unique<FakeCamera>(shared),
                             std::make_unique<FakeSpeed>(shared), out);
  service.start();
  REQUIRE(eventually([&] { return service.status().counters.frames >= 5; }));
  shared.present = false;
  REQUIRE(eventually([&] { return !service.status().camera_connected; }));
  const auto down = service.status();
  CHECK(down.state == ServiceState::kError);
  CHECK(down.message.find("camera fake") != std::string::npos);
  REQUIRE(eventually([&] { return service.status().counters.connect_failures >= 2; }));
  const auto frames_before = service.status().counters.frames;
  shared.present = true;
  REQUIRE(eventually([&] { return service.status().counters.frames > frames_before + 5; }));
  const auto up = service.status();
  CHECK(up.counters.reconnects == 1);
  CHECK(up.counters.camera_lost == 1);
  CHECK(up.camera_connected);
  service.stop();
  // sequence numbers keep rising across the reconnection
  std::lock_guard lock(out.mutex);
  for (std::size_t i = 0; i < out.frame_seqs.size(); ++i) REQUIRE(out.frame_seqs[i] == i);
}

TEST_CASE("a speed source that stops answering gives invalid samples and a warning, never the old value",
          "[acquisition][service]") {
  Shared shared;
  shared.speed_mps = 1.5;
  FakeOutputs out;
  AcquisitionService service(camera_config(), speed_config(), std::make_unique<FakeCamera>(shared),
                             std::make_unique<FakeSpeed>(shared), out);
  service.start();
  REQUIRE(eventually([&] { return service.status().counters.speed_samples >= 5 && service.status().counters.frames > 0; }));
  shared.speed_answers = false;
  REQUIRE(eventually([&] { return service.status().counters.speed_invalid >= 5; }));
  const auto s = service.status();
  CHECK(s.state == ServiceState::kWarning);
  CHECK(s.message.find("timeout") != std::string::npos);
  CHECK(s.rate_hz == Approx(30.0));  // the rate of the last valid speed is held
  service.stop();
  std::lock_guard lock(out.mutex);
  bool seen_invalid = false;
  for (const auto& sample : out.speeds) {
    if (!sample.valid()) {
      seen_invalid = true;
      CHECK(sample.speed_mps() == 0.0);
    } else {
      CHECK_FALSE(seen_invalid);  // no valid sample after the source went quiet
      CHECK(sample.speed_mps() == 1.5);
    }
  }
  CHECK(seen_invalid);
}
