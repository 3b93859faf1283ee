// RecordingPlayer: a recording written as the recorder writes it, played back into a sink.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <flatsight/idl/Frame.h>
#include <flatsight/idl/SpeedSample.h>

#include "flatsight/dds/recording_player.hpp"
#include "recording_files.hpp"

namespace fs = std::filesystem;
namespace idl = flatsight::idl;
using flatsight::dds::PlaybackOptions;
using flatsight::dds::PlaybackSink;
using flatsight::dds::RecordingPlayer;
using flatsight::testing::make_test_frame;
using flatsight::testing::make_test_speed;
using flatsight::testing::RecordingFile;
using Clock = std::chrono::steady_clock;

namespace {

std::string temp_path(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("flatsight_player_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return (dir / name).string();
}

/// Everything delivered, with the time it arrived.
struct Collector : PlaybackSink {
  struct Item {
    char kind;  // 'f' or 's'
    idl::Frame frame;
    idl::SpeedSample speed;
    Clock::time_point at;
  };
  std::vector<Item> items;
  std::function<void(Collector&)> after_each;
  bool on_frame(const idl::Frame& f) override {
    items.push_back({'f', f, {}, Clock::now()});
    if (after_each) after_each(*this);
    return true;
  }
  bool on_speed(const idl::SpeedSample& s) override {
    items.push_back({'s', {}, s, Clock::now()});
    if (after_each) after_each(*this);
    return true;
  }
  std::size_t frames() const {
    std::size_t n = 0;
    for (const auto& i : items) n += i.kind == 'f';
    return n;
  }
};

/// A recording of `frames` frames `period_ms` apart, each followed by one speed sample 3 ms
/// later (what the recorder receives from acquisition), and the frames as written (RAW).
struct Written {
  std::string path;
  std::vector<idl::Frame> frames;
  std::vector<idl::SpeedSample> speeds;
  std::string order;  // 'f' and 's' in file order
};

Written write_recording(const std::string& name, int frames, int period_ms, std::uint64_t chunk_bytes = 1u << 20,
                        const std::function<bool(int)>& raw_frame = {}) {
  Written w;
  w.path = temp_path(name);
  RecordingFile file;
  REQUIRE(file.open(w.path, chunk_bytes));
  const std::int64_t t0 = 5'000'000'000;  // a monotonic time of the recording host
  const std::uint64_t wall0 = 1'800'000'000'000'000'000ull;
  for (int i = 0; i < frames; ++i) {
    const std::int64_t stamp = t0 + static_cast<std::int64_t>(i) * period_ms * 1'000'000;
    const idl::Frame f = make_test_frame(static_cast<std::uint64_t>(100 + i), stamp);
    REQUIRE(file.frame(f, wall0 + static_cast<std::uint64_t>(stamp - t0) + 900'000, !raw_frame || !raw_frame(i)));
    w.frames.push_back(f);
    w.order += 'f';
    const idl::SpeedSample s = make_test_speed(static_cast<std::uint64_t>(7 + i), stamp + 3'000'000, 1.5 + 0.01 * i,
                                               i % 5 != 4);
    REQUIRE(file.speed(s, wall0 + static_cast<std::uint64_t>(stamp - t0) + 3'200'000));
    w.speeds.push_back(s);
    w.order += 's';
  }
  REQUIRE(file.close());
  return w;
}

PlaybackOptions max_options() {
  PlaybackOptions o;
  o.max = true;
  return o;
}

}  // namespace

TEST_CASE("playback delivers every frame and speed sample in file order, frames decoded to the RAW pixels",
          "[playback]") {
  const Written w = write_recording("order.mcap", 12, 20, 1u << 20, [](int i) { return i == 5; });
  RecordingPlayer player;
  REQUIRE(player.open(w.path, max_options()).message == "");
  CHECK(player.warning().empty());
  CHECK(player.message_count("flatsight/frames") == 12);
  CHECK(player.message_count("flatsight/speed") == 12);
  Collector sink;
  REQUIRE(player.play(sink).ok());
  REQUIRE(sink.items.size() == w.order.size());
  std::size_t fi = 0, si = 0;
  for (std::size_t i = 0; i < sink.items.size(); ++i) {
    const auto& item = sink.items[i];
    REQUIRE(item.kind == w.order[i]);
    if (item.kind == 'f') {
      idl::Frame expected = w.frames[fi++];
      expected.source("recording");  // the one field playback changes in the first pass
      CHECK(item.frame.encoding() == idl::FrameEncoding::RAW);
      CHECK(item.frame == expected);  // seq, stamp, sizes, exposure, rate, pixels bit for bit
    } else {
      idl::SpeedSample expected = w.speeds[si++];
      expected.source("recording");
      CHECK(item.speed == expected);
    }
  }
  const auto p = player.progress();
  CHECK(p.frames == 12);
  CHECK(p.speed_samples == 12);
  CHECK(p.messages == 24);
  CHECK(p.frames_undecodable == 0);
  CHECK(p.finished);
  CHECK_FALSE(p.stopped);
  CHECK(p.passes == 1);
  CHECK(p.duration_ns == 11u * 20'000'000u + 2'300'000u);
  CHECK(p.position_ns == p.duration_ns);
}

TEST_CASE("an empty source option keeps the recorded source names", "[playback]") {
  const Written w = write_recording("source.mcap", 2, 20);
  PlaybackOptions o = max_options();
  o.source.clear();
  RecordingPlayer player;
  REQUIRE(player.open(w.path, o).ok());
  Collector sink;
  REQUIRE(player.play(sink).ok());
  REQUIRE(sink.items.size() == 4);
  CHECK(sink.items[0].frame == w.frames[0]);
  CHECK(sink.items[1].speed.source() == "emulator:test");
}

TEST_CASE("playback keeps the recorded timing at rate 1 and at rate 4", "[playback]") {
  // 16 frames 25 ms apart: 375 ms of recording (speed samples 3 ms after each frame).
  const Written w = write_recording("timing.mcap", 16, 25);
  for (const double rate : {1.0, 4.0}) {
    INFO("rate " << rate);
    PlaybackOptions o;
    o.rate = rate;
    RecordingPlayer player;
    REQUIRE(player.open(w.path, o).ok());
    Collector sink;
    REQUIRE(player.play(sink).ok());
    REQUIRE(sink.items.size() == 32);
    const auto t0 = sink.items.front().at;
    const std::int64_t stamp0 = w.frames.front().stamp_ns();
    double worst_early_ms = 0.0, worst_late_ms = 0.0;
    for (const auto& item : sink.items) {
      const std::int64_t stamp = item.kind == 'f' ? item.frame.stamp_ns() : item.speed.stamp_ns();
      const double expected_ms = 1e-6 * static_cast<double>(stamp - stamp0) / rate;
      const double got_ms = std::chrono::duration<double, std::milli>(item.at - t0).count();
      worst_early_ms = std::max(worst_early_ms, expected_ms - got_ms);
      worst_late_ms = std::max(worst_late_ms, got_ms - expected_ms);
    }
    // Never early (the player sleeps until each sample's time); late by scheduling noise only:
    // 40 ms covers a loaded 2-core machine, and is far below the 375 ms the recording lasts.
    CHECK(worst_early_ms < 0.5);
    CHECK(worst_late_ms < 40.0);
    const double span_ms = std::chrono::duration<double, std::milli>(sink.items.back().at - t0).count();
    CHECK(span_ms >= (375.0 + 3.0) / rate - 0.5);
    CHECK(span_ms < (375.0 + 3.0) / rate + 40.0);
  }
}

TEST_CASE("a frame whose zlib stream is damaged is counted and skipped, never delivered", "[playback]") {
  const std::string path = temp_path("damaged.mcap");
  RecordingFile file;
  REQUIRE(file.open(path));
  for (int i = 0; i < 5; ++i) {
    REQUIRE(file.frame(make_test_frame(static_cast<std::uint64_t>(i), 1000 + i), 1000u + static_cast<unsigned>(i),
                       true, i == 2));
  }
  // A RAW frame whose pixels are not height * step bytes.
  idl::Frame wrong = make_test_frame(5, 2000);
  wrong.height(wrong.height() + 1);
  REQUIRE(file.frame(wrong, 2000, false));
  // Bytes that are not a Frame at all.
  const std::vector<std::uint8_t> junk = {0, 1, 0, 0, 0xFF, 0xFF};
  REQUIRE(file.raw_frame_message(junk, 2001, 2001));
  REQUIRE(file.frame(make_test_frame(6, 3000), 3000));
  REQUIRE(file.close());

  RecordingPlayer player;
  REQUIRE(player.open(path, max_options()).ok());
  Collector sink;
  REQUIRE(player.play(sink).ok());
  std::vector<std::uint64_t> seqs;
  for (const auto& i : sink.items) seqs.push_back(i.frame.seq());
  CHECK(seqs == std::vector<std::uint64_t>{0, 1, 3, 4, 6});
  const auto p = player.progress();
  CHECK(p.frames_undecodable == 3);
  CHECK(p.frames == 5);
  CHECK(p.last_error.find(path) == 0);
  CHECK(p.last_error.find("skipped") != std::string::npos);
}

TEST_CASE("without inflating, frames stored ZLIB are delivered as stored and RAW ones as RAW, a bad header skipped",
          "[playback]") {
  const Written w = write_recording("as_stored.mcap", 6, 20, 1u << 20, [](int i) { return i == 2; });
  // The same frames again, after a ZLIB frame whose pixels are not a zlib stream and one too
  // short to be one.
  const std::string path = temp_path("as_stored_bad.mcap");
  {
    RecordingFile file;
    REQUIRE(file.open(path));
    idl::Frame bad = make_test_frame(50, 1000);
    bad.encoding(idl::FrameEncoding::ZLIB);
    bad.pixels(std::vector<std::uint8_t>(64, 0x5A));
    REQUIRE(file.frame(bad, 1000, false));
    idl::Frame short_stream = make_test_frame(51, 1001);
    short_stream.encoding(idl::FrameEncoding::ZLIB);
    short_stream.pixels(std::vector<std::uint8_t>{0x78, 0x01, 0x03});
    REQUIRE(file.frame(short_stream, 1001, false));
    REQUIRE(file.frame(w.frames[0], 1002));
    REQUIRE(file.close());
  }
  PlaybackOptions o = max_options();
  o.inflate = false;
  RecordingPlayer player;
  REQUIRE(player.open(w.path, o).ok());
  Collector sink;
  REQUIRE(player.play(sink).ok());
  REQUIRE(sink.frames() == 6);
  std::size_t fi = 0;
  for (const auto& item : sink.items) {
    if (item.kind != 'f') continue;
    idl::Frame expected = w.frames[fi];
    expected.source("recording");
    if (fi == 2) {
      CHECK(item.frame.encoding() == idl::FrameEncoding::RAW);
      CHECK(item.frame == expected);
    } else {
      // Every field as recorded but the pixels, which are the stored stream: it inflates to the
      // frame's bytes.
      REQUIRE(item.frame.encoding() == idl::FrameEncoding::ZLIB);
      CHECK(item.frame.pixels().size() < expected.pixels().size());
      std::vector<std::uint8_t> inflated;
      REQUIRE(flatsight::recording::decode_zlib(item.frame.pixels(), expected.pixels().size(), inflated));
      CHECK(inflated == expected.pixels());
      idl::Frame same = item.frame;
      same.pixels(inflated);
      same.encoding(idl::FrameEncoding::RAW);
      CHECK(same == expected);
    }
    ++fi;
  }
  CHECK(player.progress().frames_undecodable == 0);

  RecordingPlayer bad_player;
  REQUIRE(bad_player.open(path, o).ok());
  Collector bad_sink;
  REQUIRE(bad_player.play(bad_sink).ok());
  REQUIRE(bad_sink.frames() == 1);
  CHECK(bad_sink.items.front().frame.seq() == w.frames[0].seq());
  CHECK(bad_sink.items.front().frame.encoding() == idl::FrameEncoding::ZLIB);
  const auto p = bad_player.progress();
  CHECK(p.frames_undecodable == 2);
  CHECK(p.last_error.find("too short for a zlib stream") != std::string::npos);
}

TEST_CASE("a truncated recording plays up to its last complete chunk and says so", "[playback]") {
  // Chunks of about 4 messages; the file cut in the middle of its last chunks.
  const Written w = write_recording("truncated.mcap", 20, 10, 4 * 3000);
  const auto full = fs::file_size(w.path);
  const std::string cut = temp_path("cut.mcap");
  fs::copy_file(w.path, cut, fs::copy_options::overwrite_existing);
  fs::resize_file(cut, full * 3 / 5);
  RecordingPlayer player;
  REQUIRE(player.open(cut, max_options()).ok());
  INFO(player.warning());
  CHECK(player.warning().find(cut + ": offset ") == 0);
  CHECK(player.warning().find("last complete chunk") != std::string::npos);
  Collector sink;
  REQUIRE(player.play(sink).ok());
  CHECK(sink.items.size() > 4);
  CHECK(sink.items.size() < w.order.size());
  CHECK(sink.items.size() == player.progress().pass_messages);
  // What it plays is the start of the recording, unchanged.
  for (std::size_t i = 0; i < sink.items.size(); ++i) REQUIRE(sink.items[i].kind == w.order[i]);
}

TEST_CASE("files that are not playable recordings are refused with the file and the offset", "[playback]") {
  RecordingPlayer player;
  const std::string missing = temp_path("missing.mcap");
  CHECK(player.open(missing, {}).message.find(missing + ": cannot open") == 0);

  const std::string empty = temp_path("empty.mcap");
  std::ofstream(empty).close();
  CHECK(player.open(empty, {}).message.find(empty + ": empty file") == 0);

  const std::string foreign = temp_path("foreign.mcap");
  std::ofstream(foreign) << "RIFF....AVI LIST";
  CHECK(player.open(foreign, {}).message == foreign + ": offset 0: not an MCAP file: bad magic");

  const std::string future = temp_path("future.mcap");
  std::ofstream(future) << "\x89MCAP1\r\n0000000000";
  CHECK(player.open(future, {}).message.find(future + ": offset 5: MCAP major version '1'") == 0);

  // Damage before the end (a flipped byte in a chunk): refused, not played in part.
  const Written w = write_recording("flipped.mcap", 20, 10, 4 * 3000);
  {
    std::fstream f(w.path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(600);
    f.put('\x42');
  }
  const auto status = player.open(w.path, {});
  CHECK(status.message.find(w.path + ": offset ") == 0);
  CHECK(status.message.find("CRC mismatch") != std::string::npos);

  // A recording without the chosen topics.
  const Written other = write_recording("topics.mcap", 2, 10);
  PlaybackOptions o;
  o.topics = {"flatsight/strip_profiles"};
  CHECK(player.open(other.path, o).message.find(other.path + ": no message on flatsight/strip_profiles") == 0);
  o.topics = {"no/such/topic"};
  CHECK(player.open(other.path, o).message.find("'no/such/topic' is not a flatsight topic") != std::string::npos);
}

TEST_CASE("a channel whose schema or encoding is not the recorder's is refused naming the channel", "[playback]") {
  const std::string path = temp_path("schema.mcap");
  flatsight::recording::McapWriter writer;
  REQUIRE(writer.open(path).ok());
  const auto schema = writer.add_schema("sensor_msgs/Image", "ros2msg", {});
  const auto channel = writer.add_channel(schema, "flatsight/frames", "cdr");
  REQUIRE(writer.write(channel, 0, 1, 1, std::vector<std::uint8_t>{0, 1, 0, 0}).ok());
  REQUIRE(writer.close().ok());
  RecordingPlayer player;
  CHECK(player.open(path, {}).message ==
        path + ": channel 1 (flatsight/frames): schema 'sensor_msgs/Image', expected 'flatsight::idl::Frame'");
}

TEST_CASE("a looped recording goes on with rising sequence numbers and time until stopped", "[playback]") {
  const Written w = write_recording("loop.mcap", 6, 20);
  PlaybackOptions o = max_options();
  o.loop = true;
  RecordingPlayer player;
  REQUIRE(player.open(w.path, o).ok());
  Collector sink;
  sink.after_each = [&player](Collector& c) {
    if (c.items.size() == 12 * 2 + 5) player.stop();  // two passes and 5 samples of the third
  };
  REQUIRE(player.play(sink).ok());
  REQUIRE(sink.items.size() == 29);
  std::vector<const Collector::Item*> frames, speeds;
  for (const auto& i : sink.items) (i.kind == 'f' ? frames : speeds).push_back(&i);
  REQUIRE(frames.size() == 15);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    CHECK(frames[i]->frame.seq() == 100 + i);
    CHECK(frames[i]->frame.stamp_ns() == w.frames.front().stamp_ns() + static_cast<std::int64_t>(i) * 20'000'000);
    CHECK(frames[i]->frame.pixels() == w.frames[i % 6].pixels());
  }
  for (std::size_t i = 0; i < speeds.size(); ++i) {
    CHECK(speeds[i]->speed.seq() == 7 + i);
    CHECK(speeds[i]->speed.stamp_ns() > (i == 0 ? 0 : speeds[i - 1]->speed.stamp_ns()));
  }
  const auto p = player.progress();
  CHECK(p.passes == 2);
  CHECK(p.stopped);
  CHECK_FALSE(p.finished);
}

TEST_CASE("stop() ends a real-time playback at once", "[playback]") {
  const Written w = write_recording("stop.mcap", 50, 200);  // 10 s of recording
  RecordingPlayer player;
  REQUIRE(player.open(w.path, {}).ok());
  Collector sink;
  const auto start = Clock::now();
  std::thread stopper([&player] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    player.stop();
  });
  REQUIRE(player.play(sink).ok());
  const auto took = Clock::now() - start;
  stopper.join();
  CHECK(took < std::chrono::seconds(2));
  CHECK(sink.items.size() >= 2);  // frames at 0 and 200 ms, their speed samples
  CHECK(sink.items.size() <= 6);
  CHECK(player.progress().stopped);
}

TEST_CASE("at rate max with flow control no more than the window of frames is unacknowledged", "[playback]") {
  const Written w = write_recording("flow.mcap", 30, 10);
  PlaybackOptions o = max_options();
  o.flow_window = 2;
  RecordingPlayer player;
  REQUIRE(player.open(w.path, o).ok());

  // A consumer that acknowledges each frame 2 ms after it was delivered, on its own thread.
  std::mutex m;
  std::vector<std::uint64_t> pending;
  std::atomic<bool> done{false};
  std::size_t worst_in_flight = 0;
  std::thread consumer([&] {
    while (!done) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      std::lock_guard lock(m);
      if (!pending.empty()) {
        player.acknowledge(pending.front());
        pending.erase(pending.begin());
      }
    }
  });
  struct Sink : PlaybackSink {
    std::function<void(const idl::Frame&)> f;
    bool on_frame(const idl::Frame& frame) override {
      f(frame);
      return true;
    }
    bool on_speed(const idl::SpeedSample&) override { return true; }
  } sink;
  sink.f = [&](const idl::Frame& frame) {
    worst_in_flight = std::max(worst_in_flight, player.frames_in_flight());
    std::lock_guard lock(m);
    pending.push_back(frame.seq());
  };
  REQUIRE(player.play(sink).ok());
  done = true;
  consumer.join();
  CHECK(worst_in_flight == 2);  // the frame being delivered counts: 2 = window reached, never more
  CHECK(player.progress().frames == 30);
  CHECK(player.progress().credit_timeouts == 0);
}

TEST_CASE("a credit that never comes is waited for once per frame, then counted", "[playback]") {
  const Written w = write_recording("credit.mcap", 4, 10);
  PlaybackOptions o = max_options();
  o.flow_window = 1;
  o.credit_timeout_s = 0.05;
  RecordingPlayer player;
  REQUIRE(player.open(w.path, o).ok());
  Collector sink;
  const auto start = Clock::now();
  REQUIRE(player.play(sink).ok());
  CHECK(Clock::now() - start >= std::chrono::milliseconds(150));
  CHECK(sink.frames() == 4);
  CHECK(player.progress().credit_timeouts == 3);
}

TEST_CASE("playback rates parse as a factor or max, and bad options name the option", "[playback]") {
  double rate = 0;
  bool max = true;
  std::string error;
  CHECK(flatsight::dds::parse_playback_rate("2.5", rate, max, &error));
  CHECK(rate == 2.5);
  CHECK_FALSE(max);
  CHECK(flatsight::dds::parse_playback_rate("max", rate, max, &error));
  CHECK(max);
  CHECK_FALSE(flatsight::dds::parse_playback_rate("0", rate, max, &error));
  CHECK(error == "expected a rate factor > 0 or 'max', got '0'");
  CHECK_FALSE(flatsight::dds::parse_playback_rate("fast", rate, max, &error));
  PlaybackOptions o;
  o.rate = -1;
  CHECK_FALSE(o.validate(&error));
  CHECK(error == "playback rate: expected a factor > 0 or 'max', got '-1'");
}

TEST_CASE("the player's inflate accepts exactly the zlib streams zlib's inflate accepts, with the same bytes",
          "[playback]") {
  // Frames whose zlib streams are cut, lengthened, given trailing bytes or flipped at many places;
  // each one is played if and only if recording::decode_zlib (plain zlib) accepts it, and then
  // with zlib's bytes.
  const std::string path = temp_path("mutations.mcap");
  const idl::Frame base = make_test_frame(0, 1000, 200, 150);
  std::vector<std::uint8_t> good;
  REQUIRE(flatsight::recording::encode_zlib(base.pixels(), good));
  std::vector<std::vector<std::uint8_t>> streams = {good};
  for (const std::size_t cut : {std::size_t{1}, std::size_t{2}, std::size_t{4}, std::size_t{5}, good.size() / 2}) {
    streams.emplace_back(good.begin(), good.end() - static_cast<std::ptrdiff_t>(cut));
  }
  for (const std::size_t extra : {std::size_t{1}, std::size_t{3}, std::size_t{64}}) {
    auto s = good;
    s.insert(s.end(), extra, 0x5A);
    streams.push_back(s);
  }
  for (std::size_t at = 0; at < good.size(); at += good.size() / 37 + 1) {
    auto s = good;
    s[at] ^= 0x10;
    streams.push_back(s);
  }
  {  // a stream of a taller frame: more bytes than height * step
    idl::Frame taller = make_test_frame(0, 1000, 200, 151);
    std::vector<std::uint8_t> s;
    REQUIRE(flatsight::recording::encode_zlib(taller.pixels(), s));
    streams.push_back(s);
    idl::Frame shorter = make_test_frame(0, 1000, 200, 149);
    REQUIRE(flatsight::recording::encode_zlib(shorter.pixels(), s));
    streams.push_back(s);
  }
  std::vector<bool> accepted;
  std::vector<std::vector<std::uint8_t>> zlib_bytes;
  {
    RecordingFile file;
    REQUIRE(file.open(path));
    for (std::size_t i = 0; i < streams.size(); ++i) {
      idl::Frame f = base;
      f.seq(i);
      f.encoding(idl::FrameEncoding::ZLIB);
      f.pixels(streams[i]);
      std::vector<std::uint8_t> cdr;
      REQUIRE(flatsight::dds::to_cdr<idl::FramePubSubType>(f, cdr));
      REQUIRE(file.raw_frame_message(cdr, 1000 + i, 1000 + i));
      std::vector<std::uint8_t> out;
      accepted.push_back(flatsight::recording::decode_zlib(streams[i], base.pixels().size(), out));
      zlib_bytes.push_back(out);
    }
    REQUIRE(file.close());
  }
  RecordingPlayer player;
  REQUIRE(player.open(path, max_options()).ok());
  Collector sink;
  REQUIRE(player.play(sink).ok());
  std::vector<bool> played(streams.size(), false);
  for (const auto& item : sink.items) {
    played[item.frame.seq()] = true;
    CHECK(item.frame.pixels() == zlib_bytes[item.frame.seq()]);
  }
  for (std::size_t i = 0; i < streams.size(); ++i) {
    INFO("stream " << i);
    CHECK(played[i] == accepted[i]);
  }
  std::size_t refused = 0;
  for (const bool a : accepted) refused += a ? 0 : 1;
  CHECK(refused > 10);
  CHECK(player.progress().frames_undecodable == refused);
}
