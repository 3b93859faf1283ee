// bench_extraction_service: the extraction service as its own process, fed emulator frames over
// DDS at a steady rate (the 1 ms latency goal: at 250 fps, frame received to strip profile published within 1 ms
// at the 99th percentile, no frame dropped).
//
// The frames are rendered before the run and cycled, so that the publisher only stamps and writes.
// Measured: frames lost (by sequence number), the service's own received -> published latency
// (flatsight/health), the end-to-end frame written -> profile received latency seen here, the
// achieved rate, whether frames travel through Fast DDS data sharing, and the memcpy of one frame
// in the same run as the reference of the ratios.
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "extraction_site.hpp"
#include "service_bench_support.hpp"
#include "flatsight/acquisition/frame_mapping.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/common/latency_stats.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/pipeline/emulated_run.hpp"
#include "flatsight/sim/emulator.hpp"
#include "flatsight/stripe/config.hpp"
#include "process.hpp"

namespace {

namespace fs = flatsight;
using fs::bench::counter;
using fs::bench::load_average;
using fs::bench::percentiles;
using fs::bench::read_text;
using fs::bench::shm_mappings;
using nlohmann::json;

struct Options {
  double seconds = 20.0;
  double warmup_s = 2.0;
  double rate_hz = 250.0;
  int distinct_frames = 500;
  int queue_depth = 8;
  std::string scenario = std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/scenarios/demo.yaml";
  std::string service = std::string(FLATSIGHT_BIN_DIR_DEFAULT) + "/flatsight-extraction";
  std::string profiles = std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/fastdds/one_host.xml";
  std::string service_profiles;
  int domain = -1;
  std::string out;
  std::string work_dir;
  int rt_priority = 0;
};

std::vector<std::uint64_t> first_of(const std::vector<std::uint64_t>& v, std::size_t n) {
  return {v.begin(), v.begin() + static_cast<std::ptrdiff_t>(std::min(v.size(), n))};
}

// Frames of the strip under the laser, spaced as the camera would take them at the bench rate.
std::vector<fs::idl::Frame> render_frames(const fs::sim::StripEmulator& emu, const Options& opt,
                                          std::string* error) {
  double t0 = 0.0;
  while (!emu.strip_present_at(t0) && t0 < 60.0) t0 += 0.05;
  t0 += 0.5;  // past the head, with the edge tracker locked on
  std::vector<fs::idl::Frame> frames(static_cast<std::size_t>(opt.distinct_frames));
  cv::Mat image;
  fs::sim::FrameTruth truth;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    emu.render_into(t0 + static_cast<double>(k) / opt.rate_hz, image, truth);
    if (!fs::acquisition::mat_to_frame(image, emu.scenario().camera.bit_depth, frames[k], error)) return {};
    frames[k].source("bench");
    frames[k].rate_hz(static_cast<float>(opt.rate_hz));
  }
  return frames;
}

// Median time of copying each pre-rendered frame once (each copy reads a frame not in cache, as
// the service does with a fresh camera frame).
double memcpy_frame_us(const std::vector<fs::idl::Frame>& frames) {
  std::vector<std::uint8_t> dst(frames.front().pixels().size());
  std::vector<double> us;
  for (const auto& f : frames) {
    const auto t0 = fs::common::monotonic_ns();
    std::memcpy(dst.data(), f.pixels().data(), f.pixels().size());
    us.push_back(static_cast<double>(fs::common::monotonic_ns() - t0) / 1000.0);
  }
  volatile std::uint8_t sink = dst[dst.size() / 2];
  (void)sink;
  return fs::common::percentile(us, 50);
}

// The shared-memory files the service process has mapped: Fast DDS data-sharing pools
// (fast_datasharing_*, one per data-sharing writer) and SHM transport segments (fastrtps_*).
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "bench_extraction_service: starts flatsight-extraction on a private DDS domain, "
      "publishes pre-rendered emulator frames on flatsight/frames at a steady rate and "
      "reports (JSON) frames lost, the service's received->published latency (from "
      "flatsight/health), the end-to-end latency, the achieved rate, whether frames go "
      "through data sharing, and the memcpy of one frame as reference."};
  Options opt;
  app.add_option("--seconds", opt.seconds, "length of the measured run (s)")
      ->check(CLI::Range(1.0, 3600.0))
      ->capture_default_str();
  app.add_option("--warmup", opt.warmup_s, "frames sent before the measured run (s)")
      ->check(CLI::Range(0.0, 60.0))
      ->capture_default_str();
  app.add_option("--rate", opt.rate_hz, "frames per second")
      ->check(CLI::Range(1.0, 2000.0))
      ->capture_default_str();
  app.add_option("--frames", opt.distinct_frames, "distinct frames rendered and cycled")
      ->check(CLI::Range(1, 5000))
      ->capture_default_str();
  app.add_option("--queue-depth", opt.queue_depth, "the service's queue_depth")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--scenario", opt.scenario, "emulator scenario")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--service", opt.service, "the flatsight-extraction binary")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--dds-profiles", opt.profiles, "Fast DDS XML profiles of both ends")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--service-dds-profiles", opt.service_profiles,
                 "the service's own profiles, when they differ from this end's (e.g. its DDS Security "
                 "identity, deploy/security/make-site; default: --dds-profiles)")
      ->check(CLI::ExistingFile);
  app.add_option("--domain", opt.domain, "DDS domain (default: 100 + pid % 100)");
  app.add_option("--out", opt.out, "write the JSON report here (default: stdout)");
  app.add_option("--rt-priority", opt.rt_priority,
                 "run the service (through chrt) and this publisher with SCHED_FIFO at this priority, "
                 "as a deployment would (systemd CPUSchedulingPolicy=fifo)->capture_default_str(); 0: normal "
                 "scheduling")
      ->check(CLI::Range(0, 99));
  app.add_option("--work-dir", opt.work_dir,
                 "where the service configuration goes (default: a new /tmp dir)");
  CLI11_PARSE(app, argc, argv);
  if (opt.domain < 0) opt.domain = fs::testing::test_domain();

  const auto load = fs::sim::load_scenario_file(opt.scenario);
  if (!load.ok()) {
    std::fprintf(stderr, "bench_extraction_service: %s\n", load.errors.front().c_str());
    return 2;
  }
  const fs::sim::StripEmulator emu(load.scenario, load.scenario.seed);
  if (opt.work_dir.empty()) opt.work_dir = fs::testing::temp_dir("flatsight-bench-extraction");
  std::filesystem::create_directories(opt.work_dir);
  std::string error;
  std::fprintf(stderr, "bench_extraction_service: configuring the service in %s\n", opt.work_dir.c_str());
  if (!fs::bench::write_extraction_site(emu, "bench_extraction_service --scenario " + opt.scenario, opt.queue_depth,
                                       opt.work_dir, &error)) {
    std::fprintf(stderr, "bench_extraction_service: %s\n", error.c_str());
    return 1;
  }
  std::fprintf(stderr, "bench_extraction_service: rendering %d frames\n", opt.distinct_frames);
  auto frames = render_frames(emu, opt, &error);
  if (frames.empty()) {
    std::fprintf(stderr, "bench_extraction_service: %s\n", error.c_str());
    return 1;
  }
  const double memcpy_before_us = memcpy_frame_us(frames);

  std::vector<std::string> service_argv{opt.service,
                                        "--config",
                                        opt.work_dir + "/extraction.yaml",
                                        "--domain",
                                        std::to_string(opt.domain),
                                        "--dds-profiles",
                                        opt.service_profiles.empty() ? opt.profiles : opt.service_profiles};
  if (opt.rt_priority > 0) {
    // The camera's steady rate: the publisher (and the DDS threads created after this) must not
    // wait for a core either.
    if (!fs::bench::set_fifo_priority(opt.rt_priority, "bench_extraction_service")) return 2;
    service_argv.insert(service_argv.begin(), {"/usr/bin/chrt", "-f", std::to_string(opt.rt_priority)});
  }
  fs::testing::Process service(service_argv);
  fs::dds::ParticipantOptions popt;
  popt.domain = opt.domain;
  popt.profiles_file = opt.profiles;
  popt.name = "bench_extraction_service";
  auto participant = fs::dds::Participant::create(popt, &error);
  if (!participant) {
    std::fprintf(stderr, "bench_extraction_service: %s\n", error.c_str());
    return 1;
  }
  const auto total = static_cast<std::uint64_t>(std::llround((opt.warmup_s + opt.seconds) * opt.rate_hz));
  const auto first_measured = static_cast<std::uint64_t>(std::llround(opt.warmup_s * opt.rate_hz));
  json report;
  {
    fs::dds::Writer<fs::dds::FrameTypeSupport> writer(*participant, fs::dds::kFramesTopic);
    fs::dds::Reader<fs::idl::StripProfilePubSubType> profiles(*participant, fs::dds::kStripProfilesTopic,
                                                              static_cast<std::size_t>(total) + 64);
    fs::dds::Reader<fs::idl::HealthPubSubType> health(*participant, fs::dds::kHealthTopic, 1024);
    if (!writer.wait_for_readers(1, std::chrono::seconds(60)) ||
        !profiles.wait_for_writers(1, std::chrono::seconds(60))) {
      std::fprintf(stderr, "bench_extraction_service: the service did not appear on domain %d: %s\n",
                   opt.domain, service.err().c_str());
      return 1;
    }
    // The service reports OK once its look-up table is built and its endpoints exist.
    bool ready = false;
    const auto ready_until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (!ready && std::chrono::steady_clock::now() < ready_until && service.running()) {
      auto h = health.pop_for(std::chrono::milliseconds(200));
      ready = h && h->sample.service().to_string() == "extraction" &&
              h->sample.state() == fs::idl::HealthState::OK;
    }
    if (!ready) {
      std::fprintf(stderr, "bench_extraction_service: the service is not OK: %s\n", service.err().c_str());
      return 1;
    }

    // Collected while the frames go out: the profiles (seq and end-to-end latency) and the
    // service's health reports.
    std::vector<std::int64_t> sent_ns(total, 0);
    std::vector<std::int64_t> e2e_ns(total, -1);
    std::vector<double> processing_us;
    std::vector<fs::idl::Health> reports;
    std::atomic<bool> collecting{true};
    std::uint64_t profiles_received = 0, duplicates = 0, unknown = 0;
    std::thread collector([&] {
      while (collecting.load()) {
        while (auto h = health.pop_for(std::chrono::milliseconds(0))) {
          if (h->sample.service().to_string() == "extraction") reports.push_back(h->sample);
        }
        auto p = profiles.pop_for(std::chrono::milliseconds(20));
        if (!p) continue;
        ++profiles_received;
        const auto seq = p->sample.frame_seq();
        if (seq >= total) {
          ++unknown;
          continue;
        }
        if (e2e_ns[seq] >= 0) ++duplicates;
        e2e_ns[seq] = p->received_ns - p->sample.stamp_ns();
        if (seq >= first_measured) processing_us.push_back(p->sample.processing_us());
      }
    });

    std::fprintf(stderr, "bench_extraction_service: %llu frames at %.0f fps (%.0f s warm-up)\n",
                 static_cast<unsigned long long>(total), opt.rate_hz, opt.warmup_s);
    const json load_start = load_average();
    const auto period = std::chrono::nanoseconds(std::llround(1e9 / opt.rate_hz));
    auto next = std::chrono::steady_clock::now() + std::chrono::milliseconds(50);
    std::int64_t measured_start_ns = 0;
    std::vector<double> late_us;  // wake-up latency of the publisher: the machine's jitter
    late_us.reserve(total);
    json shm_during;
    for (std::uint64_t seq = 0; seq < total; ++seq) {
      std::this_thread::sleep_until(next);
      const auto now = std::chrono::steady_clock::now();
      late_us.push_back(std::chrono::duration<double, std::micro>(now - next).count());
      auto& frame = frames[seq % frames.size()];
      frame.seq(seq);
      frame.stamp_ns(fs::common::monotonic_ns());
      sent_ns[seq] = frame.stamp_ns();
      if (seq == first_measured) measured_start_ns = frame.stamp_ns();
      writer.write(frame);
      if (seq == total / 2) shm_during = shm_mappings(service.pid());
      next += period;
    }
    const std::int64_t measured_end_ns = sent_ns[total - 1];
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // the last health report
    collecting.store(false);
    collector.join();
    const json load_end = load_average();
    const double memcpy_after_us = memcpy_frame_us(frames);

    // Frames of the measured run without a profile.
    std::vector<std::uint64_t> warmup_lost;
    for (std::uint64_t s = 0; s < first_measured; ++s) {
      if (e2e_ns[s] < 0) warmup_lost.push_back(s);
    }
    std::vector<double> e2e_us;
    std::vector<std::uint64_t> lost;
    for (std::uint64_t s = first_measured; s < total; ++s) {
      if (e2e_ns[s] < 0) {
        lost.push_back(s);
      } else {
        e2e_us.push_back(static_cast<double>(e2e_ns[s]) / 1000.0);
      }
    }
    // The service's statistics are over its last 1024 frames: a report counts when its window
    // lies wholly in the measured run.
    const double window_s = 1024.0 / opt.rate_hz;
    const fs::idl::Health* last = nullptr;
    const fs::idl::Health* at_start = nullptr;  // the last report before the measured run
    for (const auto& r : reports) {
      if (r.stamp_ns() <= measured_start_ns) at_start = &r;
    }
    double worst_p99 = 0.0, worst_max = 0.0;
    int full_windows = 0;
    for (const auto& r : reports) {
      if (r.state() != fs::idl::HealthState::OK) continue;
      const double since_start_s = static_cast<double>(r.stamp_ns() - measured_start_ns) * 1e-9;
      if (since_start_s < window_s || r.stamp_ns() > measured_end_ns + 1'000'000'000) continue;
      ++full_windows;
      worst_p99 = std::max(worst_p99, static_cast<double>(r.latency_p99_us()));
      worst_max = std::max(worst_max, static_cast<double>(counter(r, "latency_max_us")));
      last = &r;
    }
    const fs::idl::Health* final_report = reports.empty() ? nullptr : &reports.back();
    const auto measured = total - first_measured;
    const double span_s = static_cast<double>(measured_end_ns - measured_start_ns) * 1e-9;
    const double memcpy_us = std::min(memcpy_before_us, memcpy_after_us);

    json service_json = json::object();
    if (last != nullptr) {
      service_json = {{"latency_p50_us", last->latency_p50_us()},
                      {"latency_p99_us", last->latency_p99_us()},
                      {"latency_max_us", counter(*last, "latency_max_us")},
                      {"processing_p50_us", last->processing_p50_us()},
                      {"processing_p99_us", last->processing_p99_us()},
                      {"worst_window_latency_p99_us", worst_p99},
                      {"worst_window_latency_max_us", worst_max},
                      {"windows", full_windows},
                      {"window_frames", 1024}};
    }
    if (final_report != nullptr) {
      // The service's own drop counter over the measured run (to the report before it started).
      // Exact over the run (from the report before it started, so up to a second of warm-up).
      const auto published = counter(*final_report, "profiles_published") -
                             (at_start != nullptr ? counter(*at_start, "profiles_published") : 0);
      const auto over = counter(*final_report, "profiles_over_1ms") -
                        (at_start != nullptr ? counter(*at_start, "profiles_over_1ms") : 0);
      service_json["profiles_in_run"] = published;
      service_json["profiles_over_1ms_in_run"] = over;
      service_json["fraction_over_1ms"] =
          published > 0 ? static_cast<double>(over) / static_cast<double>(published) : 0.0;
      service_json["frames_dropped_in_run"] =
          counter(*final_report, "frames_dropped") -
          (at_start != nullptr ? counter(*at_start, "frames_dropped") : 0);
      for (std::size_t i = 0; i < final_report->counter_names().size(); ++i) {
        service_json["counters"][final_report->counter_names()[i].to_string()] =
            final_report->counter_values()[i];
      }
    }
    const json e2e = percentiles(e2e_us);
    const double service_p99 = last != nullptr ? worst_p99 : 0.0;
    bool data_sharing = false;
    for (const auto& m : shm_during) {
      data_sharing = data_sharing || m["file"].get<std::string>().rfind("fast_datasharing", 0) == 0;
    }
    report = {
        {"bench", "extraction_service"},
        {"scenario", emu.scenario().name},
        {"frame",
         {{"width", frames.front().width()},
          {"height", frames.front().height()},
          {"bits_per_pixel", frames.front().bits_per_pixel()},
          {"bytes", frames.front().pixels().size()}}},
        {"distinct_frames", frames.size()},
        {"rate_hz_requested", opt.rate_hz},
        {"seconds", opt.seconds},
        {"warmup_s", opt.warmup_s},
        {"queue_depth", opt.queue_depth},
        {"rt_priority", opt.rt_priority},
        {"domain", opt.domain},
        {"frames_sent", measured},
        {"profiles_received", measured - lost.size()},
        {"frames_lost", lost.size()},
        {"lost_seqs_first", first_of(lost, 20)},
        {"warmup_frames_lost", warmup_lost.size()},
        {"warmup_lost_seqs_first", first_of(warmup_lost, 20)},
        {"profiles_received_total", profiles_received},
        {"profiles_duplicated", duplicates},
        {"profiles_unknown_seq", unknown},
        {"achieved_rate_hz", span_s > 0 ? static_cast<double>(measured - 1) / span_s : 0.0},
        {"publisher_wakeup_late_us", percentiles(late_us)},
        {"service", service_json},
        {"service_processing_us", percentiles(processing_us)},
        {"end_to_end_us", e2e},
        {"memcpy_frame_us", {{"before", memcpy_before_us}, {"after", memcpy_after_us}, {"used", memcpy_us}}},
        {"ratios_to_memcpy",
         {{"service_latency_p99", service_p99 / memcpy_us},
          {"service_processing_p50",
           processing_us.empty() ? 0.0 : fs::common::percentile(processing_us, 50) / memcpy_us},
          {"end_to_end_p50", e2e.value("p50", 0.0) / memcpy_us},
          {"end_to_end_p99", e2e.value("p99", 0.0) / memcpy_us}}},
        {"data_sharing", {{"frames_via_data_sharing", data_sharing}, {"service_shm_mappings", shm_during}}},
        {"load_average_start", load_start},
        {"load_average_end", load_end},
        {"goal",
         {{"service_latency_p99_us_max", 1000},
          {"met", service_json.value("fraction_over_1ms", 1.0) <= 0.01 && lost.empty()}}}};
  }
  participant.reset();
  service.signal(SIGTERM);
  const int status = service.wait(20);
  report["service_exit_status"] = status;
  if (status != 0)
    std::fprintf(stderr, "bench_extraction_service: service log:\n%s\n", service.err().c_str());

  const std::string text = report.dump(2) + "\n";
  if (opt.out.empty()) {
    std::fputs(text.c_str(), stdout);
  } else {
    std::ofstream(opt.out) << text;
    std::fprintf(stderr, "bench_extraction_service: wrote %s\n", opt.out.c_str());
  }
  return status == 0 ? 0 : 1;
}
