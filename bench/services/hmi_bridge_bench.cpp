// bench_hmi_bridge: the PLC bridge (flatsight-hmi-bridge) as its own process, Modbus TCP server on
// a loopback port, fed flatness profiles over DDS and read here with libmodbus as a PLC would.
// Each phase starts a fresh bridge with a configuration written here (registers.format, zones) and
// measures the bridge's three goals:
//  1. profile sample received -> registers updated, p99 <= 1 ms: the bridge's own statistics in
//     flatsight/health (latency_p50/p99_us, processing_p50/p99_us), in every phase;
//  2. a PLC polling the block every 10 ms sees a new profile within 20 ms (p99) of its publication
//     (phases latency_<format>): profiles at 10/s, a poller thread reading the block on a fixed
//     10 ms schedule; published and seen on CLOCK_MONOTONIC, so both ends are on this host;
//  3. no undetected torn read (phases torn_<format>): profiles at 100/s and back-to-back block
//     reads. int16 (the block fits one request): every read must be whole and hold exactly one
//     profile. float32 (more than 125 registers: two requests in address order): reads with
//     sequence_begin != sequence_end are detected torn reads (expected now and then); reads with
//     begin == end whose contents are not those of one profile are undetected torn reads (must be 0).
// Every profile's contents follow from its interval number (make_profile), and the expected
// registers are encoded here from docs/modbus.md's rules, not with the bridge's code.
//
// Run (about 80 s with the defaults; the JSON report goes to stdout, progress to stderr):
//   flock /tmp/flatsight-build.lock cmake --build build -j2 --target bench_hmi_bridge
//   FLATSIGHT_DOMAIN=150 FLATSIGHT_DDS_PROFILES=deploy/fastdds/one_host.xml build/bench/bench_hmi_bridge --out r.json
// Shorter: --latency-profiles 50 --reads 10000; one format only: --latency-format int16
// --torn-format none; as deployed (SCHED_FIFO): --rt-priority 20; --help lists the rest.
// The machine's CPU use during each phase is in the report (machine_cpu_busy_fraction): on a
// shared 2-core machine other jobs make the latency tails, so compare runs at similar load.
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>

#include "service_bench_support.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/common/latency_stats.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "process.hpp"

// Last: libmodbus defines the macros ON and OFF, which Fast DDS's headers use as names.
#include <modbus.h>

namespace {

namespace fs = flatsight;
using fs::bench::counter;
using fs::bench::load_average;
using fs::bench::percentiles;
using fs::bench::read_text;
using nlohmann::json;

constexpr int kMaxReadRegisters = 125;  // Modbus: read holding registers, at most 125 per request
constexpr std::size_t kHealthWindow = 1024;  // the bridge's LatencyStats window

struct Options {
  std::string bridge = std::string(FLATSIGHT_BIN_DIR_DEFAULT) + "/flatsight-hmi-bridge";
  std::string profiles = std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/fastdds/one_host.xml";
  int domain = -1;
  std::string out;
  std::string work_dir;
  int zones = 64;
  int fibres = 256;
  std::string latency_format = "both";
  int latency_profiles = 300;
  double latency_rate_hz = 10.0;
  double poll_ms = 10.0;
  std::string torn_format = "both";
  int reads = 100000;
  double torn_rate_hz = 100.0;
  unsigned seed = 1;
  int rt_priority = 0;
};

/// Busy and total jiffies of all CPUs (/proc/stat), for the machine's load during a phase.
std::pair<double, double> cpu_jiffies() {
  std::istringstream in(read_text("/proc/stat"));
  std::string cpu;
  double user = 0, nice = 0, system = 0, idle = 0, iowait = 0, irq = 0, softirq = 0, steal = 0;
  in >> cpu >> user >> nice >> system >> idle >> iowait >> irq >> softirq >> steal;
  const double busy = user + nice + system + irq + softirq + steal;
  return {busy, busy + idle + iowait};
}

double elapsed_us(std::int64_t from_ns, std::int64_t to_ns) { return static_cast<double>(to_ns - from_ns) / 1000.0; }

// ---------------------------------------------------------------------------------------------
// The profiles: everything follows from the interval number, so that a reader can tell from the
// interval register alone what every other register of the block must hold. Values repeat every
// 1000 intervals (int16 counts stay in range); neighbouring profiles differ in every zone.

void make_profile(std::uint32_t interval, int fibres, fs::idl::FlatnessProfile& p) {
  const double k = static_cast<double>(interval % 1000);
  p.strip_id("T" + std::to_string(interval));
  p.interval(interval);
  p.start_m(k * 0.5);
  p.end_m(k * 0.5 + 0.5);
  p.start_stamp_ns(1'000'000'000LL + static_cast<long long>(interval) * 10'000'000LL);
  p.end_stamp_ns(p.start_stamp_ns() + 250'000'000LL + static_cast<long long>(interval % 10) * 10'000'000LL);
  p.frames(10);
  const float steep = static_cast<float>(static_cast<double>(interval % 100) * 0.01 + 0.01);
  p.fibre_x_mm().resize(static_cast<std::size_t>(fibres));
  p.iunits().resize(static_cast<std::size_t>(fibres));
  p.steepness_pct().resize(static_cast<std::size_t>(fibres));
  p.fibre_valid().assign(static_cast<std::size_t>(fibres), 1);
  for (int f = 0; f < fibres; ++f) {
    const auto i = static_cast<std::size_t>(f);
    p.fibre_x_mm()[i] = -640.0f + 5.0f * static_cast<float>(f);
    p.iunits()[i] = static_cast<float>(k * 0.5);
    p.steepness_pct()[i] = f == fibres / 2 ? steep : steep * 0.5f;
  }
  p.zone_iunits().resize(64);
  for (int z = 0; z < 64; ++z) p.zone_iunits()[static_cast<std::size_t>(z)] = static_cast<float>(k * 0.5 + z);
  p.shape_coefficients().resize(8);
  for (int c = 0; c < 8; ++c) p.shape_coefficients()[static_cast<std::size_t>(c)] = static_cast<float>(k * 0.5 - c);
  p.defect(static_cast<fs::idl::DefectClass>(interval % 9));
  p.max_iunits(static_cast<float>(k * 0.5 + 63));
  p.quality_flags(interval % 2 == 1 ? fs::idl::QUALITY_FIBRES_INTERPOLATED : 0u);
  p.quality(static_cast<float>(1.0 - static_cast<double>(interval % 100) * 0.001));
  p.coverage(1.0f);
}

// ---------------------------------------------------------------------------------------------
// The register map, as the bridge prints it for the configuration it runs (--print-register-map
// --json), and the block's expected registers encoded from it.

struct MapField {
  std::string name;
  int address = 0;
  int count = 1;
  std::string type;  // uint16 int16 uint32 float32 ascii bits16
  int elements = 1;
  double scale = 1.0;
  bool cdab = false;
};

struct BlockMap {
  std::vector<MapField> fields;  // the block's fields, in address order
  int begin = 0;                 // [begin, end): sequence_begin .. sequence_end
  int end = 0;
  const MapField* find(const std::string& name) const {
    for (const auto& f : fields) {
      if (f.name == name) return &f;
    }
    return nullptr;
  }
  int size() const { return end - begin; }
};

bool parse_map(const std::string& text, BlockMap& out, std::string* error) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    *error = std::string("register map is not JSON: ") + e.what();
    return false;
  }
  for (const auto& f : j) {
    if (f.value("table", "") != "holding" || !f.value("profile_block", false)) continue;
    MapField m;
    m.name = f.at("name").get<std::string>();
    m.address = f.at("address").get<int>();
    m.count = f.at("count").get<int>();
    m.type = f.at("type").get<std::string>();
    m.elements = f.value("elements", 1);
    m.scale = f.value("scale", 1.0);
    m.cdab = f.contains("word_order") && f["word_order"].is_string() && f["word_order"] == "CDAB";
    out.fields.push_back(m);
  }
  std::sort(out.fields.begin(), out.fields.end(),
            [](const MapField& a, const MapField& b) { return a.address < b.address; });
  const MapField* b = out.find("sequence_begin");
  const MapField* e = out.find("sequence_end");
  if (b == nullptr || e == nullptr) {
    *error = "register map without sequence_begin/sequence_end";
    return false;
  }
  out.begin = b->address;
  out.end = e->address + 1;
  for (const char* name : {"strip_id", "interval", "start_m", "end_m", "speed_mps", "zone_count", "zone_iunits",
                           "max_iunits", "max_steepness_pct", "defect_class", "shape_coefficients", "quality",
                           "quality_flags"}) {
    if (out.find(name) == nullptr) {
      *error = std::string("register map without field ") + name;
      return false;
    }
  }
  return true;
}

/// Registers of the block, indexed from the block's first address.
class BlockImage {
 public:
  BlockImage(const BlockMap& map, std::uint16_t* regs) : map_(map), regs_(regs) {}
  std::uint16_t& at(const MapField& f, int offset) { return regs_[f.address - map_.begin + offset]; }
  void put_u32(const MapField& f, std::uint32_t v, int element) {
    const auto hi = static_cast<std::uint16_t>(v >> 16), lo = static_cast<std::uint16_t>(v & 0xFFFFu);
    at(f, 2 * element) = f.cdab ? lo : hi;
    at(f, 2 * element + 1) = f.cdab ? hi : lo;
  }
  std::uint32_t get_u32(const MapField& f, int element) {
    const std::uint32_t a = at(f, 2 * element), b = at(f, 2 * element + 1);
    return f.cdab ? (b << 16) | a : (a << 16) | b;
  }
  /// A measured value: float32, or int16 counts of f.scale (rounded, clamped; NaN gives 0).
  void put_value(const MapField& f, double v, int element = 0) {
    if (f.type == "float32") {
      const float x = static_cast<float>(v);
      std::uint32_t bits = 0;
      std::memcpy(&bits, &x, sizeof bits);
      put_u32(f, bits, element);
      return;
    }
    const double counts = std::isfinite(v) ? std::clamp(std::round(v / f.scale), -32768.0, 32767.0) : 0.0;
    at(f, element) = static_cast<std::uint16_t>(static_cast<std::int16_t>(counts));
  }
  void put_ascii(const MapField& f, const std::string& text) {
    for (int r = 0; r < f.count; ++r) {
      const auto i = 2 * static_cast<std::size_t>(r);
      const auto hi = static_cast<std::uint8_t>(i < text.size() ? text[i] : '\0');
      const auto lo = static_cast<std::uint8_t>(i + 1 < text.size() ? text[i + 1] : '\0');
      at(f, r) = static_cast<std::uint16_t>((hi << 8) | lo);
    }
  }

 private:
  const BlockMap& map_;
  std::uint16_t* regs_;
};

/// The block the bridge should serve for `p` (sequence registers left 0): the rules of
/// docs/modbus.md (speed = length / duration; max steepness over valid fibres; zones and
/// coefficients past the profile's own 0).
std::vector<std::uint16_t> expected_block(const BlockMap& map, const fs::idl::FlatnessProfile& p) {
  std::vector<std::uint16_t> regs(static_cast<std::size_t>(map.size()), 0);
  BlockImage img(map, regs.data());
  const auto& f = [&map](const char* name) -> const MapField& { return *map.find(name); };
  img.put_ascii(f("strip_id"), p.strip_id().to_string());
  if (f("interval").type == "uint32") {
    img.put_u32(f("interval"), p.interval(), 0);
  } else {
    img.at(f("interval"), 0) = static_cast<std::uint16_t>(p.interval() & 0xFFFFu);
  }
  img.put_value(f("start_m"), p.start_m());
  img.put_value(f("end_m"), p.end_m());
  const double seconds = static_cast<double>(p.end_stamp_ns() - p.start_stamp_ns()) * 1e-9;
  img.put_value(f("speed_mps"), seconds > 0.0 ? (p.end_m() - p.start_m()) / seconds : 0.0);
  const MapField& zones = f("zone_iunits");
  const int n = std::min<int>(zones.elements, static_cast<int>(p.zone_iunits().size()));
  img.at(f("zone_count"), 0) = static_cast<std::uint16_t>(n);
  for (int z = 0; z < zones.elements; ++z) {
    img.put_value(zones, z < n ? p.zone_iunits()[static_cast<std::size_t>(z)] : 0.0, z);
  }
  img.put_value(f("max_iunits"), p.max_iunits());
  float steep = 0.0f;
  for (std::size_t i = 0; i < p.steepness_pct().size() && i < p.fibre_valid().size(); ++i) {
    if (p.fibre_valid()[i] != 0 && std::isfinite(p.steepness_pct()[i])) steep = std::max(steep, p.steepness_pct()[i]);
  }
  img.put_value(f("max_steepness_pct"), steep);
  img.at(f("defect_class"), 0) = static_cast<std::uint16_t>(p.defect());
  const MapField& coefficients = f("shape_coefficients");
  for (int c = 0; c < coefficients.elements; ++c) {
    const auto i = static_cast<std::size_t>(c);
    img.put_value(coefficients, i < p.shape_coefficients().size() ? p.shape_coefficients()[i] : 0.0, c);
  }
  img.put_value(f("quality"), p.quality());
  img.at(f("quality_flags"), 0) = static_cast<std::uint16_t>(p.quality_flags() & 0xFFFFu);
  return regs;
}

/// Checks a block read whole (sequence_begin == sequence_end): its interval register names the
/// profile, and every other register must be that profile's.
class BlockChecker {
 public:
  BlockChecker(const BlockMap& map, int fibres) : map_(map), fibres_(fibres) {}

  struct Verdict {
    std::uint16_t sequence = 0;
    std::uint32_t interval = 0;
    bool whole = false;       // sequence_begin == sequence_end
    bool consistent = false;  // whole, and the contents of the profile named by `interval`
    std::string first_difference;  // the field where it is not
  };

  /// The checker must catch a block of two profiles with equal sequence registers, spliced where
  /// the second request starts (one request: in the middle); and must pass one profile's block.
  bool self_test(std::string* why) {
    const std::size_t size = expected_of(7).size();
    const std::size_t cut = size > static_cast<std::size_t>(kMaxReadRegisters) ? kMaxReadRegisters : size / 2;
    for (const auto& [first, second] : {std::pair<std::uint32_t, std::uint32_t>{7, 8}, {8, 7}, {7, 7}}) {
      std::vector<std::uint16_t> regs = expected_of(first);
      const auto& tail = expected_of(second);
      std::copy(tail.begin() + static_cast<std::ptrdiff_t>(cut), tail.end(),
                regs.begin() + static_cast<std::ptrdiff_t>(cut));
      regs.front() = regs.back() = 42;
      const bool consistent = check(regs).consistent;
      if (consistent != (first == second)) {
        *why = "checker self-test: a block of intervals " + std::to_string(first) + "/" + std::to_string(second) +
               (consistent ? " passed as one profile" : " failed as one profile");
        return false;
      }
    }
    return true;
  }

  Verdict check(std::vector<std::uint16_t>& regs) {
    Verdict v;
    BlockImage img(map_, regs.data());
    const std::uint16_t begin = regs.front(), end = regs.back();
    v.sequence = begin;
    v.whole = begin == end;
    const MapField& interval = *map_.find("interval");
    v.interval = interval.type == "uint32" ? img.get_u32(interval, 0) : img.at(interval, 0);
    if (!v.whole) return v;
    const auto& expected = expected_of(v.interval);
    for (std::size_t i = 1; i + 1 < regs.size(); ++i) {
      if (regs[i] != expected[i]) {
        v.first_difference = field_at(map_.begin + static_cast<int>(i));
        return v;
      }
    }
    v.consistent = true;
    return v;
  }

 private:
  const std::vector<std::uint16_t>& expected_of(std::uint32_t interval) {
    auto it = cache_.find(interval);
    if (it != cache_.end()) return it->second;
    fs::idl::FlatnessProfile p;
    make_profile(interval, fibres_, p);
    return cache_.emplace(interval, expected_block(map_, p)).first->second;
  }
  std::string field_at(int address) const {
    for (const auto& f : map_.fields) {
      if (address >= f.address && address < f.address + f.count) {
        return f.name + "[" + std::to_string(address - f.address) + "]";
      }
    }
    return "?";
  }
  const BlockMap& map_;
  int fibres_;
  std::map<std::uint32_t, std::vector<std::uint16_t>> cache_;
};

// ---------------------------------------------------------------------------------------------
// The PLC side: the block read in requests of at most 125 registers, in address order.

class BlockReader {
 public:
  BlockReader(int port, const BlockMap& map) : port_(port) {
    for (int a = map.begin; a < map.end; a += kMaxReadRegisters) {
      chunks_.push_back({a, std::min(kMaxReadRegisters, map.end - a)});
    }
  }
  ~BlockReader() { disconnect(); }
  BlockReader(const BlockReader&) = delete;
  BlockReader& operator=(const BlockReader&) = delete;

  bool connect(std::string* error) {
    disconnect();
    ctx_ = modbus_new_tcp("127.0.0.1", port_);
    if (ctx_ == nullptr) {
      *error = std::string("modbus_new_tcp: ") + modbus_strerror(errno);
      return false;
    }
    modbus_set_response_timeout(ctx_, 1, 0);
    if (modbus_connect(ctx_) == -1) {
      *error = "cannot connect to 127.0.0.1:" + std::to_string(port_) + ": " + modbus_strerror(errno);
      disconnect();
      return false;
    }
    return true;
  }
  /// The whole block into `regs` (block-sized). False on a failed request: reconnects for the next.
  bool read(std::vector<std::uint16_t>& regs) {
    if (ctx_ == nullptr) {
      std::string ignored;
      if (!connect(&ignored)) return false;
    }
    std::size_t at = 0;
    for (const auto& [address, count] : chunks_) {
      if (modbus_read_registers(ctx_, address, count, regs.data() + at) != count) {
        last_error_ = modbus_strerror(errno);
        disconnect();
        return false;
      }
      at += static_cast<std::size_t>(count);
    }
    return true;
  }
  int requests() const { return static_cast<int>(chunks_.size()); }
  const std::string& last_error() const { return last_error_; }

 private:
  void disconnect() {
    if (ctx_ == nullptr) return;
    modbus_close(ctx_);
    modbus_free(ctx_);
    ctx_ = nullptr;
  }
  int port_;
  modbus_t* ctx_ = nullptr;
  std::vector<std::pair<int, int>> chunks_;
  std::string last_error_;
};

// ---------------------------------------------------------------------------------------------
// One bridge process for one phase, with its health reports.

class BridgeUnderTest {
 public:
  BridgeUnderTest(const Options& opt, fs::dds::Participant& participant, const std::string& name,
                  const std::string& format)
      : opt_(opt), name_(name), format_(format),
        health_(participant, fs::dds::kHealthTopic, 1024),
        profiles_(participant, fs::dds::kFlatnessProfilesTopic) {}

  /// Writes the configuration, reads the map, starts the bridge and waits until it serves and
  /// reports OK.
  bool start(std::string* error) {
    config_ = opt_.work_dir + "/" + name_ + ".yaml";
    std::ofstream(config_) << "# written by bench_hmi_bridge\nrole: server\n"
                           << "server:\n  transport: tcp\n  bind: 127.0.0.1\n  port: 0\n"
                           << "registers:\n  format: " << format_ << "\n  zones: " << opt_.zones << "\n";
    fs::testing::Process print({opt_.bridge, "--config", config_, "--print-register-map", "--json"});
    if (print.wait(30) != 0) {
      *error = "--print-register-map failed: " + print.err();
      return false;
    }
    if (!parse_map(print.out(), map_, error)) return false;
    if (!BlockChecker(map_, opt_.fibres).self_test(error)) return false;

    std::vector<std::string> argv{opt_.bridge, "--config", config_, "--domain", std::to_string(opt_.domain),
                                  "--dds-profiles", opt_.profiles, "--quiet"};
    if (opt_.rt_priority > 0) argv.insert(argv.begin(), {"/usr/bin/chrt", "-f", std::to_string(opt_.rt_priority)});
    process_ = std::make_unique<fs::testing::Process>(argv);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    const std::string marker = "Modbus server on tcp 127.0.0.1:";
    while (port_ <= 0) {
      const std::string err = process_->err();
      if (const auto at = err.find(marker); at != std::string::npos) port_ = std::atoi(err.c_str() + at + marker.size());
      if (port_ > 0) break;
      if (!process_->running() || std::chrono::steady_clock::now() > until) {
        *error = "the bridge did not start its Modbus server: " + err;
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (!profiles_.wait_for_readers(1, std::chrono::seconds(60))) {
      *error = "the bridge did not subscribe " + std::string(fs::dds::kFlatnessProfilesTopic) + " on domain " +
               std::to_string(opt_.domain) + ": " + process_->err();
      return false;
    }
    if (!wait_report([](const fs::idl::Health& h) { return h.state() == fs::idl::HealthState::OK; },
                     std::chrono::seconds(30))) {
      *error = "the bridge did not report OK: " + process_->err();
      return false;
    }
    return true;
  }

  const BlockMap& map() const { return map_; }
  int port() const { return port_; }
  fs::dds::Writer<fs::idl::FlatnessProfilePubSubType>& profiles() { return profiles_; }

  /// Waits for a report of this bridge satisfying `done`.
  template <typename Pred>
  bool wait_report(Pred done, std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      auto h = health_.pop_for(std::chrono::milliseconds(100));
      if (!h || h->sample.service().to_string() != "hmi-bridge" ||
          static_cast<int>(h->sample.pid()) != process_->pid()) {
        continue;
      }
      reports_.push_back(h->sample);
      if (done(h->sample)) return true;
    }
    return false;
  }

  /// The bridge's own statistics. `published` profiles went out, the last at `last_ns`: waits for
  /// the first report taken after the bridge had them all.
  json health(std::uint64_t published, std::int64_t last_ns) {
    const bool complete = wait_report(
        [&](const fs::idl::Health& h) {
          return counter(h, "profiles_received") + counter(h, "profiles_dropped") >= published &&
                 h.stamp_ns() > last_ns + 50'000'000;
        },
        std::chrono::seconds(5));
    if (reports_.empty()) return json{{"error", "no health report"}};
    const fs::idl::Health& last = reports_.back();
    double worst_latency_p99 = 0.0, worst_processing_p99 = 0.0;
    for (const auto& r : reports_) {
      const auto n = counter(r, "profiles_received");
      if (n == 0) continue;
      worst_latency_p99 = std::max(worst_latency_p99, r.latency_p99_us());
      worst_processing_p99 = std::max(worst_processing_p99, r.processing_p99_us());
    }
    json counters = json::object();
    for (std::size_t i = 0; i < last.counter_names().size(); ++i) {
      counters[last.counter_names()[i].to_string()] = last.counter_values()[i];
    }
    const auto received = counter(last, "profiles_received");
    return {{"complete", complete},
            {"profiles_published", published},
            {"profiles_received", received},
            {"profiles_dropped", counter(last, "profiles_dropped")},
            {"window_profiles", std::min<std::uint64_t>(received, kHealthWindow)},
            {"latency_p50_us", last.latency_p50_us()},
            {"latency_p99_us", last.latency_p99_us()},
            {"latency_max_us", counter(last, "latency_max_us")},
            {"processing_max_us", counter(last, "processing_max_us")},
            {"processing_p50_us", last.processing_p50_us()},
            {"processing_p99_us", last.processing_p99_us()},
            {"worst_report_latency_p99_us", worst_latency_p99},
            {"worst_report_processing_p99_us", worst_processing_p99},
            {"reports", reports_.size()},
            {"counters", counters}};
  }

  /// SIGTERM; the exit status (-1: did not stop within 20 s).
  int stop() {
    if (!process_) return -1;
    process_->signal(SIGTERM);
    const int status = process_->wait(20);
    if (status != 0) std::fprintf(stderr, "bench_hmi_bridge: %s: bridge log:\n%s\n", name_.c_str(), process_->err().c_str());
    return status;
  }

 private:
  const Options& opt_;
  std::string name_, format_, config_;
  fs::dds::Reader<fs::idl::HealthPubSubType> health_;
  fs::dds::Writer<fs::idl::FlatnessProfilePubSubType> profiles_;
  std::unique_ptr<fs::testing::Process> process_;
  BlockMap map_;
  int port_ = 0;
  std::vector<fs::idl::Health> reports_;
};

json map_json(const BlockMap& map, int requests) {
  return {{"block_begin", map.begin}, {"block_end", map.end - 1}, {"block_registers", map.size()},
          {"requests_per_read", requests}};
}

// ---------------------------------------------------------------------------------------------
// Goal 2: profiles at a steady rate; a PLC poller on a fixed 10 ms schedule.

json run_latency(const Options& opt, BridgeUnderTest& bridge, std::string* error) {
  const auto n = static_cast<std::size_t>(opt.latency_profiles);
  std::vector<std::atomic<std::int64_t>> sent_ns(n);
  for (auto& s : sent_ns) s.store(0);
  std::vector<std::atomic<std::int64_t>> seen_ns(n);
  for (auto& s : seen_ns) s.store(0);
  BlockReader reader(bridge.port(), bridge.map());
  if (!reader.connect(error)) return {};
  BlockChecker checker(bridge.map(), opt.fibres);

  std::atomic<bool> polling{true};
  std::vector<double> late_us, read_us;
  std::uint64_t polls = 0, read_errors = 0, torn_polls = 0, inconsistent = 0, overruns = 0, unknown = 0;
  std::uint64_t skipped_sequences = 0;
  std::vector<json> examples;
  const auto poll_period = std::chrono::nanoseconds(std::llround(opt.poll_ms * 1e6));
  std::thread poller([&] {
    std::vector<std::uint16_t> regs(static_cast<std::size_t>(bridge.map().size()));
    std::uint16_t last_sequence = 0;
    auto next = std::chrono::steady_clock::now();
    while (polling.load()) {
      std::this_thread::sleep_until(next);
      late_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - next).count());
      next += poll_period;
      const std::int64_t t0 = fs::common::monotonic_ns();
      ++polls;
      if (!reader.read(regs)) {
        ++read_errors;
        continue;
      }
      const std::int64_t t_seen = fs::common::monotonic_ns();
      read_us.push_back(elapsed_us(t0, t_seen));
      if (std::chrono::steady_clock::now() > next) {
        ++overruns;  // the read took longer than the period: the next poll starts now
        next = std::chrono::steady_clock::now();
      }
      const auto v = checker.check(regs);
      if (!v.whole) {
        ++torn_polls;  // as a PLC would: the block again at the next poll
        continue;
      }
      if (v.sequence == 0 || v.sequence == last_sequence) continue;
      if (last_sequence != 0 && v.sequence != static_cast<std::uint16_t>(last_sequence + 1)) ++skipped_sequences;
      last_sequence = v.sequence;
      if (!v.consistent) {
        ++inconsistent;
        if (examples.size() < 5) examples.push_back({{"sequence", v.sequence}, {"interval", v.interval}, {"field", v.first_difference}});
        continue;
      }
      if (v.interval >= n || sent_ns[v.interval].load() == 0) {
        ++unknown;
        continue;
      }
      seen_ns[v.interval].store(t_seen);
    }
  });

  // Publication times: the period plus a random offset within one poll period, so that the
  // publications fall at every phase of the PLC's cycle (a fixed 100 ms against a fixed 10 ms
  // would measure one phase only).
  std::mt19937 rng(opt.seed);
  std::uniform_real_distribution<double> offset_ns(0.0, opt.poll_ms * 1e6);
  const auto period = std::chrono::nanoseconds(std::llround(1e9 / opt.latency_rate_hz));
  const auto start = std::chrono::steady_clock::now() + std::chrono::milliseconds(100);
  fs::idl::FlatnessProfile sample;
  std::vector<double> publish_late_us;
  std::int64_t last_ns = 0;
  for (std::size_t k = 0; k < n; ++k) {
    make_profile(static_cast<std::uint32_t>(k), opt.fibres, sample);
    const auto at = start + period * static_cast<long>(k) + std::chrono::nanoseconds(std::llround(offset_ns(rng)));
    std::this_thread::sleep_until(at);
    publish_late_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - at).count());
    last_ns = fs::common::monotonic_ns();
    sent_ns[k].store(last_ns);
    bridge.profiles().write(sample);
  }
  // The last profile seen, or a second to see it.
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(1);
  while (std::chrono::steady_clock::now() < give_up && seen_ns[n - 1].load() == 0) std::this_thread::sleep_for(poll_period);
  std::this_thread::sleep_for(3 * poll_period);
  polling.store(false);
  poller.join();

  std::vector<double> e2e_us;
  std::vector<std::size_t> missed;
  for (std::size_t k = 0; k < n; ++k) {
    if (seen_ns[k].load() == 0) {
      missed.push_back(k);
    } else {
      e2e_us.push_back(elapsed_us(sent_ns[k].load(), seen_ns[k].load()));
    }
  }
  const json e2e = percentiles(e2e_us);
  json missed_first = json::array();
  for (std::size_t i = 0; i < missed.size() && i < 20; ++i) missed_first.push_back(missed[i]);
  std::fprintf(stderr, "bench_hmi_bridge:   published %zu, seen %zu, p99 %.0f us\n", n, e2e_us.size(),
               e2e.value("p99", 0.0));
  return {{"profiles_published", n},
          {"rate_hz", opt.latency_rate_hz},
          {"poll_period_ms", opt.poll_ms},
          {"publish_offset", "uniform within one poll period"},
          {"map", map_json(bridge.map(), reader.requests())},
          {"published_to_seen_us", e2e},
          {"profiles_seen", e2e_us.size()},
          {"profiles_missed", missed.size()},
          {"missed_intervals_first", missed_first},
          {"sequences_skipped", skipped_sequences},
          {"polls", polls},
          {"poll_read_errors", read_errors},
          {"last_read_error", reader.last_error()},
          {"polls_torn", torn_polls},
          {"polls_inconsistent", inconsistent},
          {"inconsistent_examples", examples},
          {"polls_unknown_interval", unknown},
          {"poll_overruns", overruns},
          {"poll_read_us", percentiles(read_us)},
          {"poll_wakeup_late_us", percentiles(late_us)},
          {"publish_wakeup_late_us", percentiles(publish_late_us)},
          {"last_published_ns", last_ns},
          {"goal", {{"p99_us_max", 20000}, {"met", missed.empty() && inconsistent == 0 && e2e.value("p99", 1e9) <= 20000}}}};
}

// ---------------------------------------------------------------------------------------------
// Goal 3: profiles at 100/s; block reads back to back.

json run_torn(const Options& opt, BridgeUnderTest& bridge, std::string* error) {
  BlockReader reader(bridge.port(), bridge.map());
  if (!reader.connect(error)) return {};
  BlockChecker checker(bridge.map(), opt.fibres);
  const bool one_request = reader.requests() == 1;

  std::atomic<bool> publishing{true};
  std::atomic<std::uint64_t> published{0};
  std::atomic<std::int64_t> last_ns{0};
  std::thread publisher([&] {
    fs::idl::FlatnessProfile sample;
    const auto period = std::chrono::nanoseconds(std::llround(1e9 / opt.torn_rate_hz));
    auto next = std::chrono::steady_clock::now();
    for (std::uint32_t k = 0; publishing.load(); ++k) {
      make_profile(k, opt.fibres, sample);
      std::this_thread::sleep_until(next);
      next += period;
      last_ns.store(fs::common::monotonic_ns());
      bridge.profiles().write(sample);
      published.fetch_add(1);
    }
  });

  std::vector<std::uint16_t> regs(static_cast<std::size_t>(bridge.map().size()));
  // Reads are counted from the first profile on.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  bool started = false;
  while (!started && std::chrono::steady_clock::now() < until) {
    started = reader.read(regs) && regs.front() != 0 && regs.front() == regs.back();
  }
  if (!started) {
    publishing.store(false);
    publisher.join();
    *error = "no profile in the block within 10 s";
    return {};
  }

  std::uint64_t reads = 0, read_errors = 0, whole = 0, detected = 0, undetected = 0, changes = 0;
  std::uint64_t offset_changes = 0, distinct = 0;
  std::vector<json> examples;
  std::vector<double> read_us;
  read_us.reserve(static_cast<std::size_t>(opt.reads));
  std::uint16_t last_sequence = 0;
  std::optional<int> offset;  // sequence - interval, constant while the bridge takes every profile
  const std::uint64_t published_before = published.load();
  const std::int64_t t_begin = fs::common::monotonic_ns();
  while (reads < static_cast<std::uint64_t>(opt.reads)) {
    const std::int64_t t0 = fs::common::monotonic_ns();
    if (!reader.read(regs)) {
      ++read_errors;
      if (read_errors > 100) break;
      continue;
    }
    read_us.push_back(elapsed_us(t0, fs::common::monotonic_ns()));
    ++reads;
    const auto v = checker.check(regs);
    if (!v.whole) {
      ++detected;
      continue;
    }
    if (!v.consistent) {
      ++undetected;
      if (examples.size() < 5) examples.push_back({{"sequence", v.sequence}, {"interval", v.interval}, {"field", v.first_difference}});
      continue;
    }
    ++whole;
    if (v.sequence != last_sequence) {
      if (last_sequence != 0) ++changes;
      ++distinct;
      last_sequence = v.sequence;
      const int o = static_cast<int>(v.sequence) - static_cast<int>(v.interval & 0xFFFFu);
      if (offset && *offset != o) ++offset_changes;
      offset = o;
    }
  }
  const std::int64_t t_end = fs::common::monotonic_ns();
  publishing.store(false);
  publisher.join();
  const double span_s = static_cast<double>(t_end - t_begin) * 1e-9;
  const std::uint64_t published_during = published.load() - published_before;
  std::fprintf(stderr,
               "bench_hmi_bridge:   %llu reads in %.1f s, %llu profiles; whole %llu, detected torn %llu, "
               "undetected torn %llu\n",
               static_cast<unsigned long long>(reads), span_s, static_cast<unsigned long long>(published_during),
               static_cast<unsigned long long>(whole), static_cast<unsigned long long>(detected),
               static_cast<unsigned long long>(undetected));
  const bool fits = bridge.map().size() <= kMaxReadRegisters;
  const bool met = undetected == 0 && read_errors == 0 && reads == static_cast<std::uint64_t>(opt.reads) &&
                   (!one_request || (fits && detected == 0));
  return {{"map", map_json(bridge.map(), reader.requests())},
          {"block_fits_one_request", fits},
          {"rate_hz", opt.torn_rate_hz},
          {"reads", reads},
          {"read_errors", read_errors},
          {"last_read_error", reader.last_error()},
          {"reads_per_s", span_s > 0 ? static_cast<double>(reads) / span_s : 0.0},
          {"seconds", span_s},
          {"profiles_published_during_reads", published_during},
          {"reads_whole_and_consistent", whole},
          {"torn_detected", detected},
          {"torn_undetected", undetected},
          {"undetected_examples", examples},
          {"reads_that_saw_a_new_profile", changes},
          {"distinct_profiles_read", distinct},
          {"sequence_interval_offset_changes", offset_changes},
          {"read_us", percentiles(read_us)},
          {"total_profiles_published", published.load()},
          {"last_published_ns", last_ns.load()},
          {"goal",
           {{"rule", one_request ? "one request: every read whole (begin == end) and consistent"
                                 : "several requests: begin != end allowed (detected), no undetected torn read"},
            {"met", met}}}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "bench_hmi_bridge: starts flatsight-hmi-bridge (Modbus TCP server on 127.0.0.1, a free port) on a private "
      "DDS domain, publishes flatness profiles and reads the block as a PLC; reports (JSON) the bridge's "
      "received->registers latency (flatsight/health), the published->seen-by-a-10-ms-poller latency, and torn "
      "reads with the int16 (one request) and float32 (two requests) block."};
  Options opt;
  app.add_option("--bridge", opt.bridge, "the flatsight-hmi-bridge binary")->check(CLI::ExistingFile)->capture_default_str();
  app.add_option("--dds-profiles", opt.profiles, "Fast DDS XML profiles of both ends")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  app.add_option("--domain", opt.domain, "DDS domain (default: $FLATSIGHT_DOMAIN, else 150 + pid % 50)")
      ->check(CLI::Range(0, 232));
  app.add_option("--out", opt.out, "write the JSON report here (default: stdout)");
  app.add_option("--work-dir", opt.work_dir, "where the bridge configurations go (default: a new /tmp dir)");
  app.add_option("--zones", opt.zones, "registers.zones of the bridge (zone slots)")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--fibres", opt.fibres, "fibres per profile sample (sample size)")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  app.add_option("--latency-format", opt.latency_format, "registers.format of the latency phase(s)")
      ->check(CLI::IsMember({"both", "float32", "int16", "none"}))
      ->capture_default_str();
  app.add_option("--latency-profiles", opt.latency_profiles, "profiles published per latency phase")
      ->check(CLI::Range(2, 100000))
      ->capture_default_str();
  app.add_option("--latency-rate", opt.latency_rate_hz, "profiles per second in the latency phase(s)")
      ->check(CLI::Range(0.1, 1000.0))
      ->capture_default_str();
  app.add_option("--poll-ms", opt.poll_ms, "the PLC's poll period (ms)")->check(CLI::Range(1.0, 1000.0))->capture_default_str();
  app.add_option("--torn-format", opt.torn_format, "registers.format of the torn-read phase(s)")
      ->check(CLI::IsMember({"both", "float32", "int16", "none"}))
      ->capture_default_str();
  app.add_option("--reads", opt.reads, "block reads per torn-read phase")->check(CLI::Range(1, 100000000))->capture_default_str();
  app.add_option("--torn-rate", opt.torn_rate_hz, "profiles per second in the torn-read phase(s)")
      ->check(CLI::Range(1.0, 10000.0))
      ->capture_default_str();
  app.add_option("--seed", opt.seed, "seed of the publication offsets")->capture_default_str();
  app.add_option("--rt-priority", opt.rt_priority,
                 "run the bridge (through chrt) and this bench's threads with SCHED_FIFO at this priority, as a "
                 "deployment would (systemd CPUSchedulingPolicy=fifo); 0: normal scheduling")
      ->check(CLI::Range(0, 99))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  if (opt.rt_priority > 0) {
    // Before the participant: the DDS threads created after this inherit the policy.
    if (!fs::bench::set_fifo_priority(opt.rt_priority, "bench_hmi_bridge")) return 2;
  }
  if (opt.domain < 0) {
    const char* env = std::getenv("FLATSIGHT_DOMAIN");
    opt.domain = env != nullptr ? std::atoi(env) : 150 + static_cast<int>(getpid() % 50);
  }
  if (opt.work_dir.empty()) opt.work_dir = fs::testing::temp_dir("flatsight-bench-hmi-bridge");
  std::filesystem::create_directories(opt.work_dir);

  fs::dds::ParticipantOptions popt;
  popt.domain = opt.domain;
  popt.profiles_file = opt.profiles;
  popt.name = "bench_hmi_bridge";
  std::string error;
  auto participant = fs::dds::Participant::create(popt, &error);
  if (!participant) {
    std::fprintf(stderr, "bench_hmi_bridge: %s\n", error.c_str());
    return 1;
  }

  struct Phase {
    std::string name, kind, format;
  };
  std::vector<Phase> phases;
  for (const char* format : {"float32", "int16"}) {
    if (opt.latency_format == "both" || opt.latency_format == format) {
      phases.push_back({std::string("latency_") + format, "latency", format});
    }
  }
  for (const char* format : {"int16", "float32"}) {
    if (opt.torn_format == "both" || opt.torn_format == format) {
      phases.push_back({std::string("torn_") + format, "torn", format});
    }
  }

  json report = {{"bench", "hmi_bridge"},
                 {"conditions",
                  {{"bridge", opt.bridge},
                   {"dds_profiles", opt.profiles},
                   {"domain", opt.domain},
                   {"modbus", "TCP 127.0.0.1, one libmodbus client per phase"},
                   {"zones", opt.zones},
                   {"fibres_per_sample", opt.fibres},
                   {"rt_priority", opt.rt_priority},
                   {"cpus", std::thread::hardware_concurrency()},
                   {"load_average_start", load_average()},
                   {"work_dir", opt.work_dir},
                   {"checker", "self-tested at each phase: a block spliced from two profiles is caught"}}}};
  bool all_ok = true;
  for (const auto& phase : phases) {
    std::fprintf(stderr, "bench_hmi_bridge: phase %s (domain %d)\n", phase.name.c_str(), opt.domain);
    json result;
    json health;
    int status = -1;
    {
      BridgeUnderTest bridge(opt, *participant, phase.name, phase.format);
      if (!bridge.start(&error)) {
        std::fprintf(stderr, "bench_hmi_bridge: %s: %s\n", phase.name.c_str(), error.c_str());
        return 1;
      }
      const json load_start = load_average();
      const auto cpu_start = cpu_jiffies();
      result = phase.kind == "latency" ? run_latency(opt, bridge, &error) : run_torn(opt, bridge, &error);
      if (result.is_null()) {
        std::fprintf(stderr, "bench_hmi_bridge: %s: %s\n", phase.name.c_str(), error.c_str());
        bridge.stop();
        return 1;
      }
      const auto published = result.contains("profiles_published") ? result["profiles_published"].get<std::uint64_t>()
                                                                     : result["total_profiles_published"].get<std::uint64_t>();
      health = bridge.health(published, result["last_published_ns"].get<std::int64_t>());
      status = bridge.stop();
      result["format"] = phase.format;
      result["load_average_start"] = load_start;
      result["load_average_end"] = load_average();
      const auto cpu_end = cpu_jiffies();
      // All processes of the machine, this bench and the bridge included.
      result["machine_cpu_busy_fraction"] =
          cpu_end.second > cpu_start.second
              ? (cpu_end.first - cpu_start.first) / (cpu_end.second - cpu_start.second)
              : 0.0;
    }
    result["bridge_health"] = health;
    result["bridge_exit_status"] = status;
    all_ok = all_ok && status == 0;
    report["phases"][phase.name] = result;
  }
  participant.reset();

  // The three goals, from the phases.
  json goals = json::object();
  {
    json per_phase = json::object();
    bool met = true;
    for (const auto& [name, r] : report["phases"].items()) {
      const json& h = r["bridge_health"];
      per_phase[name] = {{"profiles", h.value("profiles_received", 0)},
                         {"rate_hz", r.value("rate_hz", 0.0)},
                         {"latency_p50_us", h.value("latency_p50_us", 0.0)},
                         {"latency_p99_us", h.value("latency_p99_us", 0.0)},
                         {"latency_max_us", h.value("latency_max_us", 0)},
                         {"worst_report_latency_p99_us", h.value("worst_report_latency_p99_us", 0.0)},
                         {"processing_p50_us", h.value("processing_p50_us", 0.0)},
                         {"processing_p99_us", h.value("processing_p99_us", 0.0)},
                         {"met", h.value("complete", false) && h.value("latency_p99_us", 1e9) <= 1000.0}};
      met = met && per_phase[name]["met"].get<bool>();
    }
    goals["1_received_to_registers"] = {
        {"source", "the bridge's flatsight/health, last report of each phase (window: its last 1024 profiles)"},
        {"max_note",
         "latency_max_us: the bridge's own maximum since its start (health counter latency_max_us)"},
        {"goal_p99_us_max", 1000},
        {"phases", per_phase},
        {"met", met}};
  }
  {
    json per_phase = json::object();
    bool met = true;
    for (const auto& [name, r] : report["phases"].items()) {
      if (!r.contains("published_to_seen_us")) continue;
      per_phase[name] = {{"profiles", r["profiles_published"]},
                         {"seen", r["profiles_seen"]},
                         {"published_to_seen_us", r["published_to_seen_us"]},
                         {"polls_torn", r["polls_torn"]},
                         {"met", r["goal"]["met"]}};
      met = met && r["goal"]["met"].get<bool>();
    }
    goals["2_published_to_plc"] = {{"goal_p99_us_max", 20000}, {"phases", per_phase}, {"met", met}};
  }
  {
    json per_phase = json::object();
    bool met = true;
    for (const auto& [name, r] : report["phases"].items()) {
      if (!r.contains("torn_undetected")) continue;
      per_phase[name] = {{"block_registers", r["map"]["block_registers"]},
                         {"requests_per_read", r["map"]["requests_per_read"]},
                         {"reads", r["reads"]},
                         {"read_errors", r["read_errors"]},
                         {"profiles_during_reads", r["profiles_published_during_reads"]},
                         {"torn_detected", r["torn_detected"]},
                         {"torn_undetected", r["torn_undetected"]},
                         {"met", r["goal"]["met"]}};
      met = met && r["goal"]["met"].get<bool>();
    }
    goals["3_torn_reads"] = {{"phases", per_phase}, {"met", met}};
  }
  report["goals"] = goals;
  report["conditions"]["load_average_end"] = load_average();

  const std::string text = report.dump(2) + "\n";
  if (opt.out.empty()) {
    std::fputs(text.c_str(), stdout);
  } else {
    std::ofstream(opt.out) << text;
    std::fprintf(stderr, "bench_hmi_bridge: wrote %s\n", opt.out.c_str());
  }
  return all_ok ? 0 : 1;
}
