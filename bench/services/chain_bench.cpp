// bench_chain: the whole chain on one host at rising frame rates, or for a long soak.
//
// This process is the acquisition: emulator frames rendered before the run are published on
// flatsight/frames at a steady rate (absolute deadlines, seq rising by one) and the strip speed on
// flatsight/speed at 50 Hz, as flatsight-acquisition does. The real flatsight-extraction and
// flatsight-integration run as their own processes on a private DDS domain. Measured, for each
// rate (or each minute of a soak): frames without a strip profile, the services' drop counters,
// the extraction's received -> published latency (exact count over 1 ms, and the p99 of its
// health windows), frame -> strip profile and frame -> flatness profile end to end, the CPU and
// resident memory (RSS, PSS) of every process, and whether frames travel through data sharing.
// With --record DIR a real flatsight-recorder records flatsight/frames and flatsight/speed into
// DIR over the whole run (started and stopped on flatsight/recorder/command); its frames written,
// dropped and stored RAW or zlib come from its status, and the file is checked with `flatsight
// recording check`.
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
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
using fs::bench::cpu_seconds;
using fs::bench::Memory;
using fs::bench::memory_of;
using fs::bench::load_average;
using fs::bench::percentiles;
using fs::bench::read_text;
using fs::bench::shm_mappings;
using nlohmann::json;

constexpr const char* kName = "bench_chain";

struct Options {
  std::vector<double> rates{250, 500, 750, 1000, 1250, 1500};
  double seconds = 10.0;
  double warmup_s = 2.0;
  double memory_warmup_s = 120.0;
  bool minute_table = false;
  int distinct_frames = 500;
  double render_rate_hz = 250.0;
  double strip_s = 30.0;
  int gap_frames = 20;
  double speed_mps = 2.5;
  int queue_depth = 8;
  int rt_priority = 0;
  int integration_rt_priority = -1;
  std::string scenario = std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/scenarios/demo.yaml";
  std::string bin_dir = FLATSIGHT_BIN_DIR_DEFAULT;
  std::string profiles = std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/fastdds/one_host.xml";
  std::string integration_config =
      std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/config/integration.yaml";
  int domain = -1;
  std::string out;
  std::string work_dir;
  std::string record_dir;
  int recorder_workers = 2;
  int recorder_nice = -1;         // compression.nice; -1: the recorder's default
  int recorder_backlog = -1;      // compression.backlog; -1: the recorder's default
  int recorder_rt_priority = -1;  // receive.rt_priority; -1: the recorder's default
};

// ---- the measuring threads ----

// The measuring threads (collector, sampler) are no part of a deployment: they run at normal
// priority even under --rt-priority, so that they never delay the chain.
void normal_scheduling() {
  sched_param param{};
  param.sched_priority = 0;
  sched_setscheduler(0, SCHED_OTHER, &param);
}

// The name of a Fast DDS return code, for the JSON (what loan_sample answered).
const char* return_code_name(const eprosima::fastrtps::types::ReturnCode_t& rc) {
  using RC = eprosima::fastrtps::types::ReturnCode_t;
  if (rc == RC::RETCODE_OK) return "OK";
  if (rc == RC::RETCODE_ILLEGAL_OPERATION) return "RETCODE_ILLEGAL_OPERATION";
  if (rc == RC::RETCODE_NOT_ENABLED) return "RETCODE_NOT_ENABLED";
  if (rc == RC::RETCODE_OUT_OF_RESOURCES) return "RETCODE_OUT_OF_RESOURCES";
  return "other";
}

// ---- the site set-up and the frames ----

struct Frames {
  std::vector<fs::idl::Frame> strip;  // the strip under the laser, render_rate_hz apart
  std::vector<fs::idl::Frame> empty;  // the roll path alone (between strips)
};

bool render(const fs::sim::StripEmulator& emu, const Options& opt, Frames& out, std::string* error) {
  double head = 0.0;
  while (!emu.strip_present_at(head) && head < 60.0) head += 0.05;
  if (head <= 0.0 || head >= 60.0) {
    *error = opt.scenario + ": expected the strip's head to arrive within 60 s, after t = 0";
    return false;
  }
  cv::Mat image;
  fs::sim::FrameTruth truth;
  auto make = [&](double t, fs::idl::Frame& f) {
    emu.render_into(t, image, truth);
    if (!fs::acquisition::mat_to_frame(image, emu.scenario().camera.bit_depth, f, error)) return false;
    f.source("bench");
    f.rate_hz(opt.render_rate_hz);
    return true;
  };
  const double t0 = head + 0.5;  // past the head, with the edge tracker locked on
  out.strip.resize(static_cast<std::size_t>(opt.distinct_frames));
  for (std::size_t k = 0; k < out.strip.size(); ++k) {
    if (!make(t0 + static_cast<double>(k) / opt.render_rate_hz, out.strip[k])) return false;
  }
  out.empty.resize(4);
  for (std::size_t k = 0; k < out.empty.size(); ++k) {
    const double t = head * static_cast<double>(k) / 8.0;  // before the head
    if (!make(t, out.empty[k])) return false;
  }
  return true;
}

// Frame n of a strip cycle (from the start of a step): strip frames for strip_s, played forwards
// and backwards (so that the surface never jumps), then gap_frames without the strip (a tail, and
// the next strip's head).
fs::idl::Frame& frame_at(Frames& frames, const Options& opt, double rate_hz, std::uint64_t n) {
  const auto strip_n = static_cast<std::uint64_t>(std::max(1.0, std::round(opt.strip_s * rate_hz)));
  const std::uint64_t cycle = strip_n + static_cast<std::uint64_t>(opt.gap_frames);
  const std::uint64_t k = n % cycle;
  if (k >= strip_n) return frames.empty[(k - strip_n) % frames.empty.size()];
  const std::uint64_t m = frames.strip.size();
  if (m == 1) return frames.strip[0];
  const std::uint64_t period = 2 * m - 2;
  const std::uint64_t p = k % period;
  return frames.strip[p < m ? p : period - p];
}

// ---- what comes back ----

struct Report {
  std::string service;
  std::int64_t stamp_ns = 0;
  fs::idl::Health health;
};

struct Collected {
  std::mutex mutex;
  std::vector<std::int64_t> sent_ns;       // by seq, filled by the publisher before the write
  std::vector<std::int64_t> strip_e2e_ns;  // by seq, -1 when no strip profile came
  std::vector<std::pair<std::int64_t, double>> flatness;  // (end_stamp_ns, frame -> profile us)
  std::vector<std::uint32_t> flatness_flags;
  std::vector<Report> reports;
  std::uint64_t strip_profiles = 0, duplicates = 0, unknown = 0, flatness_profiles = 0;
};

// The last report of `service` stamped at or before t (nullptr if none).
const Report* report_before(const std::vector<Report>& reports, const std::string& service, std::int64_t t) {
  const Report* found = nullptr;
  for (const auto& r : reports) {
    if (r.service == service && r.stamp_ns <= t) found = &r;
  }
  return found;
}
// The first report of `service` stamped at or after t (nullptr if none).
const Report* report_after(const std::vector<Report>& reports, const std::string& service, std::int64_t t) {
  for (const auto& r : reports) {
    if (r.service == service && r.stamp_ns >= t) return &r;
  }
  return nullptr;
}

std::uint64_t diff(const Report* a, const Report* b, const std::string& name) {
  if (b == nullptr) return 0;
  const auto vb = counter(b->health, name);
  const auto va = a != nullptr ? counter(a->health, name) : 0;
  return vb >= va ? vb - va : 0;
}

// CPU and memory of the processes, sampled by a thread of its own.
struct Sample {
  std::int64_t t_ns = 0;
  std::vector<double> cpu_s;  // per process, in `names` order
  std::vector<Memory> memory;
  double load_1min = 0;  // /proc/loadavg
};

struct Sampler {
  std::vector<std::string> names;
  std::vector<int> pids;
  mutable std::mutex mutex;
  std::vector<Sample> samples;
  std::atomic<bool> stop{false};
  std::chrono::milliseconds period{1000};
  std::thread thread;

  Sample take() const {
    Sample s;
    s.t_ns = fs::common::monotonic_ns();
    s.load_1min = load_average()[0].get<double>();
    for (int pid : pids) {
      s.cpu_s.push_back(cpu_seconds(pid));
      s.memory.push_back(memory_of(pid));
    }
    return s;
  }
  void start() {
    thread = std::thread([this] {
      normal_scheduling();
      auto next = std::chrono::steady_clock::now();
      while (!stop.load()) {
        Sample s = take();
        {
          std::lock_guard lock(mutex);
          samples.push_back(std::move(s));
        }
        next += period;
        std::this_thread::sleep_until(next);
      }
    });
  }
  void finish() {
    stop.store(true);
    if (thread.joinable()) thread.join();
  }
  // The sample nearest to t (the caller holds `mutex`).
  const Sample* at(std::int64_t t) const {
    const Sample* best = nullptr;
    for (const auto& s : samples) {
      if (best == nullptr || std::llabs(s.t_ns - t) < std::llabs(best->t_ns - t)) best = &s;
    }
    return best;
  }
  // CPU of each process over [t0, t1], in cores (1.0 = one core busy).
  json cpu(std::int64_t t0, std::int64_t t1) const {
    std::lock_guard lock(mutex);
    const Sample* a = at(t0);
    const Sample* b = at(t1);
    json out = json::object();
    if (a == nullptr || b == nullptr || b->t_ns <= a->t_ns) return out;
    const double dt = static_cast<double>(b->t_ns - a->t_ns) * 1e-9;
    for (std::size_t i = 0; i < names.size(); ++i) {
      out[names[i]] = (b->cpu_s[i] - a->cpu_s[i]) / dt;
    }
    return out;
  }
  json memory(std::int64_t t) const {
    std::lock_guard lock(mutex);
    const Sample* s = at(t);
    json out = json::object();
    if (s == nullptr) return out;
    for (std::size_t i = 0; i < names.size(); ++i) {
      out[names[i]] = {{"rss_kb", s->memory[i].rss_kb}, {"pss_kb", s->memory[i].pss_kb}};
    }
    out["load_1min"] = s->load_1min;
    return out;
  }
};

// One timed stretch at a rate: warm-up, then the measured frames.
struct Step {
  double rate_hz = 0;
  std::uint64_t first_seq = 0;     // first frame of the warm-up
  std::uint64_t measured_seq = 0;  // first measured frame
  std::uint64_t end_seq = 0;       // one past the last measured frame
  std::int64_t measured_start_ns = 0;
  std::int64_t measured_end_ns = 0;
  std::int64_t first_ns = 0;  // the warm-up's first frame written
  std::int64_t quiet_ns = 0;  // the pause after the step begins
  std::vector<double> late_us;
};

// What a span of measured frames [seq0, seq1) and time [t0, t1] gave. The services' counters are
// read from the last report before `from_ns` and, when `settled` (a rate's run, followed by a
// pause without frames that starts before `to_ns`), from their first report after `to_ns`: exact
// over the whole step, its warm-up included. Otherwise (a minute of a soak) from the last report
// before `to_ns`, so that consecutive minutes count every frame once.
json evaluate(const Collected& c, const Sampler& sampler, std::uint64_t seq0, std::uint64_t seq1,
              std::int64_t t0, std::int64_t t1, double rate_hz, bool settled, std::int64_t from_ns,
              std::int64_t to_ns) {
  std::vector<double> e2e_us;
  std::vector<std::uint64_t> lost;
  for (std::uint64_t s = seq0; s < seq1; ++s) {
    if (c.strip_e2e_ns[s] < 0) {
      lost.push_back(s);
    } else {
      e2e_us.push_back(static_cast<double>(c.strip_e2e_ns[s]) / 1000.0);
    }
  }
  std::vector<double> flat_us;
  std::uint64_t gap_flagged = 0;
  std::map<std::string, std::uint64_t> flag_counts;  // flatness profiles with each quality bit
  for (std::size_t i = 0; i < c.flatness.size(); ++i) {
    if (c.flatness[i].first < t0 || c.flatness[i].first > t1) continue;
    flat_us.push_back(c.flatness[i].second);
    if ((c.flatness_flags[i] & fs::idl::QUALITY_FRAME_GAP) != 0) ++gap_flagged;
    for (unsigned bit = 0; bit < 32; ++bit) {
      if ((c.flatness_flags[i] & (1u << bit)) != 0) ++flag_counts["bit_" + std::to_string(1u << bit)];
    }
  }
  const Report* ex0 = report_before(c.reports, "extraction", from_ns);
  const Report* in0 = report_before(c.reports, "integration", from_ns);
  const Report* ex1 = settled ? report_after(c.reports, "extraction", to_ns)
                              : report_before(c.reports, "extraction", to_ns);
  const Report* in1 = settled ? report_after(c.reports, "integration", to_ns)
                              : report_before(c.reports, "integration", to_ns);
  // The extraction's health windows (its last 1024 frames) that lie inside the span: their p99
  // values. The p99 over the whole span is at most the largest of them.
  const double window_ns = 1024.0 / rate_hz * 1e9;
  std::vector<double> window_p99, window_proc_p99, integ_p99;
  std::int64_t next_disjoint = 0;
  std::vector<double> disjoint_p99;
  for (const auto& r : c.reports) {
    if (r.health.state() != fs::idl::HealthState::OK) continue;
    if (r.stamp_ns < t0 + static_cast<std::int64_t>(window_ns) || r.stamp_ns > t1 + 1'000'000'000) continue;
    if (r.service == "extraction") {
      window_p99.push_back(r.health.latency_p99_us());
      window_proc_p99.push_back(r.health.processing_p99_us());
      if (r.stamp_ns >= next_disjoint) {
        disjoint_p99.push_back(r.health.latency_p99_us());
        next_disjoint = r.stamp_ns + static_cast<std::int64_t>(window_ns);
      }
    } else if (r.service == "integration") {
      integ_p99.push_back(r.health.processing_p99_us());
    }
  }
  const auto published = diff(ex0, ex1, "profiles_published");
  const auto over = diff(ex0, ex1, "profiles_over_1ms");
  const double fraction_over = published > 0 ? static_cast<double>(over) / static_cast<double>(published) : 0.0;
  const double max_or_0 = window_p99.empty() ? 0.0 : *std::max_element(window_p99.begin(), window_p99.end());
  json out = {
      {"frames_sent", seq1 - seq0},
      {"frames_lost", lost.size()},
      {"lost_seqs_first", std::vector<std::uint64_t>(lost.begin(), lost.begin() + static_cast<std::ptrdiff_t>(
                                                                                   std::min<std::size_t>(lost.size(), 20)))},
      {"extraction",
       {{"frames_received", diff(ex0, ex1, "frames_received")},
        {"frames_dropped", diff(ex0, ex1, "frames_dropped")},
        {"frames_dropped_queue", diff(ex0, ex1, "frames_dropped_queue")},
        {"frames_lost_dds", diff(ex0, ex1, "frames_lost_dds")},
        {"profiles_published", published},
        {"profiles_over_1ms", over},
        {"fraction_over_1ms", fraction_over},
        {"latency_p99_us_windows_max", max_or_0},
        {"latency_p99_us_windows_median",
         window_p99.empty() ? 0.0 : fs::common::percentile(window_p99, 50)},
        {"processing_p99_us_windows_max",
         window_proc_p99.empty() ? 0.0 : *std::max_element(window_proc_p99.begin(), window_proc_p99.end())},
        {"windows", window_p99.size()},
        {"disjoint_windows", disjoint_p99.size()}}},
      {"integration",
       {{"strip_profiles_received", diff(in0, in1, "strip_profiles_received")},
        {"strip_profiles_dropped", diff(in0, in1, "strip_profiles_dropped")},
        {"profiles_published", diff(in0, in1, "profiles_published")},
        {"profiles_flagged", diff(in0, in1, "profiles_flagged")},
        {"frames_rejected", diff(in0, in1, "frames_rejected")},
        {"strips", diff(in0, in1, "strips")},
        {"processing_p99_us_windows_max",
         integ_p99.empty() ? 0.0 : *std::max_element(integ_p99.begin(), integ_p99.end())}}},
      {"flatness_profiles", flat_us.size()},
      {"flatness_profiles_frame_gap", gap_flagged},
      {"flatness_profiles_by_quality_flag", flag_counts},
      {"frame_to_strip_profile_us", percentiles(e2e_us)},
      {"frame_to_flatness_profile_us", percentiles(flat_us)},
      {"cpu_cores", sampler.cpu(t0, t1)},
  };
  // The extraction's drops are in `lost` (no profile for the frame); its counter over the step
  // (warm-up included) is reported beside.
  std::uint64_t dropped = out["integration"]["strip_profiles_dropped"].get<std::uint64_t>();
  if (settled) {
    // Every profile the extraction published over the step reached the integration (exact: both
    // counted from one pause to the next).
    const auto received = out["integration"]["strip_profiles_received"].get<std::uint64_t>();
    const std::uint64_t missed = published > received ? published - received : 0;
    out["integration"]["strip_profiles_missed"] = missed;
    dropped += missed;
  }
  out["goal_met"] = lost.empty() && dropped == 0 && fraction_over <= 0.01;
  return out;
}

void print_step_line(const json& s) {
  const auto& cpu = s["cpu_cores"];
  auto c = [&](const char* n) { return cpu.contains(n) ? cpu[n].get<double>() : 0.0; };
  std::fprintf(stderr,
               "%s: %6.0f fps: sent %llu lost %llu dropped %llu/%llu/%llu, over 1 ms %.3f %%, window p99 max %.0f us, "
               "e2e p99 %.0f us, cpu ext %.2f int %.2f bench %.2f -> %s\n",
               kName, s["rate_hz"].get<double>(), s["frames_sent"].get<unsigned long long>(),
               s["frames_lost"].get<unsigned long long>(),
               s["extraction"]["frames_dropped"].get<unsigned long long>(),
               s["integration"]["strip_profiles_dropped"].get<unsigned long long>(),
               s["integration"].value("strip_profiles_missed", 0ULL),
               100.0 * s["extraction"]["fraction_over_1ms"].get<double>(),
               s["extraction"]["latency_p99_us_windows_max"].get<double>(),
               s["frame_to_strip_profile_us"].value("p99", 0.0), c("extraction"), c("integration"), c("bench"),
               s["goal_met"].get<bool>() ? "met" : "NOT met");
}

std::vector<double> parse_rates(const std::string& text) {
  std::vector<double> rates;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    std::size_t used = 0;
    double r = 0;
    try {
      r = std::stod(item, &used);
    } catch (...) {
      used = 0;
    }
    if (used != item.size() || !(r >= 1.0 && r <= 5000.0)) {
      throw CLI::ValidationError("--rates", "'" + item + "' is not a rate in [1, 5000] frames/s");
    }
    rates.push_back(r);
  }
  if (rates.empty()) throw CLI::ValidationError("--rates", "expected at least one rate");
  return rates;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "bench_chain: the chain on one host. Publishes pre-rendered emulator frames (and the speed) as the "
      "acquisition would, into the real flatsight-extraction and flatsight-integration started on a private "
      "DDS domain, at each of --rates for --seconds after --warmup, and reports (JSON) per rate: frames "
      "without a strip profile, the services' drops, the extraction's received->published latency (exact "
      "fraction over 1 ms; p99 of its health windows), end to end to the strip and flatness profiles, the CPU "
      "of every process; the highest rate with none lost and the p99 within 1 ms. With --minute-table (a "
      "soak: one rate, e.g. --rates 250 --seconds 1800) the same per minute, with the resident memory (RSS, "
      "PSS) of each service and its growth after --memory-warmup."};
  Options opt;
  std::string rates_text = "250,500,750,1000,1250,1500";
  app.add_option("--rates", rates_text, "frame rates, comma-separated, run in this order (frames/s)")
      ->capture_default_str();
  app.add_option("--rate", rates_text, "one frame rate (the same as --rates R)");
  app.add_option("--seconds,--duration", opt.seconds, "measured seconds at each rate")
      ->check(CLI::Range(1.0, 7200.0))
      ->capture_default_str();
  app.add_option("--warmup", opt.warmup_s, "seconds at each rate before it is measured")
      ->check(CLI::Range(0.0, 120.0))
      ->capture_default_str();
  app.add_flag("--minute-table", opt.minute_table,
               "also evaluate every minute of the measured run, and sample RSS/PSS each minute (soak)");
  app.add_option("--memory-warmup", opt.memory_warmup_s,
                 "with --minute-table: memory growth is measured from this many s into the measured run")
      ->check(CLI::Range(0.0, 3600.0))
      ->capture_default_str();
  app.add_option("--frames", opt.distinct_frames, "distinct strip frames rendered (1.3 MB each at 1280x1024)")
      ->check(CLI::Range(2, 5000))
      ->capture_default_str();
  app.add_option("--render-rate", opt.render_rate_hz, "the frames are rendered this many per second of strip")
      ->check(CLI::Range(1.0, 5000.0))
      ->capture_default_str();
  app.add_option("--strip-seconds", opt.strip_s, "each strip lasts this long, then --gap-frames without one")
      ->check(CLI::Range(0.1, 3600.0))
      ->capture_default_str();
  app.add_option("--gap-frames", opt.gap_frames,
                 "frames without a strip between strips (at least the integration's tail_frames, 10)")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  app.add_option("--speed", opt.speed_mps, "strip speed published on flatsight/speed at 50 Hz (m/s)")
      ->check(CLI::Range(0.01, 50.0))
      ->capture_default_str();
  app.add_option("--queue-depth", opt.queue_depth, "the extraction's queue_depth")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--rt-priority", opt.rt_priority,
                 "SCHED_FIFO for this publisher and the extraction at this priority (through chrt), as the "
                 "systemd units do (CPUSchedulingPriority=20); 0: normal scheduling")
      ->check(CLI::Range(0, 99))
      ->capture_default_str();
  app.add_option("--integration-rt-priority", opt.integration_rt_priority,
                 "SCHED_FIFO priority of the integration (default with --rt-priority: half of it, the units' 10)")
      ->check(CLI::Range(1, 99));
  app.add_option("--scenario", opt.scenario, "emulator scenario")->check(CLI::ExistingFile)->capture_default_str();
  app.add_option("--bin-dir", opt.bin_dir, "where flatsight-extraction and flatsight-integration are")
      ->check(CLI::ExistingDirectory)
      ->capture_default_str();
  app.add_option("--dds-profiles", opt.profiles, "Fast DDS XML profiles of every process")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--integration-config", opt.integration_config, "the integration's configuration")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--domain", opt.domain, "DDS domain (default: 100 + pid % 100)");
  app.add_option("--out", opt.out, "write the JSON report here (default: stdout)");
  app.add_option("--work-dir", opt.work_dir, "configurations and the integration's strips (default: a new /tmp dir)");
  app.add_option("--record", opt.record_dir,
                 "also start flatsight-recorder (normal scheduling, as its unit) recording flatsight/frames and "
                 "flatsight/speed into this directory over the whole run; report its frames written, dropped, "
                 "stored RAW and zlib, its CPU, and `flatsight recording check` of the file");
  app.add_option("--recorder-workers", opt.recorder_workers, "with --record: the recorder's compression.workers")
      ->check(CLI::Range(1, 16))
      ->capture_default_str();
  app.add_option("--recorder-nice", opt.recorder_nice,
                 "with --record: the recorder's compression.nice (default: the recorder's own, 10)")
      ->check(CLI::Range(0, 19));
  app.add_option("--recorder-backlog", opt.recorder_backlog,
                 "with --record: the recorder's compression.backlog, frames waiting for compression before one is "
                 "stored RAW (default: the recorder's own, 8)")
      ->check(CLI::Range(1, 256));
  app.add_option("--recorder-rt-priority", opt.recorder_rt_priority,
                 "with --record: the recorder's receive.rt_priority (default: the recorder's own, 1; 0: normal)")
      ->check(CLI::Range(0, 99));
  try {
    app.parse(argc, argv);
    opt.rates = parse_rates(rates_text);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (opt.minute_table && opt.rates.size() != 1) {
    std::fprintf(stderr, "%s: --minute-table takes one rate (--rate R), not %zu\n", kName, opt.rates.size());
    return 2;
  }
  if (opt.domain < 0) opt.domain = fs::testing::test_domain();
  if (opt.rt_priority > 0 && opt.integration_rt_priority < 0) opt.integration_rt_priority = std::max(1, opt.rt_priority / 2);

  const auto load = fs::sim::load_scenario_file(opt.scenario);
  if (!load.ok()) {
    std::fprintf(stderr, "%s: %s\n", kName, load.errors.front().c_str());
    return 2;
  }
  const fs::sim::StripEmulator emu(load.scenario, load.scenario.seed);
  if (opt.work_dir.empty()) opt.work_dir = fs::testing::temp_dir("flatsight-bench-chain");
  std::filesystem::create_directories(opt.work_dir + "/strips");
  std::string error;
  std::fprintf(stderr, "%s: configuring the services in %s\n", kName, opt.work_dir.c_str());
  if (!fs::bench::write_extraction_site(emu, std::string(kName) + " --scenario " + opt.scenario, opt.queue_depth,
                                       opt.work_dir, &error)) {
    std::fprintf(stderr, "%s: %s\n", kName, error.c_str());
    return 1;
  }
  std::fprintf(stderr, "%s: rendering %d frames\n", kName, opt.distinct_frames);
  Frames frames;
  if (!render(emu, opt, frames, &error)) {
    std::fprintf(stderr, "%s: %s\n", kName, error.c_str());
    return 1;
  }

  const std::string domain = std::to_string(opt.domain);
  std::vector<std::string> ext_argv{opt.bin_dir + "/flatsight-extraction", "--config", opt.work_dir + "/extraction.yaml",
                                    "--domain", domain, "--dds-profiles", opt.profiles};
  std::vector<std::string> int_argv{opt.bin_dir + "/flatsight-integration",
                                    "--config", opt.integration_config,
                                    "--calibration", opt.work_dir + "/calibration.yaml",
                                    "--out", opt.work_dir + "/strips",
                                    "--quiet", "--domain", domain, "--dds-profiles", opt.profiles};
  if (opt.rt_priority > 0) {
    if (!fs::bench::set_fifo_priority(opt.rt_priority, kName)) return 2;
    ext_argv.insert(ext_argv.begin(), {"/usr/bin/chrt", "-f", std::to_string(opt.rt_priority)});
    int_argv.insert(int_argv.begin(), {"/usr/bin/chrt", "-f", std::to_string(opt.integration_rt_priority)});
  }
  for (const auto& a : {ext_argv, int_argv}) {
    if (!std::filesystem::exists(a[opt.rt_priority > 0 ? 3 : 0])) {
      std::fprintf(stderr, "%s: %s not found (build it, or --bin-dir)\n", kName, a[opt.rt_priority > 0 ? 3 : 0].c_str());
      return 2;
    }
  }
  fs::testing::Process integration(int_argv);
  fs::testing::Process extraction(ext_argv);
  // --record: the recorder at normal scheduling, as its unit (CPUSchedulingPolicy=other), also when
  // this process (its parent) runs SCHED_FIFO.
  std::unique_ptr<fs::testing::Process> recorder;
  if (!opt.record_dir.empty()) {
    std::filesystem::create_directories(opt.record_dir);
    opt.record_dir = std::filesystem::canonical(opt.record_dir).string();
    const std::string config = opt.work_dir + "/recorder.yaml";
    {
      std::ofstream yaml(config);
      yaml << "recordings_dir: " << opt.record_dir << "\nmin_free_mb: 0\ncompression:\n  workers: "
           << opt.recorder_workers << "\n";
      if (opt.recorder_nice >= 0) yaml << "  nice: " << opt.recorder_nice << "\n";
      if (opt.recorder_backlog >= 0) yaml << "  backlog: " << opt.recorder_backlog << "\n";
      if (opt.recorder_rt_priority >= 0) yaml << "receive:\n  rt_priority: " << opt.recorder_rt_priority << "\n";
    }
    std::vector<std::string> rec_argv{opt.bin_dir + "/flatsight-recorder", "--config", config};
    for (const auto& exe : {rec_argv[0], opt.bin_dir + "/flatsight"}) {
      if (!std::filesystem::exists(exe)) {
        std::fprintf(stderr, "%s: --record: %s not found (build it, or --bin-dir)\n", kName, exe.c_str());
        return 2;
      }
    }
    if (opt.rt_priority > 0) rec_argv.insert(rec_argv.begin(), {"/usr/bin/chrt", "-o", "0"});
    recorder = std::make_unique<fs::testing::Process>(
        rec_argv, std::map<std::string, std::string>{{"FLATSIGHT_DOMAIN", domain}, {"FLATSIGHT_DDS_PROFILES", opt.profiles}});
  }

  // The schedule: each rate's warm-up and measured frames, then 0.5 s of frames without a strip at
  // 50 fps (the last strip ends) and 2 s without frames (the services' reports catch up).
  constexpr double kInterludeRate = 50.0;
  constexpr double kInterludeS = 0.5;
  constexpr auto kPause = std::chrono::milliseconds(2000);
  // Before the first rate, 2 s at 50 fps (a short strip and its tail) and the pause: every page of
  // the data-sharing pools and the services' buffers is touched once.
  constexpr std::uint64_t kPrimeFrames = 100;
  std::vector<Step> steps;
  std::uint64_t total = kPrimeFrames;
  for (double r : opt.rates) {
    Step s;
    s.rate_hz = r;
    s.first_seq = total;
    s.measured_seq = total + static_cast<std::uint64_t>(std::llround(opt.warmup_s * r));
    s.end_seq = s.measured_seq + static_cast<std::uint64_t>(std::llround(opt.seconds * r));
    total = s.end_seq + static_cast<std::uint64_t>(std::llround(kInterludeRate * kInterludeS));
    steps.push_back(s);
  }

  fs::dds::ParticipantOptions popt;
  popt.domain = opt.domain;
  popt.profiles_file = opt.profiles;
  popt.name = kName;
  auto participant = fs::dds::Participant::create(popt, &error);
  if (!participant) {
    std::fprintf(stderr, "%s: %s\n", kName, error.c_str());
    return 1;
  }
  json report;
  Sampler sampler;
  sampler.names = {"extraction", "integration", "bench"};
  sampler.pids = {extraction.pid(), integration.pid(), static_cast<int>(getpid())};
  if (recorder) {
    sampler.names.push_back("recorder");
    sampler.pids.push_back(recorder->pid());
  }
  {
    fs::dds::Writer<fs::dds::FrameTypeSupport> writer(*participant, fs::dds::kFramesTopic);
    fs::dds::Writer<fs::idl::SpeedSamplePubSubType> speed_writer(*participant, fs::dds::kSpeedTopic);
    fs::dds::Reader<fs::idl::StripProfilePubSubType> strip_reader(*participant, fs::dds::kStripProfilesTopic, 65536);
    fs::dds::Reader<fs::idl::FlatnessProfilePubSubType> flatness_reader(*participant,
                                                                         fs::dds::kFlatnessProfilesTopic, 4096);
    fs::dds::Reader<fs::idl::HealthPubSubType> health_reader(*participant, fs::dds::kHealthTopic, 1024);
    fs::dds::Writer<fs::idl::RecorderCommandPubSubType> command_out(*participant, fs::dds::kRecorderCommandTopic);
    fs::dds::Reader<fs::idl::RecorderStatusPubSubType> status_in(*participant, fs::dds::kRecorderStatusTopic, 256);
    // A command to the recorder, and its answer (the status naming its id).
    std::uint64_t command_id = static_cast<std::uint64_t>(getpid()) << 32;
    auto command = [&](fs::idl::RecorderAction action) -> std::optional<fs::idl::RecorderStatus> {
      fs::idl::RecorderCommand cmd;
      cmd.command_id(++command_id);
      cmd.action(action);
      cmd.name(action == fs::idl::RecorderAction::START_RECORDING ? "bench_chain" : "");
      cmd.origin(kName);
      command_out.write(cmd);
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
      while (std::chrono::steady_clock::now() < until) {
        auto st = status_in.pop_for(std::chrono::milliseconds(50));
        if (st && st->sample.command_id() == cmd.command_id()) return st->sample;
      }
      std::fprintf(stderr, "%s: the recorder did not answer command %llu:\n%s\n", kName,
                   static_cast<unsigned long long>(cmd.command_id()), recorder->err().c_str());
      return std::nullopt;
    };
    // Zero copy needs a loan from the writer's pool; Fast DDS lends only for plain types.
    void* loaned = nullptr;
    const auto loan_rc = writer.get()->loan_sample(loaned);
    if (loan_rc == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) writer.get()->discard_loan(loaned);

    const std::size_t frame_readers = recorder ? 2 : 1;  // the extraction (and the recorder)
    if (recorder && !command_out.wait_for_readers(1, std::chrono::seconds(60))) {
      std::fprintf(stderr, "%s: the recorder did not appear on domain %d:\n%s\n", kName, opt.domain,
                   recorder->err().c_str());
      return 1;
    }
    if (!writer.wait_for_readers(frame_readers, std::chrono::seconds(60)) ||
        !speed_writer.wait_for_readers(frame_readers, std::chrono::seconds(60)) ||
        !strip_reader.wait_for_writers(1, std::chrono::seconds(60)) ||
        !flatness_reader.wait_for_writers(1, std::chrono::seconds(60))) {
      std::fprintf(stderr, "%s: the services did not appear on domain %d:\n%s\n%s\n", kName, opt.domain,
                   extraction.err().c_str(), integration.err().c_str());
      return 1;
    }
    // Both report OK once their endpoints exist (the extraction after building its look-up table).
    bool ext_ok = false, int_ok = false;
    const auto ready_until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (!(ext_ok && int_ok) && std::chrono::steady_clock::now() < ready_until && extraction.running() &&
           integration.running()) {
      auto h = health_reader.pop_for(std::chrono::milliseconds(200));
      if (!h || h->sample.state() != fs::idl::HealthState::OK) continue;
      ext_ok = ext_ok || h->sample.service().to_string() == "extraction";
      int_ok = int_ok || h->sample.service().to_string() == "integration";
    }
    if (!(ext_ok && int_ok)) {
      std::fprintf(stderr, "%s: the services are not OK:\n%s\n%s\n", kName, extraction.err().c_str(),
                   integration.err().c_str());
      return 1;
    }

    Collected c;
    c.sent_ns.assign(total, 0);
    c.strip_e2e_ns.assign(total, -1);
    std::atomic<bool> collecting{true};
    std::thread collector([&] {
      normal_scheduling();
      auto progress_at = std::chrono::steady_clock::now() + std::chrono::seconds(60);
      while (collecting.load()) {
        if (std::chrono::steady_clock::now() >= progress_at) {
          progress_at += std::chrono::seconds(60);
          std::lock_guard lock(c.mutex);
          std::fprintf(stderr, "%s: %llu strip profiles, %llu flatness profiles so far (load %.2f)\n", kName,
                       static_cast<unsigned long long>(c.strip_profiles),
                       static_cast<unsigned long long>(c.flatness_profiles), load_average()[0].get<double>());
        }
        while (auto h = health_reader.pop_for(std::chrono::milliseconds(0))) {
          std::lock_guard lock(c.mutex);
          c.reports.push_back({h->sample.service().to_string(), h->sample.stamp_ns(), h->sample});
        }
        while (auto f = flatness_reader.pop_for(std::chrono::milliseconds(0))) {
          std::lock_guard lock(c.mutex);
          ++c.flatness_profiles;
          c.flatness.emplace_back(f->sample.end_stamp_ns(),
                                  static_cast<double>(f->received_ns - f->sample.end_stamp_ns()) / 1000.0);
          c.flatness_flags.push_back(f->sample.quality_flags());
        }
        auto p = strip_reader.pop_for(std::chrono::milliseconds(20));
        if (!p) continue;
        std::lock_guard lock(c.mutex);
        ++c.strip_profiles;
        const auto seq = p->sample.frame_seq();
        if (seq >= total) {
          ++c.unknown;
          continue;
        }
        if (c.strip_e2e_ns[seq] >= 0) ++c.duplicates;
        c.strip_e2e_ns[seq] = p->received_ns - p->sample.stamp_ns();
      }
    });
    // The speed, as the acquisition's speed source at its 50 Hz.
    std::atomic<bool> speeding{true};
    std::thread speed_thread([&] {
      fs::idl::SpeedSample s;
      s.source("bench");
      s.valid(true);
      s.speed_mps(opt.speed_mps);
      auto next = std::chrono::steady_clock::now();
      for (std::uint64_t n = 0; speeding.load(); ++n) {
        s.seq(n);
        s.stamp_ns(fs::common::monotonic_ns());
        speed_writer.write(s);
        next += std::chrono::milliseconds(20);
        std::this_thread::sleep_until(next);
      }
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // speed before the first frame

    // The recording covers every frame of the run, the priming ones included.
    std::optional<fs::idl::RecorderStatus> rec_started;
    if (recorder) {
      rec_started = command(fs::idl::RecorderAction::START_RECORDING);
      if (!rec_started) return 1;
      if (rec_started->state() != fs::idl::RecorderState::RECORDING) {
        std::fprintf(stderr, "%s: the recorder refused to start: %s %s\n", kName, rec_started->message().c_str(),
                     rec_started->last_error().c_str());
        return 1;
      }
    }
    if (opt.minute_table) sampler.period = std::chrono::milliseconds(10000);
    sampler.start();
    const double recorder_cpu_start = recorder ? cpu_seconds(recorder->pid()) : 0.0;
    const std::int64_t recording_start_ns = fs::common::monotonic_ns();
    const json load_start = load_average();
    json shm_during, shm_integration;
    auto next = std::chrono::steady_clock::now() + std::chrono::milliseconds(50);
    std::uint64_t seq = 0;
    for (; seq < kPrimeFrames; ++seq) {
      std::this_thread::sleep_until(next);
      auto& frame = seq < kPrimeFrames * 3 / 4 ? frames.strip[seq % frames.strip.size()]
                                                : frames.empty[seq % frames.empty.size()];
      frame.seq(seq);
      frame.stamp_ns(fs::common::monotonic_ns());
      c.sent_ns[seq] = frame.stamp_ns();
      writer.write(frame);
      next += std::chrono::milliseconds(20);
    }
    std::this_thread::sleep_for(kPause);
    next = std::chrono::steady_clock::now();
    for (auto& step : steps) {
      std::fprintf(stderr, "%s: %.0f fps, %.0f s warm-up and %.0f s measured\n", kName, step.rate_hz, opt.warmup_s,
                   opt.seconds);
      step.late_us.reserve(step.end_seq - step.measured_seq);
      const auto period = std::chrono::nanoseconds(std::llround(1e9 / step.rate_hz));
      for (; seq < step.end_seq; ++seq) {
        std::this_thread::sleep_until(next);
        const auto now = std::chrono::steady_clock::now();
        if (seq >= step.measured_seq) {
          step.late_us.push_back(std::chrono::duration<double, std::micro>(now - next).count());
        }
        auto& frame = frame_at(frames, opt, step.rate_hz, seq - step.first_seq);
        frame.seq(seq);
        frame.stamp_ns(fs::common::monotonic_ns());
        c.sent_ns[seq] = frame.stamp_ns();
        if (seq == step.measured_seq) step.measured_start_ns = frame.stamp_ns();
        if (seq == step.first_seq) step.first_ns = frame.stamp_ns();
        writer.write(frame);
        if (seq == (step.measured_seq + step.end_seq) / 2 && shm_during.is_null()) {
          shm_during = shm_mappings(extraction.pid());
          shm_integration = shm_mappings(integration.pid());
        }
        next += period;
      }
      step.measured_end_ns = c.sent_ns[step.end_seq - 1];
      // Between rates: the strip ends, the reports catch up.
      const auto slow = std::chrono::nanoseconds(std::llround(1e9 / kInterludeRate));
      const std::uint64_t interlude_end = step.end_seq + static_cast<std::uint64_t>(std::llround(kInterludeRate * kInterludeS));
      for (; seq < interlude_end; ++seq) {
        next += slow;
        std::this_thread::sleep_until(next);
        auto& frame = frames.empty[seq % frames.empty.size()];
        frame.seq(seq);
        frame.stamp_ns(fs::common::monotonic_ns());
        c.sent_ns[seq] = frame.stamp_ns();
        writer.write(frame);
      }
      step.quiet_ns = fs::common::monotonic_ns();
      std::this_thread::sleep_for(kPause);
      next = std::chrono::steady_clock::now();
      {
        std::lock_guard lock(c.mutex);
        json s = evaluate(c, sampler, step.measured_seq, step.end_seq, step.measured_start_ns, step.measured_end_ns,
                          step.rate_hz, true, step.first_ns, step.quiet_ns + 300'000'000);
        s["rate_hz"] = step.rate_hz;
        print_step_line(s);
      }
    }
    const json load_end = load_average();
    json recording = nullptr;
    if (recorder) {
      const double span_s = static_cast<double>(fs::common::monotonic_ns() - recording_start_ns) * 1e-9;
      const double cpu_s = cpu_seconds(recorder->pid()) - recorder_cpu_start;
      const auto stopped = command(fs::idl::RecorderAction::STOP_RECORDING);
      if (!stopped) return 1;
      // The drops of the recorder's DDS readers are folded into its count on its next loop turn:
      // asked again a second later.
      std::this_thread::sleep_for(std::chrono::seconds(1));
      const auto queried = command(fs::idl::RecorderAction::QUERY);
      if (!queried) return 1;
      const std::string file = stopped->file().to_string();
      fs::testing::Process check({opt.bin_dir + "/flatsight", "recording", "check", file});
      const int check_status = check.wait(120);
      const std::uint64_t written = stopped->frames();  // of the file
      const std::uint64_t dropped = queried->dropped() - rec_started->dropped();
      const std::uint64_t raw = stopped->frames_raw() - rec_started->frames_raw();
      const std::uint64_t zlib = stopped->frames_zlib() - rec_started->frames_zlib();
      recording = {
          {"dir", opt.record_dir},
          {"file", file},
          {"workers", opt.recorder_workers},
          {"frames_sent", total},
          {"frames_written", written},
          {"frames_dropped", dropped},
          {"frames_missing", total > written + dropped ? total - written - dropped : 0},
          {"frames_zlib", zlib},
          {"frames_raw", raw},
          {"raw_share", zlib + raw > 0 ? static_cast<double>(raw) / static_cast<double>(zlib + raw) : 0.0},
          {"compression_ratio", stopped->compression_ratio()},
          {"file_bytes", stopped->bytes()},
          {"last_error", stopped->last_error().to_string()},
          {"recorder_cpu_cores", span_s > 0 ? cpu_s / span_s : 0.0},
          {"check_exit_status", check_status},
          {"check_output", check.out() + check.err()},
          {"recorder_config", {{"nice", opt.recorder_nice}, {"backlog", opt.recorder_backlog},
                               {"rt_priority", opt.recorder_rt_priority}}},
          {"goal", {{"frames_dropped_max", 0}, {"met", dropped == 0 && written == total && check_status == 0}}},
      };
      {
        // Where the recorder lost frames and why frames went RAW: its health counters over the
        // recording, from its last report before the start to its last one (about 1 s after the stop).
        std::lock_guard lock(c.mutex);
        const Report* before = report_before(c.reports, "recorder", recording_start_ns);
        const Report* last = report_before(c.reports, "recorder", std::numeric_limits<std::int64_t>::max());
        json counters;
        for (const char* name : {"dropped_dds_lost", "frames_seq_missing", "dropped_queue", "dropped_serialise",
                                 "frames_raw_behind", "frames_raw_taken", "buffers_allocated"}) {
          counters[name] = diff(before, last, name);
        }
        counters["handover_max_us"] = last != nullptr ? counter(last->health, "handover_max_us") : 0;
        counters["queue_high_water"] = last != nullptr ? counter(last->health, "queue_high_water") : 0;
        recording["health"] = counters;
      }
      std::fprintf(stderr, "%s: recorder: %llu of %llu frames written, %llu dropped, %llu raw, check exit %d\n", kName,
                   static_cast<unsigned long long>(written), static_cast<unsigned long long>(total),
                   static_cast<unsigned long long>(dropped), static_cast<unsigned long long>(raw), check_status);
    }
    sampler.finish();
    speeding.store(false);
    speed_thread.join();
    collecting.store(false);
    collector.join();

    json steps_json = json::array();
    double highest_met = 0.0;
    bool all_below_met = true;
    for (const auto& step : steps) {
      json s = evaluate(c, sampler, step.measured_seq, step.end_seq, step.measured_start_ns, step.measured_end_ns,
                        step.rate_hz, true, step.first_ns, step.quiet_ns + 300'000'000);
      const double span_s = static_cast<double>(step.measured_end_ns - step.measured_start_ns) * 1e-9;
      s["rate_hz"] = step.rate_hz;
      std::uint64_t warm_lost = 0;
      for (std::uint64_t q = step.first_seq; q < step.measured_seq; ++q) warm_lost += c.strip_e2e_ns[q] < 0 ? 1 : 0;
      s["warmup_frames_lost"] = warm_lost;
      s["achieved_rate_hz"] = span_s > 0 ? static_cast<double>(step.end_seq - step.measured_seq - 1) / span_s : 0.0;
      s["publisher_wakeup_late_us"] = percentiles(step.late_us);
      s["memory_at_end"] = sampler.memory(step.measured_end_ns);
      if (s["goal_met"].get<bool>() && all_below_met) highest_met = std::max(highest_met, step.rate_hz);
      if (!s["goal_met"].get<bool>()) all_below_met = false;
      steps_json.push_back(s);
    }

    json minutes = json::array();
    json memory_growth = json::object();
    if (opt.minute_table) {
      const Step& step = steps.front();
      const auto per_minute = static_cast<std::uint64_t>(std::llround(60.0 * step.rate_hz));
      for (std::uint64_t s0 = step.measured_seq, k = 1; s0 < step.end_seq; s0 += per_minute, ++k) {
        const std::uint64_t s1 = std::min(step.end_seq, s0 + per_minute);
        json m = evaluate(c, sampler, s0, s1, c.sent_ns[s0], c.sent_ns[s1 - 1], step.rate_hz, false, c.sent_ns[s0],
                          c.sent_ns[s1 - 1]);
        m["minute"] = k;
        m["memory_at_end"] = sampler.memory(c.sent_ns[s1 - 1]);
        minutes.push_back(m);
      }
      // Growth from the first sample past the memory warm-up to the last one of the run.
      const std::int64_t from_ns = step.measured_start_ns + static_cast<std::int64_t>(opt.memory_warmup_s * 1e9);
      const Sample* first = nullptr;
      const Sample* last = nullptr;
      double peak_rss[2] = {0, 0};
      for (const auto& smp : sampler.samples) {
        if (smp.t_ns < from_ns || smp.t_ns > step.measured_end_ns + 2'000'000'000) continue;
        if (first == nullptr) first = &smp;
        last = &smp;
        for (int i = 0; i < 2; ++i) peak_rss[i] = std::max(peak_rss[i], smp.memory[static_cast<std::size_t>(i)].rss_kb);
      }
      if (first != nullptr && last != nullptr) {
        for (std::size_t i = 0; i < 2; ++i) {
          const auto& a = first->memory[i];
          const auto& b = last->memory[i];
          memory_growth[sampler.names[i]] = {
              {"from_s", static_cast<double>(first->t_ns - step.measured_start_ns) * 1e-9},
              {"to_s", static_cast<double>(last->t_ns - step.measured_start_ns) * 1e-9},
              {"rss_kb_from", a.rss_kb},
              {"rss_kb_to", b.rss_kb},
              {"rss_kb_peak", peak_rss[i]},
              {"pss_kb_from", a.pss_kb},
              {"pss_kb_to", b.pss_kb},
              {"rss_growth_pct", a.rss_kb > 0 ? 100.0 * (b.rss_kb - a.rss_kb) / a.rss_kb : 0.0},
              {"pss_growth_pct", a.pss_kb > 0 ? 100.0 * (b.pss_kb - a.pss_kb) / a.pss_kb : 0.0},
              {"met", a.rss_kb > 0 && b.rss_kb < a.rss_kb * 1.02 && b.pss_kb < a.pss_kb * 1.02}};
        }
      }
    }

    bool data_sharing = false;
    for (const auto& m : shm_during) {
      data_sharing = data_sharing || m["file"].get<std::string>().rfind("fast_datasharing", 0) == 0;
    }
    json memory_samples = json::array();
    for (const auto& smp : sampler.samples) {
      json row = {{"t_s", static_cast<double>(smp.t_ns - steps.front().measured_start_ns) * 1e-9},
                  {"load_1min", smp.load_1min}};
      for (std::size_t i = 0; i < sampler.names.size(); ++i) {
        row[sampler.names[i]] = {{"rss_kb", smp.memory[i].rss_kb}, {"pss_kb", smp.memory[i].pss_kb},
                                 {"cpu_s", smp.cpu_s[i]}};
      }
      memory_samples.push_back(row);
    }
    report = {
        {"bench", "chain"},
        {"scenario", emu.scenario().name},
        {"frame",
         {{"width", frames.strip.front().width()},
          {"height", frames.strip.front().height()},
          {"bits_per_pixel", frames.strip.front().bits_per_pixel()},
          {"bytes", frames.strip.front().pixels().size()}}},
        {"distinct_frames", frames.strip.size()},
        {"render_rate_hz", opt.render_rate_hz},
        {"strip_seconds", opt.strip_s},
        {"gap_frames", opt.gap_frames},
        {"speed_mps", opt.speed_mps},
        {"seconds", opt.seconds},
        {"warmup_s", opt.warmup_s},
        {"queue_depth", opt.queue_depth},
        {"rt_priority", opt.rt_priority},
        {"integration_rt_priority", opt.rt_priority > 0 ? opt.integration_rt_priority : 0},
        {"domain", opt.domain},
        {"cores", std::thread::hardware_concurrency()},
        {"steps", steps_json},
        {"highest_rate_met", highest_met},
        {"goal", {{"rate_hz_min", 1000}, {"extraction_latency_p99_us_max", 1000}, {"met", highest_met >= 1000.0}}},
        {"profiles_received", {{"strip", c.strip_profiles}, {"duplicated", c.duplicates}, {"unknown_seq", c.unknown},
                               {"flatness", c.flatness_profiles}}},
        {"data_sharing",
         {{"frames_via_data_sharing", data_sharing},
          {"extraction_shm_mappings", shm_during},
          {"integration_shm_mappings", shm_integration},
          {"frame_writer_loan_sample", return_code_name(loan_rc)}}},
        {"load_average_start", load_start},
        {"load_average_end", load_end},
    };
    if (recorder) report["recording"] = recording;
    if (opt.minute_table) {
      report["minutes"] = minutes;
      report["memory_warmup_s"] = opt.memory_warmup_s;
      report["memory_growth"] = memory_growth;
      report["samples"] = memory_samples;
    }
  }
  participant.reset();
  extraction.signal(SIGTERM);
  integration.signal(SIGTERM);
  const int ext_status = extraction.wait(20);
  const int int_status = integration.wait(20);
  report["exit_status"] = {{"extraction", ext_status}, {"integration", int_status}};
  int rec_status = 0;
  if (recorder) {
    recorder->signal(SIGTERM);
    rec_status = recorder->wait(60);
    report["exit_status"]["recorder"] = rec_status;
    if (rec_status != 0) std::fprintf(stderr, "%s: recorder log:\n%s\n", kName, recorder->err().c_str());
  }
  if (ext_status != 0) std::fprintf(stderr, "%s: extraction log:\n%s\n", kName, extraction.err().c_str());
  if (int_status != 0) std::fprintf(stderr, "%s: integration log:\n%s\n", kName, integration.err().c_str());

  const std::string text = report.dump(2) + "\n";
  if (opt.out.empty()) {
    std::fputs(text.c_str(), stdout);
  } else {
    std::ofstream(opt.out) << text;
    std::fprintf(stderr, "%s: wrote %s\n", kName, opt.out.c_str());
  }
  return ext_status == 0 && int_status == 0 && rec_status == 0 ? 0 : 1;
}
