// The recorder's core without DDS: samples in as CDR bytes, MCAP files out. The samples are made
// with the IDL type support (to_cdr), as the service's shell makes them; no participant is created.
#include <catch2/catch.hpp>

#include <flatsight/idl/FramePubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <thread>

#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/topic_types.hpp"
#include "flatsight/recorder/config.hpp"
#include "flatsight/recorder/frame_cdr.hpp"
#include "flatsight/recorder/recorder.hpp"
#include "flatsight/recording/frame_codec.hpp"
#include "flatsight/recording/mcap_reader.hpp"

namespace fs = flatsight;
namespace rec = flatsight::recorder;
namespace fsys = std::filesystem;
using namespace std::chrono_literals;

namespace {

constexpr const char* kFrames = "flatsight/frames";
constexpr const char* kSpeed = "flatsight/speed";

fs::idl::Frame make_frame(std::uint64_t seq, std::uint32_t width = 320, std::uint32_t height = 240,
                          const std::string& source = "emulator") {
  fs::idl::Frame f;
  f.seq(seq);
  f.stamp_ns(1000000 + static_cast<std::int64_t>(seq) * 2500000);
  f.width(width);
  f.height(height);
  f.step(width);
  f.bits_per_pixel(8);
  f.pixel_format(fs::idl::PixelFormat::MONO8);
  f.encoding(fs::idl::FrameEncoding::RAW);
  f.exposure_us(200.0);
  f.rate_hz(400.0);
  f.source(source);
  std::vector<std::uint8_t> px(static_cast<std::size_t>(width) * height);
  std::uint32_t noise = static_cast<std::uint32_t>(seq * 2654435761u + 7u);
  for (std::uint32_t y = 0; y < height; ++y) {
    for (std::uint32_t x = 0; x < width; ++x) {
      noise = noise * 1664525u + 1013904223u;
      const bool stripe = y == (x / 5 + seq) % height;
      px[static_cast<std::size_t>(y) * width + x] = static_cast<std::uint8_t>((stripe ? 220 : 20) + ((noise >> 27) & 7));
    }
  }
  f.pixels(std::move(px));
  return f;
}

std::vector<std::uint8_t> cdr_of(const fs::idl::Frame& f) {
  std::vector<std::uint8_t> out;
  REQUIRE(fs::dds::to_cdr<fs::idl::FramePubSubType>(f, out));
  return out;
}

std::vector<std::uint8_t> speed_cdr(std::uint64_t seq, double speed) {
  fs::idl::SpeedSample s;
  s.seq(seq);
  s.stamp_ns(static_cast<std::int64_t>(seq) * 20000000);
  s.speed_mps(speed);
  s.valid(true);
  s.source("emulator");
  std::vector<std::uint8_t> out;
  REQUIRE(fs::dds::to_cdr<fs::idl::SpeedSamplePubSubType>(s, out));
  return out;
}

rec::RecorderOptions options_in(const std::string& dir) {
  rec::RecorderOptions o;
  o.recordings_dir = dir;
  for (const auto& t : fs::dds::topic_types()) {
    o.known_topics[std::string(t.topic)] = {std::string(t.type_name), std::string(fs::dds::idl_text(t.idl_file))};
  }
  o.min_free_bytes = 0;
  o.writer.chunk_size_bytes = 256 * 1024;
  o.software_version = "test";
  o.host = "testhost";
  return o;
}

std::string temp_dir_in(const fsys::path& parent, const std::string& name) {
  const fsys::path p = parent / ("flatsight_rec_" + name + "_" + std::to_string(getpid()));
  fsys::remove_all(p);
  fsys::create_directories(p);
  return p.string();
}

std::string temp_dir(const std::string& name) { return temp_dir_in(fsys::temp_directory_path(), name); }

std::vector<std::string> mcap_files(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fsys::directory_iterator(dir)) {
    if (e.path().extension() == ".mcap") out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

rec::Status run(rec::Recorder& r, rec::Command c) {
  const auto id = c.id;
  r.command(std::move(c));
  REQUIRE(r.wait_answered(id, 10s));
  return r.status();
}

rec::Command start(std::uint64_t id, const std::string& name = "", const std::string& file = "") {
  rec::Command c;
  c.id = id;
  c.action = rec::Action::start;
  c.name = name;
  c.file = file;
  c.origin = "test";
  return c;
}

rec::Command simple(std::uint64_t id, rec::Action a) {
  rec::Command c;
  c.id = id;
  c.action = a;
  c.origin = "test";
  return c;
}

struct ReadBack {
  fs::recording::McapStatus status;
  std::vector<fs::idl::Frame> frames;  // decoded to RAW
  std::vector<std::uint64_t> frame_log_ns;
  std::vector<std::uint32_t> frame_sequences;
  std::vector<std::uint8_t> frame_encodings;
  std::size_t speed = 0;
  std::vector<std::uint64_t> log_ns;  // every message
  std::vector<fs::recording::McapMetadata> metadata;
  std::map<std::string, std::string> schema_of_topic;
};

ReadBack read_back(const std::string& path) {
  ReadBack out;
  fs::recording::McapReader reader;
  out.status = reader.open(path);
  out.metadata = reader.metadata();
  for (const auto& [id, ch] : reader.channels()) {
    out.schema_of_topic[ch.topic] = reader.schemas().at(ch.schema_id).name;
  }
  reader.for_each_message([&](const fs::recording::McapMessageView& m) {
    out.log_ns.push_back(m.log_time_ns);
    const std::string& topic = reader.channels().at(m.channel_id).topic;
    if (topic == kFrames) {
      fs::idl::Frame f;
      REQUIRE(fs::dds::from_cdr<fs::idl::FramePubSubType>(m.data, f));
      out.frame_encodings.push_back(static_cast<std::uint8_t>(f.encoding()));
      if (f.encoding() == fs::idl::FrameEncoding::ZLIB) {
        std::vector<std::uint8_t> raw;
        std::string error;
        REQUIRE(fs::recording::decode_zlib(f.pixels(), static_cast<std::size_t>(f.height()) * f.step(), raw, &error));
        f.pixels(std::move(raw));
        f.encoding(fs::idl::FrameEncoding::RAW);
      }
      out.frames.push_back(std::move(f));
      out.frame_log_ns.push_back(m.log_time_ns);
      out.frame_sequences.push_back(m.sequence);
    } else if (topic == kSpeed) {
      ++out.speed;
    }
  });
  return out;
}

const fs::recording::McapMetadata* find_metadata(const ReadBack& r, const std::string& name) {
  for (const auto& m : r.metadata) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

}  // namespace

TEST_CASE("a Frame's CDR layout read without the type support matches Fast DDS's serialisation", "[recorder]") {
  for (const std::string& source : std::vector<std::string>{"", "a", "ab", "abc", "abcd", "emulator", "aravis:Fake_1"}) {
    auto frame = make_frame(3, 33, 7, source);
    frame.row_offset(static_cast<std::uint32_t>(100 + source.size()));  // after the pixels
    const auto cdr = cdr_of(frame);
    rec::FrameLayout layout;
    std::string error;
    REQUIRE(rec::parse_frame_cdr(cdr, layout, &error));
    CHECK(layout.width == 33);
    CHECK(layout.height == 7);
    CHECK(layout.step == 33);
    CHECK(layout.encoding == rec::kFrameEncodingRaw);
    CHECK(layout.row_offset == frame.row_offset());
    REQUIRE(layout.pixels_size == frame.pixels().size());
    CHECK(std::equal(frame.pixels().begin(), frame.pixels().end(), cdr.begin() + static_cast<long>(layout.pixels_offset)));

    std::vector<std::uint8_t> z, out;
    REQUIRE(fs::recording::encode_zlib(frame.pixels(), z));
    rec::rewrite_frame_cdr(cdr, layout, z, rec::kFrameEncodingZlib, out);
    fs::idl::Frame back;
    REQUIRE(fs::dds::from_cdr<fs::idl::FramePubSubType>(out, back));
    CHECK(back.encoding() == fs::idl::FrameEncoding::ZLIB);
    CHECK(back.pixels() == z);
    CHECK(back.source() == source);
    CHECK(back.seq() == frame.seq());
    CHECK(back.stamp_ns() == frame.stamp_ns());
    CHECK(back.exposure_us() == frame.exposure_us());
    CHECK(back.row_offset() == frame.row_offset());
  }
  rec::FrameLayout layout;
  std::string error;
  auto cdr = cdr_of(make_frame(1, 16, 4));
  cdr.resize(cdr.size() - 10);
  CHECK_FALSE(rec::parse_frame_cdr(cdr, layout, &error));
  CHECK(error.find("pixels run past its end") != std::string::npos);
  const std::vector<std::uint8_t> foreign = {0, 3, 0, 0, 1, 2, 3};
  CHECK_FALSE(rec::parse_frame_cdr(foreign, layout, &error));
}

TEST_CASE("a recording holds every frame bit-exact as a zlib stream, with the channels and metadata of the file conventions",
          "[recorder]") {
  const std::string dir = temp_dir("roundtrip");
  auto o = options_in(dir);
  o.calibration_file = dir + "/calibration.yaml";
  std::ofstream(o.calibration_file) << "camera: {fx: 1}\n";
  o.config_files["acquisition"] = dir + "/acquisition.yaml";
  std::ofstream(o.config_files["acquisition"]) << "camera: {source: emulator}\n";
  std::vector<fs::idl::Frame> sent;
  std::string path;
  {
    rec::Recorder r(o);
    auto s = run(r, start(7, "coil 4711/night"));
    REQUIRE_FALSE(s.command_refused);
    REQUIRE(s.state == rec::State::recording);
    path = s.file;
    CHECK(fsys::path(path).parent_path() == fsys::path(dir));
    CHECK(fsys::path(path).filename().string().rfind("coil_4711_night_", 0) == 0);
    for (std::uint64_t i = 0; i < 30; ++i) {
      sent.push_back(make_frame(i));
      r.submit(kFrames, cdr_of(sent.back()), 1000 + static_cast<std::int64_t>(i), sent.back().stamp_ns());
      r.submit(kSpeed, speed_cdr(i, 1.5), 1000 + static_cast<std::int64_t>(i), 0);
      std::this_thread::sleep_for(2ms);  // the workers keep up: every frame compressed
    }
    s = run(r, simple(8, rec::Action::stop));
    CHECK(s.state == rec::State::idle);
    CHECK(s.frames == 30);
    CHECK(s.messages == 60);
    CHECK(s.frames_zlib == 30);
    CHECK(s.frames_raw == 0);
    CHECK(s.dropped == 0);
    CHECK(s.compression_ratio > 1.2);
  }
  const auto back = read_back(path);
  REQUIRE(back.status.ok());
  REQUIRE(back.frames.size() == 30);
  CHECK(back.speed == 30);
  for (std::size_t i = 0; i < 30; ++i) {
    CHECK((back.frames[i].pixels() == sent[i].pixels()));
    CHECK(back.frames[i].seq() == sent[i].seq());
    CHECK(back.frame_sequences[i] == i);
    CHECK(back.frame_encodings[i] == static_cast<std::uint8_t>(fs::idl::FrameEncoding::ZLIB));
  }
  CHECK(back.schema_of_topic.at(kFrames) == "flatsight::idl::Frame");
  CHECK(back.schema_of_topic.at(kSpeed) == "flatsight::idl::SpeedSample");
  const auto* m = find_metadata(back, "flatsight.recording");
  REQUIRE(m != nullptr);
  CHECK(m->entries.at("reason") == "command");
  CHECK(m->entries.at("started_by") == "test");
  CHECK(m->entries.at("command_id") == "7");
  CHECK(m->entries.at("name") == "coil 4711/night");
  CHECK(m->entries.at("topics") == "flatsight/frames,flatsight/speed");
  CHECK(m->entries.at("host") == "testhost");
  CHECK(m->entries.at("software_version") == "test");
  CHECK(m->entries.count("started_utc") == 1);
  const auto* cal = find_metadata(back, "flatsight.calibration");
  REQUIRE(cal != nullptr);
  CHECK(cal->entries.at("text") == "camera: {fx: 1}\n");
  const auto* acq = find_metadata(back, "flatsight.config.acquisition");
  REQUIRE(acq != nullptr);
  CHECK(acq->entries.at("text") == "camera: {source: emulator}\n");
  fsys::remove_all(dir);
}

TEST_CASE("frames the compression cannot keep up with are stored RAW, in order, and counted", "[recorder]") {
  const std::string dir = temp_dir("raw");
  auto o = options_in(dir);
  o.workers = 1;
  o.compress_backlog = 1;
  std::vector<fs::idl::Frame> sent;
  std::string path;
  {
    rec::Recorder r(o);
    path = run(r, start(1, "burst")).file;
    for (std::uint64_t i = 0; i < 40; ++i) sent.push_back(make_frame(i, 640, 480));
    for (std::uint64_t i = 0; i < 40; ++i) r.submit(kFrames, cdr_of(sent[i]), static_cast<std::int64_t>(i), 0);
    const auto s = run(r, simple(2, rec::Action::stop));
    CHECK(s.dropped == 0);
    CHECK(s.frames == 40);
    CHECK(s.frames_raw > 0);
    CHECK(s.frames_zlib > 0);
    CHECK(s.frames_raw + s.frames_zlib == 40);
  }
  const auto back = read_back(path);
  REQUIRE(back.status.ok());
  REQUIRE(back.frames.size() == 40);
  std::set<std::uint8_t> encodings(back.frame_encodings.begin(), back.frame_encodings.end());
  CHECK(encodings.size() == 2);
  for (std::size_t i = 0; i < 40; ++i) {
    CHECK(back.frames[i].seq() == i);  // submission order, whichever way each frame went
    CHECK((back.frames[i].pixels() == sent[i].pixels()));
  }
  fsys::remove_all(dir);
}

TEST_CASE("a frame still to compress when the writer's queue is half full is stored RAW, not dropped", "[recorder]") {
  // One worker compressing noisy 1280 x 1024 frames at igzip level 3 (several ms each) while they arrive
  // at 400 frames/s, the backlog never full: without the writer taking frames back from the
  // compression, the queue fills behind the frame being compressed and frames are dropped.
  // The file goes to memory where there is a tmpfs: the test is of the take-back, not of the disk,
  // and beside other tests the writer's disk writes of RAW frames (520 MB/s) fell behind and
  // filled the queue (a frame dropped, 2026-12-25); the queue of 200 gives the writer 0.5 s.
  const std::string dir = fsys::is_directory("/dev/shm") ? temp_dir_in("/dev/shm", "taken_back") : temp_dir("taken_back");
  auto o = options_in(dir);
  o.workers = 1;
  o.zlib_level = 3;  // the slowest: 7 to 15 ms a frame here
  o.compress_backlog = 4096;
  o.queue_items = 200;
  o.writer.chunk_size_bytes = 4u << 20;
  std::vector<fs::idl::Frame> distinct;
  std::uint32_t noise = 12345;
  for (int k = 0; k < 8; ++k) {
    auto f = make_frame(static_cast<std::uint64_t>(k), 1280, 1024);
    for (auto& p : f.pixels()) {
      noise = noise * 1664525u + 1013904223u;
      p = static_cast<std::uint8_t>(p + (noise >> 28));  // noisier than make_frame's
    }
    distinct.push_back(std::move(f));
  }
  constexpr int kFrames400 = 400;
  std::string path;
  rec::Status s;
  {
    rec::Recorder r(o);
    path = run(r, start(1, "taken_back")).file;
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < kFrames400; ++i) {
      std::this_thread::sleep_until(t0 + std::chrono::microseconds(2500 * i));
      auto& f = distinct[static_cast<std::size_t>(i) % distinct.size()];
      f.seq(static_cast<std::uint64_t>(i));
      r.submit(kFrames, cdr_of(f), i, 0);
    }
    s = run(r, simple(2, rec::Action::stop));
  }
  INFO("taken back " << s.frames_raw_taken << ", raw " << s.frames_raw << ", zlib " << s.frames_zlib);
  CHECK(s.dropped == 0);
  CHECK(s.frames == kFrames400);
  CHECK(s.frames_raw_taken > 0);
  CHECK(s.frames_raw + s.frames_zlib == kFrames400);
  const auto back = read_back(path);
  REQUIRE(back.status.ok());
  REQUIRE(back.frames.size() == kFrames400);
  for (std::size_t i = 0; i < back.frames.size(); ++i) {
    CHECK(back.frames[i].seq() == i);
    CHECK((back.frames[i].pixels() == distinct[i % distinct.size()].pixels()));
  }
  fsys::remove_all(dir);
}

TEST_CASE("samples beyond the queue's bound are dropped and counted, the others written", "[recorder]") {
  const std::string dir = temp_dir("drop");
  auto o = options_in(dir);
  o.workers = 1;
  o.compress_backlog = 64;
  o.queue_items = 4;
  std::string path;
  rec::Status s;
  {
    rec::Recorder r(o);
    path = run(r, start(1, "drops")).file;
    // Serialised first, handed over at once: faster than even RAW writing (frames taken back from
    // the compression) can take them.
    std::vector<std::vector<std::uint8_t>> cdrs;
    for (std::uint64_t i = 0; i < 60; ++i) cdrs.push_back(cdr_of(make_frame(i, 640, 480)));
    for (std::uint64_t i = 0; i < 60; ++i) r.submit(kFrames, std::move(cdrs[i]), static_cast<std::int64_t>(i), 0);
    s = run(r, simple(2, rec::Action::stop));
  }
  CHECK(s.dropped > 0);
  CHECK(s.frames + s.dropped == 60);
  const auto back = read_back(path);
  REQUIRE(back.status.ok());
  CHECK(back.frames.size() == s.frames);
  fsys::remove_all(dir);
}

TEST_CASE("the pre-trigger buffer puts the last N seconds before the start at the head of the file", "[recorder]") {
  const std::string dir = temp_dir("pretrigger");
  auto o = options_in(dir);
  o.pre_trigger_s = 2.0;
  o.queue_items = 4096;  // 500 samples at once: none dropped, whatever the machine's load
  std::string path;
  const std::int64_t t0 = 1'700'000'000'000'000'000;
  const std::int64_t step = 10'000'000;  // 10 ms
  {
    rec::Recorder r(o);
    // 5 s of samples while idle: only the last 2 s are kept.
    for (int i = 0; i < 500; ++i) {
      r.submit(kSpeed, speed_cdr(static_cast<std::uint64_t>(i), 1.0), t0 + i * step, 0);
      if (i % 50 == 0) r.submit(kFrames, cdr_of(make_frame(static_cast<std::uint64_t>(i))), t0 + i * step, 0);
    }
    r.submit(kFrames, cdr_of(make_frame(999)), t0 + 499 * step, 0);
    for (int k = 0; k < 200 && r.status().pre_trigger_s < 1.9; ++k) std::this_thread::sleep_for(10ms);
    CHECK(r.status().pre_trigger_s == Approx(2.0).margin(0.011));
    auto s = run(r, start(1, "defect"));
    path = s.file;
    for (int i = 500; i < 510; ++i) r.submit(kSpeed, speed_cdr(static_cast<std::uint64_t>(i), 1.0), t0 + i * step, 0);
    CHECK(run(r, simple(2, rec::Action::stop)).dropped == 0);
  }
  const auto back = read_back(path);
  REQUIRE(back.status.ok());
  REQUIRE(!back.log_ns.empty());
  const std::int64_t start_ns = t0 + 499 * step;
  const auto first = static_cast<std::int64_t>(*std::min_element(back.log_ns.begin(), back.log_ns.end()));
  CHECK(start_ns - first >= 2'000'000'000 - step);  // the file begins >= N s before the start (to a sample)
  CHECK(start_ns - first <= 2'000'000'000);         // and no earlier than the window
  CHECK(back.speed == 201 + 10);
  // Frames of the window: 300, 350, 400, 450 and the last one.
  REQUIRE(back.frames.size() == 5);
  CHECK(back.frames.front().seq() == 300);
  CHECK(std::is_sorted(back.log_ns.begin(), back.log_ns.end()));
  fsys::remove_all(dir);
}

TEST_CASE("a start naming a path outside the recordings directory, an unknown topic or command is refused and writes nothing",
          "[recorder]") {
  const std::string dir = temp_dir("refuse");
  const std::string outside = temp_dir("refuse_outside");
  auto o = options_in(dir);
  rec::Recorder r(o);
  std::uint64_t id = 0;
  for (const std::string& file : std::vector<std::string>{"../escape.mcap", outside + "/abs.mcap", "sub/x.mcap", ".hidden.mcap", "a b.mcap",
                                 "/etc/passwd", dir + "/../escape2.mcap"}) {
    const auto s = run(r, start(++id, "", file));
    INFO(file << ": " << s.message);
    CHECK(s.command_refused);
    CHECK(s.state == rec::State::idle);
    CHECK(!s.message.empty());
  }
  auto c = start(++id);
  c.topics = {"flatsight/frames", "flatsight/nonsense"};
  auto s = run(r, c);
  CHECK(s.command_refused);
  CHECK(s.message.find("unknown topic 'flatsight/nonsense'") != std::string::npos);
  s = run(r, simple(++id, rec::Action::unknown));
  CHECK(s.command_refused);
  CHECK(s.message == "unknown command");
  CHECK(mcap_files(dir).empty());
  CHECK(mcap_files(outside).empty());
  CHECK_FALSE(fsys::exists(fsys::path(dir).parent_path() / "escape.mcap"));
  // An absolute path inside the directory is fine, and an existing file is never overwritten.
  s = run(r, start(++id, "", dir + "/inside.mcap"));
  CHECK_FALSE(s.command_refused);
  CHECK(s.file == dir + "/inside.mcap");
  run(r, simple(++id, rec::Action::stop));
  s = run(r, start(++id, "", "inside"));
  CHECK(s.command_refused);
  CHECK(s.message.find("exists already") != std::string::npos);
  // Below the minimum free space nothing starts.
  fsys::remove_all(dir);
  fsys::remove_all(outside);
}

TEST_CASE("a start with less free disk than min_free is refused", "[recorder]") {
  const std::string dir = temp_dir("minfree");
  auto o = options_in(dir);
  o.min_free_bytes = ~0ull >> 2;
  rec::Recorder r(o);
  const auto s = run(r, start(1, "x"));
  CHECK(s.command_refused);
  CHECK(s.message.find("below min_free") != std::string::npos);
  CHECK(mcap_files(dir).empty());
  fsys::remove_all(dir);
}

TEST_CASE("rotation by size and split make parts, each a whole file, with every sample in one of them", "[recorder]") {
  const std::string dir = temp_dir("rotate");
  auto o = options_in(dir);
  o.rotate_bytes = 600 * 1024;
  o.writer.chunk_size_bytes = 64 * 1024;
  {
    rec::Recorder r(o);
    run(r, start(1, "rot"));
    for (std::uint64_t i = 0; i < 40; ++i) {
      r.submit(kFrames, cdr_of(make_frame(i)), static_cast<std::int64_t>(i), 0);
      std::this_thread::sleep_for(1ms);
    }
    const auto before = r.status().part;
    auto s = run(r, simple(2, rec::Action::split));
    CHECK_FALSE(s.command_refused);
    CHECK(s.part == before + 1);
    for (std::uint64_t i = 40; i < 50; ++i) r.submit(kFrames, cdr_of(make_frame(i)), static_cast<std::int64_t>(i), 0);
    run(r, simple(3, rec::Action::stop));
    s = run(r, simple(4, rec::Action::split));
    CHECK(s.command_refused);  // nothing to split
  }
  const auto files = mcap_files(dir);
  REQUIRE(files.size() >= 3);
  std::vector<std::uint64_t> seqs;
  for (const auto& f : files) {
    if (f.find("_part") == std::string::npos) CHECK(f.find("rot_") != std::string::npos);
    const auto back = read_back(f);
    CHECK(back.status.ok());
    CHECK(fsys::file_size(f) < o.rotate_bytes + 200 * 1024);
    for (const auto& fr : back.frames) seqs.push_back(fr.seq());
  }
  std::sort(seqs.begin(), seqs.end());
  REQUIRE(seqs.size() == 50);
  for (std::uint64_t i = 0; i < 50; ++i) CHECK(seqs[i] == i);
  fsys::remove_all(dir);
}

TEST_CASE("the quota deletes the oldest recordings, never the one being written", "[recorder]") {
  const std::string dir = temp_dir("quota");
  for (int i = 0; i < 4; ++i) {
    const std::string p = dir + "/old" + std::to_string(i) + ".mcap";
    std::ofstream(p) << std::string(300 * 1024, 'x');
    fsys::last_write_time(p, fsys::file_time_type::clock::now() - std::chrono::hours(10 - i));
  }
  std::ofstream(dir + "/notes.txt") << std::string(900 * 1024, 'y');  // not a recording: never touched
  auto o = options_in(dir);
  o.quota_bytes = 1000 * 1024;
  {
    rec::Recorder r(o);
    run(r, start(1, "new"));
    for (std::uint64_t i = 0; i < 4; ++i) r.submit(kFrames, cdr_of(make_frame(i)), static_cast<std::int64_t>(i), 0);
    const auto s = run(r, simple(2, rec::Action::stop));
    CHECK(s.quota_deleted >= 1);
  }
  CHECK_FALSE(fsys::exists(dir + "/old0.mcap"));
  CHECK(fsys::exists(dir + "/old3.mcap"));
  CHECK(fsys::exists(dir + "/notes.txt"));
  std::uint64_t total = 0;
  bool newest = false;
  for (const auto& f : mcap_files(dir)) {
    total += fsys::file_size(f);
    newest = newest || f.find("new_") != std::string::npos;
  }
  CHECK(newest);
  CHECK(total <= o.quota_bytes);
  fsys::remove_all(dir);
}

TEST_CASE("per-strip mode writes one file per strip, named by its id, with its strip record", "[recorder]") {
  const std::string dir = temp_dir("perstrip");
  auto o = options_in(dir);
  o.mode = rec::Mode::per_strip;
  {
    rec::Recorder r(o);
    r.strip_data("COIL-1", 1250.0, 2.5);
    r.strip_event(true, "COIL-1", 0.0);
    for (std::uint64_t i = 0; i < 5; ++i) r.submit(kFrames, cdr_of(make_frame(i)), static_cast<std::int64_t>(i), 0);
    r.strip_event(false, "COIL-1", 12.5);
    for (std::uint64_t i = 5; i < 8; ++i) r.submit(kFrames, cdr_of(make_frame(i)), static_cast<std::int64_t>(i), 0);  // between strips
    r.strip_event(true, "COIL/2", 0.0);
    for (std::uint64_t i = 8; i < 10; ++i) r.submit(kFrames, cdr_of(make_frame(i)), static_cast<std::int64_t>(i), 0);
    r.strip_event(false, "COIL/2", 3.0);
    const auto s = run(r, simple(1, rec::Action::query));
    CHECK(s.files == 2);
    CHECK(s.mode == "per-strip");
  }
  const auto files = mcap_files(dir);
  REQUIRE(files.size() == 2);
  CHECK(fsys::path(files[0]).filename().string().rfind("COIL-1_", 0) == 0);
  CHECK(fsys::path(files[1]).filename().string().rfind("COIL_2_", 0) == 0);
  const auto first = read_back(files[0]);
  REQUIRE(first.status.ok());
  // Samples submitted before the head event are not in the file; those before the tail are.
  CHECK(first.frames.size() == 5);
  const auto* strip = find_metadata(first, "flatsight.strip");
  REQUIRE(strip != nullptr);
  CHECK(strip->entries.at("strip_id") == "COIL-1");
  CHECK(strip->entries.at("width_mm") == "1250");
  CHECK(strip->entries.at("thickness_mm") == "2.5");
  CHECK(find_metadata(first, "flatsight.recording")->entries.at("reason") == "per-strip");
  CHECK(read_back(files[1]).frames.size() == 2);
  fsys::remove_all(dir);
}

TEST_CASE("the configuration is read with its defaults and its errors name the file and the key", "[recorder]") {
  const std::string dir = temp_dir("config");
  const std::vector<std::string> topics = {"flatsight/frames", "flatsight/speed", "flatsight/strip_events"};
  rec::RecorderConfig c;
  std::vector<std::string> errors;
  REQUIRE(rec::load_config("", topics, c, &errors));
  CHECK(c.recorder.workers == 2);
  CHECK(c.recorder.topics == std::vector<std::string>{"flatsight/frames", "flatsight/speed"});
  const std::string good = dir + "/recorder.yaml";
  std::ofstream(good) << "recordings_dir: rec\nmode: per-strip\npre_trigger_s: 10\ntopics: [flatsight/frames]\n"
                         "compression: {workers: 1, level: 2}\nfile: {chunk_size_kb: 1024, fsync: every_chunk}\n"
                         "calibration: cal.yaml\nconfigs: {acquisition: acquisition.yaml}\n"
                         "playback: {flow_window: 3, frames: stored}\n";
  CHECK_FALSE(c.playback_frames_stored);  // the default: frames inflated, published RAW
  REQUIRE(rec::load_config(good, topics, c, &errors));
  CHECK(c.playback_flow_window == 3);
  CHECK(c.playback_frames_stored);
  CHECK(c.recorder.recordings_dir == dir + "/rec");
  CHECK(c.recorder.mode == rec::Mode::per_strip);
  CHECK(c.recorder.pre_trigger_s == 10.0);
  CHECK(c.recorder.writer.fsync == fs::recording::FsyncPolicy::every_chunk);
  CHECK(c.recorder.writer.chunk_size_bytes == 1024 * 1024);
  CHECK(c.recorder.config_files.at("acquisition") == dir + "/acquisition.yaml");
  const std::string bad = dir + "/bad.yaml";
  std::ofstream(bad) << "mode: sometimes\ntopics: [flatsight/nope]\ncompression: {workers: 0}\nfsync: always\n"
                        "playback: {frames: inflated}\n";
  CHECK_FALSE(rec::load_config(bad, topics, c, &errors));
  REQUIRE(errors.size() == 5);
  for (const auto& e : errors) CHECK(e.find(bad) != std::string::npos);
  INFO(errors[0] << "\n" << errors[1] << "\n" << errors[2] << "\n" << errors[3]);
  CHECK(std::count_if(errors.begin(), errors.end(), [](const std::string& e) { return e.find("mode") != std::string::npos; }) == 1);
  CHECK(std::count_if(errors.begin(), errors.end(), [](const std::string& e) { return e.find("fsync") != std::string::npos; }) == 1);
  CHECK(std::count_if(errors.begin(), errors.end(), [](const std::string& e) {
          return e.find("'playback.frames'") != std::string::npos && e.find("inflated") != std::string::npos;
        }) == 1);
  fsys::remove_all(dir);
}
