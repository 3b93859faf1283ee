// bench_playback: RecordingPlayer at rate max on recordings of emulated 1280 x 1024 8-bit frames
// (deploy/scenarios demo.yaml and adverse_all.yaml, libs/sim), written as the recorder writes them
// (pixels a zlib stream from ISA-L level 1, one speed sample per frame).
//
// Per scenario, in one run:
//   read+decode            the player into a sink that only counts: file read, CDR, inflate
//   read stored            the same without inflating (frames delivered ZLIB as stored)
//   read+decode+publish    the player into Fast DDS writers on flatsight/frames and flatsight/speed,
//                          a reader in another process (this program with --peer) that answers
//                          every frame with a strip profile, the player's flow control waiting for
//                          them (window 2), as acquisition does in front of the extraction:
//                          frames/s, frames received there and frames lost (by sequence number)
//   read+publish stored    the same, the player not inflating (PlaybackOptions::inflate false):
//                          frames published ZLIB as stored, for readers that inflate them
//                          (the extraction does); the peer's CPU per frame is reported beside
//   memcpy                 of one frame, the reference of the ratios (time per frame / memcpy)
// The goal: >= 500 frames/s read and published.
//
// Run: build/bench/bench_playback [--frames N] [--repeat R] [--out FILE]   (JSON on stdout)
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <flatsight/idl/FramePubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/dds/recording_player.hpp"
#include "flatsight/dds/topic_types.hpp"
#include "flatsight/recording/frame_codec.hpp"
#include "flatsight/recording/mcap_writer.hpp"
#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/scenario.hpp"
#include "process.hpp"

namespace {

namespace fs = flatsight;
namespace idl = flatsight::idl;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// CPU time of this process so far (all threads), seconds.
double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

std::uint16_t add_channel(fs::recording::McapWriter& w, const char* topic) {
  const fs::dds::TopicType* type = fs::dds::topic_type_of(topic);
  const std::string_view text = fs::dds::idl_text(type->idl_file);
  const auto schema = w.add_schema(type->type_name, "omgidl",
                                   {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
  return w.add_channel(schema, topic, "cdr");
}

struct Written {
  std::vector<std::vector<std::uint8_t>> raw;  // the distinct frames' pixels
  std::vector<std::vector<std::uint8_t>> zlib;  // and their zlib streams
  std::uint64_t frames = 0, bytes = 0, encoded_bytes = 0;
};

/// Renders `distinct` frames with the strip in view and writes them `repeat` times over.
Written write_recording(const std::string& scenario_file, const std::string& path, int distinct, int repeat) {
  const auto load = fs::sim::load_scenario_file(scenario_file);
  if (!load.ok()) {
    std::fprintf(stderr, "bench_playback: %s\n", load.errors.front().c_str());
    std::exit(2);
  }
  const fs::sim::StripEmulator emulator(load.scenario, load.scenario.seed);
  Written w;
  std::vector<idl::Frame> encoded;
  for (double t = 0.05; static_cast<int>(w.raw.size()) < distinct && t < 600.0; t += 0.23) {
    if (!emulator.strip_present_at(t)) continue;
    const auto f = emulator.render_at(t);
    if (f.image.elemSize() != 1 || !f.image.isContinuous()) {
      std::fprintf(stderr, "bench_playback: %s: expected 8-bit frames\n", scenario_file.c_str());
      std::exit(2);
    }
    w.raw.emplace_back(f.image.data, f.image.data + f.image.total());
    idl::Frame frame;
    frame.width(static_cast<std::uint32_t>(f.image.cols));
    frame.height(static_cast<std::uint32_t>(f.image.rows));
    frame.step(static_cast<std::uint32_t>(f.image.cols));
    frame.bits_per_pixel(8);
    frame.pixel_format(idl::PixelFormat::MONO8);
    frame.encoding(idl::FrameEncoding::ZLIB);
    frame.exposure_us(200.0);
    frame.rate_hz(100.0);
    frame.source("emulator:" + load.scenario.name);
    std::vector<std::uint8_t> z;
    if (!fs::recording::encode_zlib(w.raw.back(), z)) std::exit(2);
    w.zlib.push_back(z);
    frame.pixels(std::move(z));
    encoded.push_back(std::move(frame));
  }
  fs::recording::McapWriter writer;
  if (!writer.open(path).ok()) {
    std::fprintf(stderr, "bench_playback: cannot write %s\n", path.c_str());
    std::exit(2);
  }
  const auto frames_ch = add_channel(writer, fs::dds::kFramesTopic);
  const auto speed_ch = add_channel(writer, fs::dds::kSpeedTopic);
  std::vector<std::uint8_t> cdr;
  for (int r = 0; r < repeat; ++r) {
    for (auto& frame : encoded) {
      const std::uint64_t n = w.frames;
      const std::int64_t stamp = 1'000'000'000 + static_cast<std::int64_t>(n) * 10'000'000;
      frame.seq(n);
      frame.stamp_ns(stamp);
      fs::dds::to_cdr<idl::FramePubSubType>(frame, cdr);
      writer.write(frames_ch, static_cast<std::uint32_t>(n), static_cast<std::uint64_t>(stamp) + 500'000,
                   static_cast<std::uint64_t>(stamp), cdr);
      idl::SpeedSample s;
      s.seq(n);
      s.stamp_ns(stamp + 2'000'000);
      s.speed_mps(2.0);
      s.valid(true);
      s.source("emulator");
      fs::dds::to_cdr<idl::SpeedSamplePubSubType>(s, cdr);
      writer.write(speed_ch, static_cast<std::uint32_t>(n), static_cast<std::uint64_t>(stamp) + 2'500'000,
                   static_cast<std::uint64_t>(stamp) + 2'000'000, cdr);
      ++w.frames;
      w.bytes += frame.height() * frame.step();
      w.encoded_bytes += frame.pixels().size();
    }
  }
  if (!writer.close().ok()) std::exit(2);
  return w;
}

/// Median time of a memcpy of one frame, microseconds.
double memcpy_us(const std::vector<std::uint8_t>& frame) {
  std::vector<std::uint8_t> dst(frame.size());
  std::vector<double> t;
  for (int i = 0; i < 200; ++i) {
    const auto start = Clock::now();
    std::memcpy(dst.data(), frame.data(), frame.size());
    asm volatile("" : : "r"(dst.data()) : "memory");
    t.push_back(seconds_since(start) * 1e6);
  }
  std::nth_element(t.begin(), t.begin() + 100, t.end());
  return t[100];
}

struct CountingSink : fs::dds::PlaybackSink {
  std::uint64_t frames = 0, speed = 0, checksum = 0;
  bool on_frame(const idl::Frame& f) override {
    ++frames;
    checksum += f.pixels()[f.pixels().size() / 2];
    return true;
  }
  bool on_speed(const idl::SpeedSample&) override {
    ++speed;
    return true;
  }
};

struct DdsSink : fs::dds::PlaybackSink {
  explicit DdsSink(fs::dds::Participant& p) : frames(p, fs::dds::kFramesTopic), speed(p, fs::dds::kSpeedTopic) {}
  bool on_frame(const idl::Frame& f) override { return frames.write(f); }
  bool on_speed(const idl::SpeedSample& s) override { return speed.write(s); }
  fs::dds::Writer<fs::dds::FrameTypeSupport> frames;
  fs::dds::Writer<idl::SpeedSamplePubSubType> speed;
};

/// --peer: receives frames, checks their sequence, answers each with a strip profile; prints
/// "received lost dropped cpu_seconds" (its CPU from the first frame to the last) when no frame
/// came for 3 s after the first.
int run_peer(int domain, const std::string& profiles) {
  fs::dds::ParticipantOptions o;
  o.domain = domain;
  o.profiles_file = profiles;
  o.name = "bench_playback_peer";
  std::string error;
  auto participant = fs::dds::Participant::create(o, &error);
  if (!participant) {
    std::fprintf(stderr, "bench_playback --peer: %s\n", error.c_str());
    return 1;
  }
  fs::dds::Reader<fs::dds::FrameTypeSupport> frames(*participant, fs::dds::kFramesTopic, 8);
  fs::dds::Writer<idl::StripProfilePubSubType> credits(*participant, fs::dds::kStripProfilesTopic);
  std::uint64_t received = 0, lost = 0, expected = 0;
  bool started = false;
  auto last = Clock::now();
  idl::StripProfile profile;
  double cpu_first = 0.0, cpu_last = 0.0;  // at the first and the last frame received
  while (true) {
    auto item = frames.pop_for(std::chrono::milliseconds(100));
    if (!item) {
      if (started && seconds_since(last) > 3.0) break;
      if (!started && seconds_since(last) > 120.0) break;
      continue;
    }
    const std::uint64_t seq = item->sample.seq();
    if (!started) cpu_first = cpu_seconds();
    cpu_last = cpu_seconds();
    if (started && seq > expected) lost += seq - expected;
    started = true;
    expected = seq + 1;
    ++received;
    last = Clock::now();
    profile.frame_seq(seq);
    profile.stamp_ns(item->sample.stamp_ns());
    credits.write(profile);
    frames.recycle(std::move(*item));
  }
  std::printf("%llu %llu %llu %.6f\n", static_cast<unsigned long long>(received), static_cast<unsigned long long>(lost),
              static_cast<unsigned long long>(frames.dropped()), cpu_last - cpu_first);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "bench_playback: RecordingPlayer at rate max on recordings of emulated 1280x1024 8-bit frames (demo, "
      "adverse_all): frames/s read and decoded, and read, decoded and published over Fast DDS to a reader in "
      "another process with flow control; time per frame as a ratio to a memcpy of the frame. JSON on stdout."};
  int distinct = 24, repeat = 20, domain = -1, peer_domain = -1, decode_threads = 2;
  std::string out, dir = "/tmp";
  std::string profiles = std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/fastdds/one_host.xml";
  app.add_option("--frames", distinct, "distinct frames rendered per scenario (default 24)")->check(CLI::Range(1, 1000));
  app.add_option("--repeat", repeat, "times they are written over in the recording (default 20)")
      ->check(CLI::Range(1, 1000));
  app.add_option("--dir", dir, "where the recordings are written (default /tmp)");
  app.add_option("--out", out, "also write the JSON to FILE");
  app.add_option("--dds-profiles", profiles, "Fast DDS XML profiles of both ends (default deploy/fastdds/one_host.xml)");
  app.add_option("--domain", domain, "DDS domain (default: 100 + pid % 100)");
  app.add_option("--decode-threads", decode_threads, "the player's decode threads (default 2)")
      ->check(CLI::Range(1, 16));
  app.add_option("--peer", peer_domain, "internal: run as the receiving peer on DOMAIN");
  CLI11_PARSE(app, argc, argv);
  if (peer_domain >= 0) return run_peer(peer_domain, profiles);
  if (domain < 0) domain = fs::testing::test_domain();

  json report;
  report["context"] = {{"date", std::chrono::duration_cast<std::chrono::seconds>(
                                    std::chrono::system_clock::now().time_since_epoch())
                                    .count()},
                       {"cpus", std::thread::hardware_concurrency()},
                       {"distinct_frames", distinct},
                       {"repeat", repeat},
                       {"flow_window", 2},
                       {"decode_threads", decode_threads}};
  {
    double load[3] = {0, 0, 0};
    if (getloadavg(load, 3) == 3) report["context"]["load_avg"] = {load[0], load[1], load[2]};
  }
  fs::dds::ParticipantOptions po;
  po.domain = domain;
  po.profiles_file = profiles;
  po.name = "bench_playback";
  std::string error;
  auto participant = fs::dds::Participant::create(po, &error);
  if (!participant) {
    std::fprintf(stderr, "bench_playback: %s\n", error.c_str());
    return 1;
  }
  for (const std::string scenario : {"demo", "adverse_all"}) {
    const std::string path = dir + "/bench_playback_" + scenario + ".mcap";
    const Written w = write_recording(std::string(FLATSIGHT_SOURCE_DIR_DEFAULT) + "/deploy/scenarios/" + scenario + ".yaml",
                                      path, distinct, repeat);
    json r;
    r["frames"] = w.frames;
    r["file_bytes"] = std::filesystem::file_size(path);
    r["compression_ratio"] = static_cast<double>(w.bytes) / static_cast<double>(w.encoded_bytes);
    const double copy_us = memcpy_us(w.raw.front());
    r["memcpy_us"] = copy_us;
    {  // zlib's inflate alone (decode_zlib), one thread: the floor of read+decode per core
      std::vector<std::uint8_t> inflated;
      const auto start = Clock::now();
      int n = 0;
      for (int k = 0; k < 3; ++k) {
        for (std::size_t i = 0; i < w.zlib.size(); ++i, ++n) {
          if (!fs::recording::decode_zlib(w.zlib[i], w.raw[i].size(), inflated) || inflated != w.raw[i]) std::exit(3);
        }
      }
      const double us = seconds_since(start) * 1e6 / n;
      r["inflate_only"] = {{"us_per_frame", us}, {"x_memcpy", us / copy_us}, {"frames_per_s_one_core", 1e6 / us}};
    }

    // read + decode (inflate), or read only (frames as stored), into a sink that only counts
    auto read = [&](bool inflate) -> json {
      fs::dds::PlaybackOptions o;
      o.max = true;
      o.decode_threads = decode_threads;
      o.inflate = inflate;
      fs::dds::RecordingPlayer player;
      if (!player.open(path, o).ok()) std::exit(1);
      CountingSink sink;
      const double cpu0 = cpu_seconds();
      const auto start = Clock::now();
      player.play(sink);
      const double s = seconds_since(start);
      const double cpu = cpu_seconds() - cpu0;
      const auto p = player.progress();
      const double n = static_cast<double>(sink.frames);
      return {{"frames", sink.frames},
              {"seconds", s},
              {"frames_per_s", n / s},
              {"us_per_frame", s * 1e6 / n},
              {"x_memcpy", s * 1e6 / n / copy_us},
              {"cpu_ms_per_frame", cpu * 1e3 / n},
              {"undecodable", p.frames_undecodable}};
    };
    r["read_decode"] = read(true);
    r["read_stored"] = read(false);
    // read + decode + publish (inflate) or read + publish as stored, flow control on the peer's
    // strip profiles
    auto publish = [&](bool inflate) -> json {
      fs::testing::Process peer({argv[0], "--peer", std::to_string(domain), "--dds-profiles", profiles});
      fs::dds::PlaybackOptions o;
      o.max = true;
      o.flow_window = 2;
      o.decode_threads = decode_threads;
      o.inflate = inflate;
      fs::dds::RecordingPlayer player;
      if (!player.open(path, o).ok()) std::exit(1);
      DdsSink sink(*participant);
      fs::dds::Reader<idl::StripProfilePubSubType> credits(*participant, fs::dds::kStripProfilesTopic, 64);
      if (!sink.frames.wait_for_readers(1, std::chrono::seconds(60)) ||
          !credits.wait_for_writers(1, std::chrono::seconds(60))) {
        std::fprintf(stderr, "bench_playback: the peer did not match: %s\n", peer.err().c_str());
        std::exit(1);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      std::atomic<bool> done{false};
      std::thread acks([&] {
        while (!done) {
          auto item = credits.pop_for(std::chrono::milliseconds(50));
          if (item) player.acknowledge(item->sample.frame_seq());
        }
      });
      const double cpu0 = cpu_seconds();
      const auto start = Clock::now();
      player.play(sink);
      const double s = seconds_since(start);
      const double cpu = cpu_seconds() - cpu0;
      done = true;
      acks.join();
      const auto p = player.progress();
      const int rc = peer.wait(30.0);
      unsigned long long received = 0, lost = 0, dropped = 0;
      double peer_cpu = 0.0;
      std::sscanf(peer.out().c_str(), "%llu %llu %llu %lf", &received, &lost, &dropped, &peer_cpu);
      const double n = static_cast<double>(p.frames);
      return {{"frames", p.frames},
              {"seconds", s},
              {"frames_per_s", n / s},
              {"us_per_frame", s * 1e6 / n},
              {"x_memcpy", s * 1e6 / n / copy_us},
              {"cpu_ms_per_frame", cpu * 1e3 / n},
              {"peer_cpu_ms_per_frame", received > 1 ? peer_cpu * 1e3 / static_cast<double>(received - 1) : 0.0},
              {"peer_exit", rc},
              {"peer_received", received},
              {"peer_lost_by_seq", lost},
              {"peer_queue_dropped", dropped},
              {"credit_timeouts", p.credit_timeouts},
              {"write_failures", p.sink_failures},
              {"undecodable", p.frames_undecodable},
              {"data_sharing", sink.frames.get()->get_qos().data_sharing().kind() !=
                                   eprosima::fastdds::dds::DataSharingKind::OFF}};
    };
    r["read_decode_publish"] = publish(true);
    r["read_publish_stored"] = publish(false);
    std::filesystem::remove(path);
    report["scenarios"][scenario] = r;
  }
  const std::string text = report.dump(2);
  std::printf("%s\n", text.c_str());
  if (!out.empty()) {
    FILE* f = std::fopen(out.c_str(), "w");
    if (f != nullptr) {
      std::fprintf(f, "%s\n", text.c_str());
      std::fclose(f);
    }
  }
  return 0;
}
