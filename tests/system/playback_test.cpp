// Playback through the real executables: a recording written here (as the recorder writes them)
// played by flatsight-acquisition's recording sources at rate max with flow control, received by
// a DDS subscriber in this process bit for bit; and through the real extraction and integration,
// with no frame dropped on the way.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>
#include <vector>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "chain_setup.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/sim/emulator.hpp"
#include "health_counters.hpp"
#include "process.hpp"
#include "recording_files.hpp"

namespace fs = flatsight;
namespace idl = flatsight::idl;
using fs::testing::Process;
using fs::testing::read_health;
using Clock = std::chrono::steady_clock;

namespace {

std::map<std::string, std::string> dds_env() {
  const std::map<std::string, std::string> env = {
      {"FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain())},
      {"FLATSIGHT_DDS_PROFILES", fs::testing::source_dir() + "/deploy/fastdds/one_host.xml"}};
  setenv("FLATSIGHT_DOMAIN", env.at("FLATSIGHT_DOMAIN").c_str(), 1);
  setenv("FLATSIGHT_DDS_PROFILES", env.at("FLATSIGHT_DDS_PROFILES").c_str(), 1);
  return env;
}

}  // namespace

TEST_CASE("a recording played at rate max reaches a subscriber in another process bit for bit, none lost",
          "[system][playback]") {
  const std::string dir = fs::testing::temp_dir("flatsight-playback");
  const std::string file = dir + "/coil.mcap";
  // 300 frames of 640 x 480 (a third stored RAW, as when the recorder's compression fell behind)
  // and 300 speed samples, some recorded invalid.
  constexpr int kFrames = 300;
  std::vector<idl::Frame> frames;
  std::vector<idl::SpeedSample> speeds;
  {
    fs::testing::RecordingFile rec;
    REQUIRE(rec.open(file));
    for (int i = 0; i < kFrames; ++i) {
      const std::int64_t stamp = 7'000'000'000 + static_cast<std::int64_t>(i) * 25'000'000;
      frames.push_back(fs::testing::make_test_frame(static_cast<std::uint64_t>(i), stamp, 640, 480));
      REQUIRE(rec.frame(frames.back(), static_cast<std::uint64_t>(stamp), i % 3 != 1));
      speeds.push_back(fs::testing::make_test_speed(static_cast<std::uint64_t>(i), stamp + 4'000'000, 1.0 + 1e-3 * i,
                                                    i % 50 != 7));
      REQUIRE(rec.speed(speeds.back(), static_cast<std::uint64_t>(stamp) + 4'000'000));
    }
    REQUIRE(rec.close());
  }
  std::ofstream(dir + "/acquisition.yaml") << "camera:\n  source: recording\n  recording:\n    file: coil.mcap\n"
                                           << "    rate: max\n    flow_window: 2\nspeed:\n  source: recording\n";

  const auto env = dds_env();
  std::string error;
  auto participant = fs::dds::Participant::create({}, &error);
  REQUIRE(participant);
  // A short queue and a slow consumer (4 ms a frame, the extraction's cost of a large frame on a
  // loaded machine), so that without flow control frames would be lost (checked: with
  // flow_window 0 most of them are).
  fs::dds::Reader<fs::dds::FrameTypeSupport> frame_reader(*participant, fs::dds::kFramesTopic, 4);
  fs::dds::Reader<idl::SpeedSamplePubSubType> speed_reader(*participant, fs::dds::kSpeedTopic, 4096);
  // The flow control's credits: what the extraction would answer, one strip profile per frame.
  fs::dds::Writer<idl::StripProfilePubSubType> credits(*participant, fs::dds::kStripProfilesTopic);

  Process acquisition({fs::testing::bin("flatsight-acquisition"), "--config", dir + "/acquisition.yaml",
                       "--wait-for-readers", "30", "--exit-when-played"},
                      env);
  std::vector<idl::Frame> got_frames;
  std::vector<idl::SpeedSample> got_speed;
  idl::StripProfile credit;
  auto until = Clock::now() + std::chrono::seconds(60);
  bool exited = false;
  while ((got_frames.size() < kFrames || got_speed.size() < kFrames) && Clock::now() < until) {
    if (!exited && !acquisition.running()) {  // what is still on its way gets 3 s
      exited = true;
      until = std::min(until, Clock::now() + std::chrono::seconds(3));
    }
    if (auto f = frame_reader.pop_for(std::chrono::milliseconds(5))) {
      std::this_thread::sleep_for(std::chrono::milliseconds(4));
      credit.frame_seq(f->sample.seq());
      // A credit written before the acquisition's reader is known to this writer would be lost.
      if (credits.matched() == 0) CHECK(credits.wait_for_readers(1, std::chrono::seconds(10)));
      credits.write(credit);
      got_frames.push_back(f->sample);
    }
    while (auto s = speed_reader.pop_for(std::chrono::milliseconds(0))) got_speed.push_back(s->sample);
  }
  INFO("acquisition: " << acquisition.err());
  CHECK(acquisition.wait(30) == 0);
  CHECK(frame_reader.dropped() == 0);
  CHECK(speed_reader.dropped() == 0);
  REQUIRE(got_frames.size() == kFrames);
  REQUIRE(got_speed.size() == kFrames);
  for (int i = 0; i < kFrames; ++i) {
    idl::Frame want = frames[static_cast<std::size_t>(i)];
    want.source("recording");
    INFO("frame " << i);
    REQUIRE(got_frames[static_cast<std::size_t>(i)].encoding() == idl::FrameEncoding::RAW);
    REQUIRE(got_frames[static_cast<std::size_t>(i)] == want);  // every field; pixels = the RAW pixels
    idl::SpeedSample want_speed = speeds[static_cast<std::size_t>(i)];
    want_speed.source("recording");
    REQUIRE(got_speed[static_cast<std::size_t>(i)] == want_speed);
  }
  const std::string log = acquisition.err();
  CHECK(log.find("recording:coil.mcap played to its end") != std::string::npos);
  CHECK(log.find("0 frames undecodable (skipped), 0 credit timeouts, 0 write failures") != std::string::npos);
}

TEST_CASE("an unplayable recording stops acquisition at start naming the key and the file", "[system][playback]") {
  const std::string dir = fs::testing::temp_dir("flatsight-playback-bad");
  std::ofstream(dir + "/foreign.mcap") << "RIFF this is an AVI file";
  std::ofstream(dir + "/acquisition.yaml") << "camera:\n  source: recording\n  recording:\n    file: foreign.mcap\n"
                                           << "speed:\n  source: none\n";
  const auto env = dds_env();
  Process acquisition({fs::testing::bin("flatsight-acquisition"), "--config", dir + "/acquisition.yaml"}, env);
  CHECK(acquisition.wait(30) == 2);
  CHECK(acquisition.err() == "flatsight-acquisition: " + dir + "/acquisition.yaml: key 'camera.recording.file': " +
                                 dir + "/foreign.mcap: offset 0: not an MCAP file: bad magic\n");
}

TEST_CASE("a recording of an emulated strip played at rate max through extraction and integration loses no frame",
          "[system][playback][chain]") {
  const fs::testing::ChainFiles chain = fs::testing::prepare_chain("flatsight-playback-chain");
  const std::string& dir = chain.dir;
  // The recording: the head_tail strip at 40 frames/s with the velocimeter at 50 Hz, in stamp order
  // (as the recorder receives them), stamps on a monotonic clock of the recording host.
  const auto scenario = fs::sim::load_scenario_file(chain.scenario);
  REQUIRE(scenario.ok());
  const fs::sim::StripEmulator emulator(scenario.scenario, 2);
  const std::int64_t t0 = 3'000'000'000'000;
  int frames = 0;
  {
    fs::testing::RecordingFile rec;
    REQUIRE(rec.open(dir + "/strip.mcap", 4u << 20));
    int speed_seq = 0;
    double next_speed_s = 0.0;
    for (double t = 0.0; t < 5.0; t += 1.0 / 40.0) {
      while (next_speed_s <= t) {
        const auto r = emulator.velocimeter_at(next_speed_s);
        idl::SpeedSample s = fs::testing::make_test_speed(static_cast<std::uint64_t>(speed_seq++), t0 + r.stamp_ns,
                                                          r.valid ? r.speed_mps : 0.0, r.valid);
        REQUIRE(rec.speed(s, static_cast<std::uint64_t>(s.stamp_ns())));
        next_speed_s += 1.0 / 50.0;
      }
      const auto f = emulator.render_at(t);
      REQUIRE(f.image.type() == CV_8UC1);
      idl::Frame frame;
      frame.seq(static_cast<std::uint64_t>(frames++));
      frame.stamp_ns(t0 + static_cast<std::int64_t>(std::llround(t * 1e9)));
      frame.width(static_cast<std::uint32_t>(f.image.cols));
      frame.height(static_cast<std::uint32_t>(f.image.rows));
      frame.step(static_cast<std::uint32_t>(f.image.cols));
      frame.bits_per_pixel(8);
      frame.pixel_format(idl::PixelFormat::MONO8);
      frame.exposure_us(200.0);
      frame.rate_hz(40.0);
      frame.source("emulator:head_tail");
      frame.pixels(std::vector<std::uint8_t>(f.image.data, f.image.data + f.image.total()));
      REQUIRE(rec.frame(frame, static_cast<std::uint64_t>(frame.stamp_ns()) + 1'000'000));
    }
    REQUIRE(rec.close());
  }
  std::ofstream(dir + "/playback.yaml") << "camera:\n  source: recording\n  recording:\n    file: strip.mcap\n"
                                        << "    rate: max\nspeed:\n  source: recording\n";

  const auto env = dds_env();
  std::string error;
  auto participant = fs::dds::Participant::create({}, &error);
  REQUIRE(participant);
  fs::dds::Reader<idl::FlatnessProfilePubSubType> profiles(*participant, fs::dds::kFlatnessProfilesTopic, 256);
  fs::dds::Reader<idl::StripEventPubSubType> events(*participant, fs::dds::kStripEventsTopic, 16);
  fs::dds::Reader<idl::HealthPubSubType> health(*participant, fs::dds::kHealthTopic, 256);
  Process integration({fs::testing::bin("flatsight-integration"), "--config", chain.integration_config, "--quiet"}, env);
  Process extraction({fs::testing::bin("flatsight-extraction"), "--config", chain.extraction_config}, env);
  REQUIRE(profiles.wait_for_writers(1, std::chrono::seconds(30)));
  std::map<std::string, std::int64_t> counters;
  auto value = [&](const std::string& key) { return counters.count(key) != 0 ? counters[key] : -1; };
  const auto link_until = Clock::now() + std::chrono::seconds(30);
  do {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    read_health(health, counters);
  } while ((value("extraction/strip_profiles_readers") < 1 || value("integration/strip_profiles_writers") < 1) &&
           Clock::now() < link_until);
  REQUIRE(value("integration/strip_profiles_writers") >= 1);
  Process acquisition({fs::testing::bin("flatsight-acquisition"), "--config", dir + "/playback.yaml",
                       "--wait-for-readers", "30", "--exit-when-played"},
                      env);
  const auto start = Clock::now();
  const int acquisition_rc = acquisition.wait(120);
  const double played_s = std::chrono::duration<double>(Clock::now() - start).count();
  INFO("acquisition: " << acquisition.err());
  CHECK(acquisition_rc == 0);
  bool tail = false;
  int received = 0, usable = 0;
  std::uint32_t flags = 0;
  const auto until = Clock::now() + std::chrono::seconds(20);
  while ((!tail || value("extraction/profiles_published") < frames) && Clock::now() < until) {
    if (auto p = profiles.pop_for(std::chrono::milliseconds(50))) {
      ++received;
      flags |= p->sample.quality_flags();
      if ((p->sample.quality_flags() & idl::QUALITY_INTERVAL_INVALID) == 0) ++usable;
    }
    while (auto e = events.pop_for(std::chrono::milliseconds(0))) {
      if (e->sample.kind() == idl::StripEventKind::TAIL_OUT) tail = true;
    }
    read_health(health, counters);
  }
  INFO("extraction: " << extraction.err().substr(0, 2000));
  INFO("integration: " << integration.err().substr(0, 2000));
  INFO(frames << " frames played in " << played_s << " s");
  CHECK(tail);
  CHECK(usable >= 1);
  CHECK((flags & idl::QUALITY_FRAME_GAP) == 0);  // no frame missing in any profile's sequence
  CHECK(value("extraction/frames_dropped") == 0);
  CHECK(value("extraction/frames_received") == frames);
  CHECK(value("extraction/profiles_published") + value("extraction/frames_unusable") == frames);
  CHECK(acquisition.err().find(" 0 credit timeouts") != std::string::npos);
  extraction.signal(SIGTERM);
  CHECK(extraction.wait(20) == 0);
  integration.signal(SIGTERM);
  CHECK(integration.wait(20) == 0);
}
