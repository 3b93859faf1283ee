// Faults of a live chain on one host, each in the middle of one long emulated strip: every
// service killed with SIGKILL and started again 2 s later (as systemd's Restart=on-failure,
// RestartSec=2 does), the speed source lost for 3 s, the camera unplugged for 3 s. For each: the
// time from the restart (or the source's return) to the first usable flatness profile, the frames
// and strip lost as the integration counts them, the quality flags of the profiles around the
// fault, and whether a profile spanning the fault was published without a flag. The figures are
// printed as one JSON line per fault ("fault {...}"), docs/deployment.md "Faults" quotes them.
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <fastdds/dds/domain/DomainParticipantListener.hpp>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "../chain_setup.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/flatness/integration.hpp"
#include "process.hpp"

namespace fs = flatsight;
using fs::testing::Process;

namespace {

constexpr std::uint32_t kLossFlags = fs::idl::QUALITY_FRAME_GAP | fs::idl::QUALITY_SPEED_MISSING |
                                     fs::idl::QUALITY_INTERVAL_INVALID | fs::idl::QUALITY_HEAD_MISSED;

std::int64_t now_ns() { return fs::common::monotonic_ns(); }

// The goal: usable flatness profiles again within 2 s of a restart or of the source's return. On
// this 2-core machine shared with other work, a service's start alone (process, configuration,
// DDS participant and matching) takes from 0.5 s when it is quiet to 4 s at a load of 10, so the
// tests assert a bound that only a chain that does not recover by itself (or a stuck service)
// exceeds, and print the figures with the load beside them (docs/deployment.md "Faults").
constexpr double kGoalS = 2.0;
constexpr double kBoundS = 10.0;

double load_average() {
  double load = -1.0;
  std::ifstream("/proc/loadavg") >> load;
  return load;
}

struct Seen {
  std::int64_t received_ns = 0;
  std::string strip;
  std::uint32_t interval = 0;
  double start_m = 0.0, end_m = 0.0;
  std::int64_t start_stamp_ns = 0, end_stamp_ns = 0;
  std::uint32_t flags = 0;
  float coverage = 0.0f;
  bool usable() const { return (flags & fs::idl::QUALITY_INTERVAL_INVALID) == 0; }
};

/// The long strip: the demo's installation, 1.5 m/s (30 frames/s at 20 frames per metre), a
/// 30 I-unit centre buckle, `length_m` long after a 1.5 m head gap.
std::string long_strip_scenario(const std::string& dir, double length_m) {
  const std::string path = dir + "/long_strip.yaml";
  std::ofstream(path) << "name: long_strip\n"
                      << "description: \"a strip long enough for the faults of one test\"\n"
                      << "seed: 1\ncamera: {frames: 100000, frame_rate_hz: 30}\n"
                      << "strip: {length_m: " << length_m << ", head_gap_m: 1.5}\n"
                      << "speed: {initial_mps: 1.5, max_mps: 1.5, hold_s: 100000}\n"
                      << "defects:\n  - {type: centre_buckle, iunits: 30, wavelength_mm: 1000, extent: 0.5}\n";
  return path;
}

/// The deployed one-host profile, or FLATSIGHT_FAULTS_DDS_PROFILES (to compare another one).
std::string dds_profiles() {
  const char* other = std::getenv("FLATSIGHT_FAULTS_DDS_PROFILES");
  return other != nullptr && *other != '\0' ? other : fs::testing::source_dir() + "/deploy/fastdds/one_host.xml";
}

/// When the test's participant discovered each service's participant (PDP) and the first
/// writer of it (EDP), by the participant names the services give (flatsight-<service>).
class DiscoveryLog : public eprosima::fastdds::dds::DomainParticipantListener {
 public:
  void on_participant_discovery(eprosima::fastdds::dds::DomainParticipant*,
                                eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    if (info.status != eprosima::fastrtps::rtps::ParticipantDiscoveryInfo::DISCOVERED_PARTICIPANT) return;
    std::lock_guard lock(mutex_);
    std::string name = info.info.m_participantName.to_string();
    if (name.rfind("flatsight-", 0) == 0) name = name.substr(10);
    names_[info.info.m_guid.guidPrefix] = name;
    participant_ns_[name] = now_ns();
  }
  void on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant*,
                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    if (info.status != eprosima::fastrtps::rtps::WriterDiscoveryInfo::DISCOVERED_WRITER) return;
    std::lock_guard lock(mutex_);
    const auto it = names_.find(info.info.guid().guidPrefix);
    if (it != names_.end()) writer_ns_.emplace(it->second, now_ns());
  }
  /// The latest discovery of `name`'s participant, and the first writer after `since_ns` (0: none).
  std::pair<std::int64_t, std::int64_t> of(const std::string& name, std::int64_t since_ns) const {
    std::lock_guard lock(mutex_);
    const auto p = participant_ns_.find(name);
    std::int64_t w = 0;
    const auto range = writer_ns_.equal_range(name);
    for (auto it = range.first; it != range.second; ++it) {
      if (it->second >= since_ns && (w == 0 || it->second < w)) w = it->second;
    }
    return {p == participant_ns_.end() ? 0 : p->second, w};
  }

 private:
  mutable std::mutex mutex_;
  std::map<eprosima::fastrtps::rtps::GuidPrefix_t, std::string> names_;
  std::map<std::string, std::int64_t> participant_ns_;
  std::multimap<std::string, std::int64_t> writer_ns_;
};

/// The scheduling the service's systemd unit gives it (deploy/systemd/flatsight-<name>.service:
/// CPUSchedulingPolicy=fifo and CPUSchedulingPriority), as the argv prefix that applies it
/// (chrt -f <priority>), or empty: the unit runs it at normal scheduling, or
/// FLATSIGHT_FAULTS_SCHED=other asks for normal scheduling, or this process may not use SCHED_FIFO.
std::vector<std::string> unit_scheduling(const std::string& name) {
  const char* asked = std::getenv("FLATSIGHT_FAULTS_SCHED");
  if (asked != nullptr && std::string(asked) == "other") return {};
  static const bool allowed = [] {
    Process probe({"/usr/bin/chrt", "-f", "1", "/bin/true"});
    const bool ok = probe.wait(10) == 0;
    if (!ok) std::fprintf(stderr, "system_faults: SCHED_FIFO not allowed here: the services run at normal scheduling\n");
    return ok;
  }();
  if (!allowed) return {};
  std::ifstream unit(fs::testing::source_dir() + "/deploy/systemd/flatsight-" + name + ".service");
  std::string line, policy, priority;
  while (std::getline(unit, line)) {
    if (line.rfind("CPUSchedulingPolicy=", 0) == 0) policy = line.substr(20);
    if (line.rfind("CPUSchedulingPriority=", 0) == 0) priority = line.substr(22);
  }
  if (policy != "fifo" || priority.empty()) return {};
  return {"/usr/bin/chrt", "-f", priority};
}

/// The chain's processes, the test's DDS readers, what they received.
class Chain {
 public:
  explicit Chain(const std::string& prefix) : files_(fs::testing::prepare_chain(prefix)) {
    env_ = {{"FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain())},
            {"FLATSIGHT_DDS_PROFILES", dds_profiles()}};
    setenv("FLATSIGHT_DOMAIN", env_.at("FLATSIGHT_DOMAIN").c_str(), 1);
    setenv("FLATSIGHT_DDS_PROFILES", env_.at("FLATSIGHT_DDS_PROFILES").c_str(), 1);
    std::string error;
    participant_ = fs::dds::Participant::create({}, &error);
    REQUIRE(participant_);
    // Discovery callbacks only: with the data statuses in its mask the participant's listener
    // would take the readers' data (on_data_on_readers) from them.
    participant_->get()->set_listener(&discovery_, eprosima::fastdds::dds::StatusMask::none());
    profiles_ = std::make_unique<fs::dds::Reader<fs::idl::FlatnessProfilePubSubType>>(
        *participant_, fs::dds::kFlatnessProfilesTopic, 1024);
    health_ = std::make_unique<fs::dds::Reader<fs::idl::HealthPubSubType>>(*participant_, fs::dds::kHealthTopic, 1024);
    strip_profiles_ = std::make_unique<fs::dds::Reader<fs::idl::StripProfilePubSubType>>(
        *participant_, fs::dds::kStripProfilesTopic, 64);
  }
  ~Chain() {
    for (auto& [name, p] : processes_) {
      if (p && p->running()) {
        p->signal(SIGTERM);
        p->wait(10);
      }
    }
  }

  const fs::testing::ChainFiles& files() const { return files_; }
  const std::string& dir() const { return files_.dir; }

  /// Writes the acquisition's configuration: the long strip, the emulator's clock kept across
  /// restarts, `camera` and `speed` sections replacing the emulator's when given.
  void acquisition_config(double length_m, const std::string& camera = "", const std::string& speed = "") {
    std::ofstream(files_.acquisition_config)
        << "emulator:\n  scenario: " << long_strip_scenario(files_.dir, length_m) << "\n  seed: 2\n"
        << "  clock_file: " << files_.dir << "/emulator.clock\n"
        << (camera.empty() ? "camera:\n  source: emulator\n  frames_per_m: 20\n  max_rate_hz: 100\n" : camera)
        << (speed.empty() ? "speed:\n  source: emulator\n" : speed) << "health:\n  period_ms: 200\n";
  }

  void define(const std::string& name, std::vector<std::string> argv) { argv_[name] = std::move(argv); }
  void start(const std::string& name, const std::vector<std::string>& extra = {}) {
    // As the units run them: under a load the services' SCHED_FIFO is what keeps a restarting
    // process from delaying the others (docs/deployment.md, Faults).
    auto argv = unit_scheduling(name);
    argv.insert(argv.end(), argv_.at(name).begin(), argv_.at(name).end());
    argv.insert(argv.end(), extra.begin(), extra.end());
    processes_[name] = std::make_unique<Process>(argv, env_);
    // The line each service prints once its configuration is read and its DDS entities exist.
    ready_[name] = {name == "acquisition" ? "flatsight-acquisition: domain " : ": running on domain", 0};
  }
  const DiscoveryLog& discovery() const { return discovery_; }
  /// When the latest start of `name` printed its ready line (0: not yet).
  std::int64_t ready_ns(const std::string& name) const { return ready_.at(name).ns; }
  /// The frame source's longest pause among the frames the extraction turned into strip profiles
  /// with stamps in [from_ns, to_ns]: the longest time between two consecutively numbered frames
  /// beyond the median spacing (one frame period). Returns the pause (s) and its start (0: none).
  std::pair<double, std::int64_t> longest_pause(std::int64_t from_ns, std::int64_t to_ns) const {
    std::vector<std::int64_t> spacing;
    for (std::size_t i = 1; i < frames_.size(); ++i) {
      if (frames_[i].seq == frames_[i - 1].seq + 1) spacing.push_back(frames_[i].stamp_ns - frames_[i - 1].stamp_ns);
    }
    if (spacing.empty()) return {0.0, 0};
    std::nth_element(spacing.begin(), spacing.begin() + static_cast<std::ptrdiff_t>(spacing.size() / 2), spacing.end());
    const std::int64_t median = spacing[spacing.size() / 2];
    std::int64_t longest = 0, at = 0;
    for (std::size_t i = 1; i < frames_.size(); ++i) {
      const auto& a = frames_[i - 1];
      const auto& b = frames_[i];
      if (b.seq != a.seq + 1 || a.stamp_ns < from_ns || b.stamp_ns > to_ns) continue;
      const std::int64_t gap = b.stamp_ns - a.stamp_ns - median;  // beyond one period
      if (gap > longest) {
        longest = gap;
        at = a.stamp_ns;
      }
    }
    return {1e-9 * static_cast<double>(longest), at};
  }
  /// Pauses of the frame source (as longest_pause) longer than `s` over the whole run.
  int pauses_over(double s) const {
    int n = 0;
    for (std::size_t i = 1; i < frames_.size(); ++i) {
      const auto& a = frames_[i - 1];
      const auto& b = frames_[i];
      if (b.seq == a.seq + 1 && 1e-9 * static_cast<double>(b.stamp_ns - a.stamp_ns) > s) ++n;
    }
    return n;
  }
  Process& process(const std::string& name) { return *processes_.at(name); }
  void kill(const std::string& name) {
    Process& p = process(name);
    p.signal(SIGKILL);
    CHECK(p.wait(10) == 128 + SIGKILL);
    logs_ += "---- " + name + " (killed) stderr:\n" + p.err().substr(0, 3000) + "\n";
  }
  /// The stderr of every process started, the killed ones' included.
  std::string logs() {
    std::string all = logs_;
    for (auto& [name, p] : processes_) all += "---- " + name + " stderr:\n" + p->err().substr(0, 3000) + "\n";
    return all;
  }

  /// Reads what arrived for `ms`.
  void pump(int ms) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
    do {
      if (auto p = profiles_->pop_for(std::chrono::milliseconds(10))) take(p->sample);
      while (auto p = profiles_->pop_for(std::chrono::milliseconds(0))) take(p->sample);
      read_health();
      while (auto sp = strip_profiles_->pop_for(std::chrono::milliseconds(0))) {
        strip_profile_ns_.push_back(now_ns());
        frames_.push_back({sp->sample.frame_seq(), sp->sample.stamp_ns()});
      }
      for (auto& [name, w] : ready_) {
        if (w.ns == 0 && processes_.at(name)->err().find(w.marker) != std::string::npos) w.ns = now_ns();
      }
    } while (std::chrono::steady_clock::now() < until);
  }
  /// Pumps until `done` or `timeout_s`; true if done.
  bool pump_until(double timeout_s, const std::function<bool()>& done) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(timeout_s * 1000));
    while (!done()) {
      if (std::chrono::steady_clock::now() >= until) return false;
      pump(20);
    }
    return true;
  }
  std::int64_t counter(const std::string& key) const {
    const auto it = counters_.find(key);
    return it == counters_.end() ? -1 : it->second;
  }
  const std::vector<Seen>& seen() const { return seen_; }
  /// Usable profiles received after `t_ns`.
  int usable_since(std::int64_t t_ns) const {
    int n = 0;
    for (const auto& s : seen_) n += s.received_ns >= t_ns && s.usable() ? 1 : 0;
    return n;
  }
  /// The first usable profile received after `t_ns`, or nullptr.
  const Seen* first_usable_since(std::int64_t t_ns) const {
    for (const auto& s : seen_)
      if (s.received_ns >= t_ns && s.usable()) return &s;
    return nullptr;
  }
  const std::map<std::string, std::string>& env() const { return env_; }
  /// The pid of the latest health report of `service` (0: none yet).
  std::uint32_t health_pid(const std::string& service) const {
    const auto it = pids_.find(service);
    return it == pids_.end() ? 0 : it->second;
  }
  /// When a health report of a new pid of `service` first came (0: never).
  std::int64_t first_report_ns(const std::string& service, std::uint32_t pid) const {
    const auto it = first_report_.find(service + "/" + std::to_string(pid));
    return it == first_report_.end() ? 0 : it->second;
  }
  /// The first strip profile received at or after `t_ns` (0: none).
  std::int64_t first_strip_profile_since(std::int64_t t_ns) const {
    for (const auto t : strip_profile_ns_)
      if (t >= t_ns) return t;
    return 0;
  }

 private:
  void read_health() {
    while (auto h = health_->pop_for(std::chrono::milliseconds(0))) {
      const std::string service = h->sample.service().to_string();
      pids_[service] = h->sample.pid();
      first_report_.emplace(service + "/" + std::to_string(h->sample.pid()), now_ns());
      for (std::size_t i = 0; i < h->sample.counter_names().size(); ++i) {
        counters_[service + "/" + h->sample.counter_names()[i].to_string()] =
            static_cast<std::int64_t>(h->sample.counter_values()[i]);
      }
    }
  }

  void take(const fs::idl::FlatnessProfile& p) {
    Seen s;
    s.received_ns = now_ns();
    s.strip = p.strip_id().to_string();
    s.interval = p.interval();
    s.start_m = p.start_m();
    s.end_m = p.end_m();
    s.start_stamp_ns = p.start_stamp_ns();
    s.end_stamp_ns = p.end_stamp_ns();
    s.flags = p.quality_flags();
    s.coverage = p.coverage();
    seen_.push_back(s);
  }

  fs::testing::ChainFiles files_;
  std::map<std::string, std::string> env_;
  DiscoveryLog discovery_;  // outlives the participant
  std::unique_ptr<fs::dds::Participant> participant_;
  std::unique_ptr<fs::dds::Reader<fs::idl::FlatnessProfilePubSubType>> profiles_;
  std::unique_ptr<fs::dds::Reader<fs::idl::HealthPubSubType>> health_;
  std::map<std::string, std::int64_t> counters_;
  std::map<std::string, std::uint32_t> pids_;
  std::map<std::string, std::int64_t> first_report_;
  std::unique_ptr<fs::dds::Reader<fs::idl::StripProfilePubSubType>> strip_profiles_;
  std::vector<std::int64_t> strip_profile_ns_;
  struct FrameSeen {
    std::uint64_t seq;
    std::int64_t stamp_ns;
  };
  std::vector<FrameSeen> frames_;  // frame numbers and stamps of the strip profiles received
  struct Ready {
    std::string marker;
    std::int64_t ns;
  };
  std::map<std::string, Ready> ready_;
  std::vector<Seen> seen_;
  std::map<std::string, std::vector<std::string>> argv_;
  std::map<std::string, std::unique_ptr<Process>> processes_;
  std::string logs_;
};

/// What one fault did, measured from the test's side.
struct FaultResult {
  std::string fault;
  std::int64_t down_ns = 0;        // kill / source lost
  std::int64_t back_ns = 0;        // restart / source back
  // How far from each end of the fault the integration still measures: a frame takes a speed
  // sample up to max_speed_age_ns (0.5 s, the configuration's default) before or after it, so the
  // frames within that of the speed's loss or return have a speed and are measured.
  std::int64_t held_ns = 0;
  double ready_s = -1.0;           // restart -> the restarted service printed its ready line
  double participant_s = -1.0;     // restart -> the test's participant discovered its participant
  double writer_s = -1.0;          // restart -> ... and its first writer
  double first_report_s = -1.0;    // restart -> the restarted service's first health report
  double first_strip_profile_s = -1.0;  // back -> first strip profile from the extraction
  double first_profile_s = -1.0;   // back -> first profile of any quality
  double head_in_s = -1.0;         // restart -> a restarted integration logs its first strip's head
  double first_usable_s = -1.0;    // back -> first usable profile
  double pause_s = 0.0;            // the frame source's longest pause from down to 5 s after back
  double pause_at_s = 0.0;         // when it began, from back
  int around = 0;                  // profiles whose stamps overlap [down, back]
  int wrong = 0;                   // of which published without a loss flag
  int usable_around = 0;           // of which usable
  std::uint32_t flags_around = 0;  // OR of their flags
  std::uint32_t flags_after = 0;   // OR of the flags of the profiles after back (within 5 s)
  std::map<std::string, std::int64_t> counted;  // counters' growth over the fault
  std::string after;  // the profiles from back to the first usable one: received s, start-end m, flags, coverage
};

void print(const FaultResult& r) {
  std::string counted;
  for (const auto& [k, v] : r.counted) counted += (counted.empty() ? "" : ", ") + ("\"" + k + "\": " + std::to_string(v));
  std::printf("fault {\"fault\": \"%s\", \"down_s\": %.2f, \"ready_s\": %.2f, \"participant_s\": %.2f, \"writer_s\": %.2f, \"first_report_s\": %.2f, \"first_strip_profile_s\": %.2f, "
              "\"head_in_s\": %.2f, \"first_profile_s\": %.2f, \"first_usable_s\": %.2f, "
              "\"profiles_around\": %d, \"usable_around\": %d, \"unflagged_around\": %d, \"flags_around\": %u, "
              "\"flags_after\": %u, \"pause_s\": %.3f, \"pause_at_s\": %.2f, \"load\": %.2f, \"counted\": {%s}, "
              "\"after\": [%s]}\n",
              r.fault.c_str(), 1e-9 * static_cast<double>(r.back_ns - r.down_ns), r.ready_s, r.participant_s, r.writer_s, r.first_report_s,
              r.first_strip_profile_s, r.head_in_s, r.first_profile_s,
              r.first_usable_s, r.around, r.usable_around, r.wrong, r.flags_around, r.flags_after, r.pause_s, r.pause_at_s, load_average(), counted.c_str(), r.after.c_str());
  std::fflush(stdout);
}

/// Fills the measurements of `r` from what `chain` saw, once it is back.
void measure(const Chain& chain, FaultResult& r) {
  for (const auto& s : chain.seen()) {
    if (s.received_ns >= r.back_ns && r.first_profile_s < 0.0)
      r.first_profile_s = 1e-9 * static_cast<double>(s.received_ns - r.back_ns);
    if (s.received_ns >= r.back_ns) r.flags_after |= s.flags;
    if (s.received_ns >= r.back_ns && (r.after.empty() || r.after.back() != '!')) {
      char item[160];
      std::snprintf(item, sizeof item, "%s[%.2f, %.2f, %.2f, %u, %.2f]", r.after.empty() ? "" : ", ",
                    1e-9 * static_cast<double>(s.received_ns - r.back_ns), s.start_m, s.end_m, s.flags,
                    static_cast<double>(s.coverage));
      r.after += item;
      if (s.usable()) r.after += "!";
    }
    // Its material passed the laser while the fault lasted (stamps are CLOCK_MONOTONIC here),
    // less what the integration measures by its own rules (held_ns: see FaultResult).
    if (s.end_stamp_ns > r.down_ns + r.held_ns && s.start_stamp_ns < r.back_ns - r.held_ns) {
      ++r.around;
      r.flags_around |= s.flags;
      if (s.usable()) ++r.usable_around;
      if ((s.flags & kLossFlags) == 0) ++r.wrong;
    }
  }
  if (const auto t = chain.first_strip_profile_since(r.back_ns); t > 0) {
    r.first_strip_profile_s = 1e-9 * static_cast<double>(t - r.back_ns);
  }
  if (const Seen* s = chain.first_usable_since(r.back_ns)) {
    r.first_usable_s = 1e-9 * static_cast<double>(s->received_ns - r.back_ns);
  }
  if (!r.after.empty() && r.after.back() == '!') r.after.pop_back();
  const auto [pause_s, pause_at_ns] = chain.longest_pause(r.down_ns, r.back_ns + 5'000'000'000);
  r.pause_s = pause_s;
  if (pause_at_ns != 0) r.pause_at_s = 1e-9 * static_cast<double>(pause_at_ns - r.back_ns);
}

std::map<std::string, std::int64_t> snapshot(const Chain& chain, const std::vector<std::string>& keys) {
  std::map<std::string, std::int64_t> m;
  for (const auto& k : keys) m[k] = chain.counter(k);
  return m;
}
void growth(const Chain& chain, const std::map<std::string, std::int64_t>& before, FaultResult& r) {
  // A counter of a restarted service starts again from 0: its growth is then its new value.
  for (const auto& [k, v] : before) {
    const std::int64_t now = chain.counter(k);
    r.counted[k] = now >= v ? now - std::max<std::int64_t>(v, 0) : now;
  }
}

const std::vector<std::string> kLossCounters = {
    "integration/frames_missing", "integration/source_restarts", "integration/holes",
    "integration/hole_mm",        "integration/strips_joined",   "integration/speed_invalid",
    "integration/profiles_flagged", "acquisition/write_failures"};

/// Waits for the chain to give usable profiles again after a fault: two in a row after `t_ns`.
bool steady(Chain& chain, std::int64_t t_ns, double timeout_s) {
  return chain.pump_until(timeout_s, [&] { return chain.usable_since(t_ns) >= 2; });
}

/// Starts extraction and integration (and the others in `extra`), waits for the links, then the
/// acquisition, and for the first usable profiles.
void start_chain(Chain& chain, const std::vector<std::string>& extra,
                 const std::function<void()>& before_acquisition = [] {}) {
  const std::string& dir = chain.dir();
  chain.define("integration", {fs::testing::bin("flatsight-integration"), "--config", chain.files().integration_config,
                               "--quiet"});
  chain.define("extraction", {fs::testing::bin("flatsight-extraction"), "--config", chain.files().extraction_config});
  chain.define("acquisition", {fs::testing::bin("flatsight-acquisition"), "--config", chain.files().acquisition_config});
  std::ofstream(dir + "/bridge.yaml") << "server:\n  port: 0\n";
  chain.define("hmi-bridge", {fs::testing::bin("flatsight-hmi-bridge"), "--config", dir + "/bridge.yaml"});
  std::ofstream(dir + "/recorder.yaml") << "recordings_dir: " << dir << "/recordings\nmin_free_mb: 0\n"
                                        << "health:\n  period_ms: 200\n";
  std::filesystem::create_directories(dir + "/recordings");
  chain.define("recorder", {fs::testing::bin("flatsight-recorder"), "--config", dir + "/recorder.yaml"});
  chain.start("integration");
  chain.start("extraction");
  for (const auto& name : extra) chain.start(name);
  REQUIRE(chain.pump_until(30.0, [&] {
    return chain.counter("extraction/strip_profiles_readers") >= 2 && chain.counter("integration/strip_profiles_writers") >= 1;
  }));
  before_acquisition();
  // The recorder reads frames and speed too: counting its readers, the camera does not start
  // while it alone has matched (the extraction would miss the head: the strip joined under way).
  const bool recorder = std::find(extra.begin(), extra.end(), "recorder") != extra.end();
  const std::string readers = recorder ? "2" : "1";
  chain.start("acquisition", {"--wait-for-readers", "30", "--frame-readers", readers, "--speed-readers", readers});
}

}  // namespace

TEST_CASE("each service killed with SIGKILL mid-strip and started 2 s later: the chain recovers, the loss flagged",
          "[system][faults][kill]") {
  Chain chain("flatsight-faults-kill");
  chain.acquisition_config(110.0);
  start_chain(chain, {"hmi-bridge", "recorder"});
  INFO(chain.logs());
  if (!steady(chain, 0, 40.0)) FAIL("no usable profile within 40 s of the start\n" << chain.logs());
  std::vector<FaultResult> results;
  for (const std::string name : {"extraction", "integration", "acquisition", "hmi-bridge", "recorder"}) {
    // Mid-interval: a moment after a profile arrived.
    const std::size_t count = chain.seen().size();
    REQUIRE(chain.pump_until(5.0, [&] { return chain.seen().size() > count; }));
    chain.pump(300);
    const auto before = snapshot(chain, kLossCounters);
    FaultResult r;
    r.fault = "kill -9 " + name;
    r.down_ns = now_ns();
    chain.kill(name);
    chain.pump(2000);  // RestartSec=2
    r.back_ns = now_ns();
    chain.start(name);
    // The restarted integration's own view: when its first strip began (it had strip profiles).
    if (name == "integration") {
      if (chain.pump_until(15.0, [&] { return chain.process(name).err().find(" head in") != std::string::npos; })) {
        r.head_in_s = 1e-9 * static_cast<double>(now_ns() - r.back_ns);
      }
    }
    // The restarted service reports on flatsight/health again (the chain's profiles say the rest).
    const auto pid = static_cast<std::uint32_t>(chain.process(name).pid());
    const bool back = steady(chain, r.back_ns, 15.0) &&
                      chain.pump_until(10.0, [&] { return chain.health_pid(name) == pid; });
    chain.pump(1000);  // the counters of the reports after it
    measure(chain, r);
    if (const auto t = chain.first_report_ns(name, pid); t > 0) r.first_report_s = 1e-9 * static_cast<double>(t - r.back_ns);
    if (const auto t = chain.ready_ns(name); t > 0) r.ready_s = 1e-9 * static_cast<double>(t - r.back_ns);
    if (const auto [p, w] = chain.discovery().of(name, r.back_ns); p > r.back_ns) {
      r.participant_s = 1e-9 * static_cast<double>(p - r.back_ns);
      if (w > 0) r.writer_s = 1e-9 * static_cast<double>(w - r.back_ns);
    }
    growth(chain, before, r);
    print(r);
    results.push_back(r);
    if (!back) FAIL(r.fault << ": the chain did not recover\n" << chain.logs());
  }
  {
    // The frame source over the whole run, faults or not: two frames more than max_gap_m apart
    // (0.15 m at 1.5 m/s: 0.1 s) are a hole wherever they fall.
    const auto [longest_s, at_ns] = chain.longest_pause(0, now_ns());
    std::printf("run {\"sched\": \"%s\", \"longest_pause_s\": %.3f, \"frame_spacing_over_0.1_s\": %d, "
                "\"load\": %.2f}\n",
                unit_scheduling("acquisition").empty() ? "other" : "units", longest_s, chain.pauses_over(0.1),
                load_average());
    (void)at_ns;
    std::fflush(stdout);
  }
  INFO(chain.logs());
  // Nobody else needed a restart: every process is the one started (or restarted) by the test.
  for (const std::string name : {"extraction", "integration", "acquisition", "hmi-bridge", "recorder"}) {
    CHECK(chain.process(name).running());
  }
  for (const auto& r : results) {
    INFO(r.fault);
    // Flatness profiles again after the restart, by themselves (the goal is 2 s: see kGoalS).
    CHECK(r.first_usable_s >= 0.0);
    CHECK(r.first_usable_s <= kBoundS);
    if (r.first_usable_s > kGoalS) WARN(r.fault << ": first usable profile " << r.first_usable_s << " s after the restart (goal " << kGoalS << " s) at load " << load_average());
    // No profile covering material of the fault was published as if nothing happened.
    CHECK(r.wrong == 0);
    // DDS took every frame and speed sample the acquisition wrote: a writer whose samples are
    // refused (Fast DDS 2.9's data-sharing pool of the speed writer running dry did that: every
    // profile after it flagged speed missing) is a fault of the chain, not of the one killed.
    CHECK(r.counted.at("acquisition/write_failures") == 0);
  }
  const auto& extraction = results[0];
  const auto& integration = results[1];
  const auto& acquisition = results[2];
  // Extraction down: the frames it did not take are counted by the gap in their numbering, flagged.
  CHECK(extraction.counted.at("integration/frames_missing") >= 30);
  CHECK((extraction.flags_around & fs::idl::QUALITY_FRAME_GAP) != 0);
  CHECK(extraction.counted.at("integration/holes") >= 1);
  // Integration down: the restarted one joins the strip under way, says so, and numbers it on.
  CHECK(integration.counted.at("integration/strips_joined") == 1);
  CHECK((integration.flags_after & fs::idl::QUALITY_HEAD_MISSED) != 0);
  // Acquisition down: a new session of the frame source (seq from 0 again), its hole flagged.
  CHECK(acquisition.counted.at("integration/source_restarts") == 1);
  CHECK((acquisition.flags_around & fs::idl::QUALITY_FRAME_GAP) != 0);
  CHECK(acquisition.counted.at("integration/hole_mm") >= 2000);
  // hmi-bridge and recorder down: the measurement did not notice (nothing missing, nothing flagged).
  for (const auto* r : {&results[3], &results[4]}) {
    INFO(r->fault);
    CHECK(r->counted.at("integration/holes") == 0);
    CHECK((r->flags_around & fs::idl::QUALITY_FRAME_GAP) == 0);
  }
  // The restarted bridge gets the profiles again.
  const auto bridge_before = chain.counter("hmi-bridge/profiles_received");
  chain.pump(1500);
  CHECK(chain.counter("hmi-bridge/profiles_received") > bridge_before);
  // The restarted integration named the strip it joined after the strips on disk (strip-1, the
  // one it measured before its kill), not strip-1 again.
  std::string before_kill, after_restart;
  for (const auto& s : chain.seen()) {
    if (s.received_ns < integration.down_ns) before_kill = s.strip;
    if (s.received_ns > integration.back_ns && after_restart.empty()) after_restart = s.strip;
  }
  CHECK(before_kill == "strip-1");
  CHECK(after_restart == "strip-2");
  CHECK(std::filesystem::exists(chain.dir() + "/strips/strip-1/profiles.csv"));
  CHECK(std::filesystem::exists(chain.dir() + "/strips/strip-2/profiles.csv"));
}

namespace {

/// Reads "PORT <n>" (the Modbus peer) or "READY" (the camera) from a peer's stdout.
std::string wait_line(Process& p, const std::string& head, double timeout_s) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(timeout_s * 1000));
  while (std::chrono::steady_clock::now() < until) {
    const std::string out = p.out();
    const auto at = out.find(head);
    if (at != std::string::npos && out.find('\n', at) != std::string::npos) {
      return out.substr(at + head.size(), out.find('\n', at) - at - head.size());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return "";
}

/// True once nothing is bound to UDP 127.0.0.1:3956 (the GigE Vision control port), waiting up to
/// `timeout_s`: a camera left there would answer for ours.
bool gvcp_port_free(double timeout_s) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(timeout_s * 1000));
  do {
    const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) return false;
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(3956);
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    const bool free = ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
    ::close(fd);
    if (free) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  } while (std::chrono::steady_clock::now() < until);
  return false;
}

std::unique_ptr<Process> modbus_peer(const std::string& port) {
  return std::make_unique<Process>(std::vector<std::string>{
      "/usr/bin/python3", fs::testing::source_dir() + "/tests/system/peers/modbus_speed_peer.py", "--port", port,
      "--set", "7=1500"});
}

}  // namespace

TEST_CASE("the speed source lost for 3 s and the camera unplugged for 3 s mid-strip: the chain recovers, the loss flagged",
          "[system][faults][sources]") {
  Chain chain("flatsight-faults-sources");
  // The velocimeter: a Modbus TCP peer holding 1500 mm/s, the emulated strip's speed.
  auto peer = modbus_peer("0");
  const std::string port = wait_line(*peer, "PORT ", 10.0);
  INFO("modbus peer stderr: " << peer->err());
  REQUIRE_FALSE(port.empty());
  const std::string speed = "speed:\n  source: modbus\n  poll_hz: 50\n  modbus:\n    port: " + port +
                            "\n    address: 7\n    scale: 0.001\n    timeout_ms: 200\n";
  // The camera: a GigE Vision device showing the strip, with the deployed loss and reconnection
  // settings (deploy/config/acquisition.yaml: lost after 3 s without a frame, retries from 0.5 s).
#ifdef STRIP_GV_CAMERA
  const bool with_camera = true;
#else
  const bool with_camera = false;
#endif
  std::unique_ptr<Process> camera;
  std::vector<std::string> camera_argv;
  const double length_m = with_camera ? 75.0 : 45.0;
  if (with_camera) {
#ifdef STRIP_GV_CAMERA
    camera_argv = {STRIP_GV_CAMERA, chain.dir() + "/long_strip.yaml", chain.dir() + "/emulator.clock"};
#endif
    chain.acquisition_config(length_m,
                             "camera:\n  source: aravis\n  frames_per_m: 20\n  max_rate_hz: 100\n"
                             "  lost_after_s: 3.0\n  reconnect_initial_s: 0.5\n  reconnect_max_s: 8.0\n"
                             "  aravis:\n    device: 127.0.0.1\n    pixel_format: Mono8\n",
                             speed);
  } else {
    WARN("built without Aravis: the camera-unplugged fault is skipped");
    chain.acquisition_config(length_m, "", speed);
  }
  // The camera comes just before the acquisition: its time 0 (the emulator.clock file it writes,
  // which the acquisition's emulator reads) is the strip's start, the head after its gap.
  start_chain(chain, {}, [&] {
    if (!with_camera) return;
    // The GigE Vision control port is this host's one: wait while another test's camera holds it.
    REQUIRE(gvcp_port_free(60.0));
    camera = std::make_unique<Process>(camera_argv);
    INFO("camera stderr: " << camera->err());
    REQUIRE(wait_line(*camera, "READY ", 20.0) == "1280x1024");
  });
  INFO(chain.logs());
  if (!steady(chain, 0, 40.0)) FAIL("no usable profile within 40 s of the start\n" << chain.logs());
  std::vector<FaultResult> results;
  const std::vector<std::string> speed_counters = {"integration/holes", "integration/hole_mm",
                                                   "integration/speed_invalid", "acquisition/speed_invalid",
                                                   "integration/frames_missing", "integration/profiles_flagged"};
  {
    const auto before = snapshot(chain, speed_counters);
    FaultResult r;
    r.fault = "speed source lost 3 s";
    r.held_ns = fs::flatness::IntegrationParams{}.max_speed_age_ns;
    r.down_ns = now_ns();
    peer->signal(SIGKILL);
    peer->wait(5);
    chain.pump(3000);
    r.back_ns = now_ns();
    peer = modbus_peer(port);
    REQUIRE(wait_line(*peer, "PORT ", 10.0) == port);
    const bool back = steady(chain, r.back_ns, 15.0);
    chain.pump(1000);
    measure(chain, r);
    growth(chain, before, r);
    print(r);
    results.push_back(r);
    if (!back) FAIL(r.fault << ": the chain did not recover\n" << chain.logs());
    CHECK((r.flags_around & fs::idl::QUALITY_SPEED_MISSING) != 0);
    CHECK(r.counted.at("acquisition/speed_invalid") > 0);
    CHECK(r.counted.at("integration/holes") >= 1);
  }
  if (with_camera) {
    const std::vector<std::string> camera_counters = {"integration/holes", "integration/hole_mm",
                                                      "acquisition/camera_lost", "acquisition/reconnects",
                                                      "integration/frames_missing", "integration/profiles_flagged"};
    const auto before = snapshot(chain, camera_counters);
    FaultResult r;
    r.fault = "camera unplugged 3 s";
    r.down_ns = now_ns();
    camera->signal(SIGKILL);
    camera->wait(5);
    chain.pump(3000);
    r.back_ns = now_ns();
    camera = std::make_unique<Process>(camera_argv);
    REQUIRE(wait_line(*camera, "READY ", 20.0) == "1280x1024");
    const bool back = steady(chain, r.back_ns, 20.0);
    chain.pump(1500);
    measure(chain, r);
    growth(chain, before, r);
    print(r);
    results.push_back(r);
    if (!back) FAIL(r.fault << ": the chain did not recover\n" << chain.logs());
    CHECK((r.flags_around & fs::idl::QUALITY_FRAME_GAP) != 0);
    CHECK(r.counted.at("acquisition/camera_lost") >= 1);
    CHECK(r.counted.at("acquisition/reconnects") >= 1);
    CHECK(r.counted.at("integration/holes") >= 1);
  }
  INFO(chain.logs());
  for (const std::string name : {"extraction", "integration", "acquisition"}) CHECK(chain.process(name).running());
  for (const auto& r : results) {
    INFO(r.fault);
    CHECK(r.first_usable_s >= 0.0);
    CHECK(r.first_usable_s <= kBoundS);
    if (r.first_usable_s > kGoalS) WARN(r.fault << ": first usable profile " << r.first_usable_s << " s after the source's return (goal " << kGoalS << " s) at load " << load_average());
    CHECK(r.wrong == 0);
  }
  if (camera) {
    camera->signal(SIGTERM);
    camera->wait(5);
  }
  peer->signal(SIGTERM);
  peer->wait(5);
}
