#include "emulated_recording.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <flatsight/idl/FramePubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>

#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/topic_types.hpp"
#include "flatsight/dds/topics.hpp"
#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/recording/frame_codec.hpp"
#include "flatsight/recording/mcap_writer.hpp"
#include "flatsight/sim/emulator.hpp"

namespace flatsight::tools {

namespace {

std::string calibration_text(const sim::StripEmulator& emu, const std::string& source) {
  geometry::CalibrationData data;
  data.model = emu.camera();
  data.has_laser_plane = true;
  data.date_utc = geometry::utc_now_iso8601();
  data.source = source;
  data.settings["scenario"] = emu.scenario().name;
  data.settings["seed"] = std::to_string(emu.seed());
  const auto tmp = std::filesystem::temp_directory_path() /
                   ("flatsight-calibration-" + std::to_string(::getpid()) + ".yaml");
  geometry::write_calibration(tmp.string(), data);
  std::ifstream in(tmp);
  std::stringstream text;
  text << in.rdbuf();
  std::filesystem::remove(tmp);
  return text.str();
}

std::uint64_t realtime_ns() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
}

}  // namespace

std::uint16_t add_topic_channel(recording::McapWriter& w, const char* topic) {
  const dds::TopicType* t = dds::topic_type_of(topic);
  if (t == nullptr) throw std::logic_error(std::string("no type for ") + topic);
  const std::string_view idl = dds::idl_text(t->idl_file);
  const auto schema = w.add_schema(t->type_name, "omgidl",
                                   {reinterpret_cast<const std::uint8_t*>(idl.data()), idl.size()});
  return schema == 0 ? 0 : w.add_channel(schema, topic, "cdr");
}

EmulatedRecordingResult write_emulated_recording(const sim::Scenario& scenario, const std::string& path,
                                                 const EmulatedRecordingOptions& o) {
  const sim::StripEmulator emu(scenario, o.seed);
  const int frames = o.frames > 0 ? o.frames : scenario.camera.frames;
  recording::McapWriter writer;
  recording::McapWriterOptions wo;
  wo.chunk_size_bytes = o.chunk_size_bytes;
  auto check = [&](const recording::McapStatus& st) {
    if (!st.ok()) throw std::runtime_error(st.message);
  };
  check(writer.open(path, wo));
  const std::uint16_t frames_channel = add_topic_channel(writer, dds::kFramesTopic);
  const std::uint16_t speed_channel = add_topic_channel(writer, dds::kSpeedTopic);
  if (frames_channel == 0 || speed_channel == 0) check(writer.status());

  char host[256] = {};
  ::gethostname(host, sizeof(host) - 1);
  check(writer.add_metadata("flatsight.recording",
                            {{"software_version", FLATSIGHT_VERSION},
                             {"started_by", "flatsight simulate"},
                             {"reason", "command"},
                             {"command_id", ""},
                             {"name", o.name},
                             {"host", host},
                             {"started_utc", geometry::utc_now_iso8601()},
                             {"topics", std::string(dds::kFramesTopic) + "," + dds::kSpeedTopic}}));
  const std::string source = "flatsight simulate --scenario " + o.scenario_file;
  check(writer.add_metadata("flatsight.calibration",
                            {{"file", "calibration.yaml"}, {"text", calibration_text(emu, source)}}));
  std::string scenario_name = "emulator:" + scenario.name;
  if (scenario_name.size() > 64) scenario_name.resize(64);

  // Receive times: now, then each sample's emulator time after it (the recorder's CLOCK_REALTIME).
  const std::uint64_t t0 = realtime_ns();
  EmulatedRecordingResult result;
  idl::Frame frame;
  idl::SpeedSample speed;
  std::vector<std::uint8_t> bytes, packed, zlib;
  cv::Mat image;
  sim::FrameTruth truth;
  const double speed_rate = scenario.velocimeter.rate_hz;
  long long next_speed = 0;
  double t = 0.0;
  auto write_speed_until = [&](double until_s) {
    while (static_cast<double>(next_speed) / speed_rate <= until_s + 1e-12) {
      const sim::SpeedReading r = emu.velocimeter_at(static_cast<double>(next_speed) / speed_rate);
      speed.seq(static_cast<std::uint64_t>(next_speed));
      speed.stamp_ns(r.stamp_ns);
      speed.speed_mps(r.valid ? r.speed_mps : 0.0);
      speed.valid(r.valid);
      speed.source(scenario_name);
      if (!dds::to_cdr<idl::SpeedSamplePubSubType>(speed, bytes)) throw std::runtime_error("speed sample to CDR");
      check(writer.write(speed_channel, static_cast<std::uint32_t>(next_speed),
                         t0 + static_cast<std::uint64_t>(std::max<std::int64_t>(0, r.stamp_ns)),
                         static_cast<std::uint64_t>(r.stamp_ns), bytes));
      ++result.speed_samples;
      ++next_speed;
    }
  };
  for (int k = 0; k < frames; ++k) {
    emu.render_into(t, image, truth);
    write_speed_until(t);
    const int bpp = image.depth() == CV_16U ? 2 : 1;
    const auto row = static_cast<std::size_t>(image.cols) * static_cast<std::size_t>(bpp);
    packed.resize(row * static_cast<std::size_t>(image.rows));
    for (int r = 0; r < image.rows; ++r) {
      std::memcpy(packed.data() + row * static_cast<std::size_t>(r), image.ptr(r), row);
    }
    frame.seq(static_cast<std::uint64_t>(k));
    frame.stamp_ns(static_cast<std::int64_t>(std::llround(t * 1e9)));
    frame.width(static_cast<std::uint32_t>(image.cols));
    frame.height(static_cast<std::uint32_t>(image.rows));
    frame.step(static_cast<std::uint32_t>(row));
    frame.bits_per_pixel(static_cast<std::uint16_t>(bpp == 2 ? scenario.camera.bit_depth : 8));
    frame.pixel_format(bpp == 2 ? idl::PixelFormat::MONO16 : idl::PixelFormat::MONO8);
    frame.exposure_us(scenario.camera.exposure_us);
    frame.rate_hz(k + 1 < frames ? 1.0 / std::max(1e-9, emu.next_frame_time_s(t) - t) : frame.rate_hz());
    frame.source(scenario_name);
    const bool raw = o.raw_every > 0 && k % o.raw_every == o.raw_every - 1;
    if (!raw && recording::encode_zlib(packed, zlib)) {
      frame.encoding(idl::FrameEncoding::ZLIB);
      frame.pixels(zlib);
    } else {
      frame.encoding(idl::FrameEncoding::RAW);
      frame.pixels(packed);
    }
    if (!dds::to_cdr<idl::FramePubSubType>(frame, bytes)) throw std::runtime_error("frame to CDR");
    check(writer.write(frames_channel, static_cast<std::uint32_t>(k),
                       t0 + static_cast<std::uint64_t>(frame.stamp_ns()), static_cast<std::uint64_t>(frame.stamp_ns()),
                       bytes));
    ++result.frames;
    if (k + 1 < frames) t = emu.next_frame_time_s(t);
  }
  // The velocimeter's samples up to the last frame's next one, so that the last frame is bracketed.
  write_speed_until(t + 1.0 / speed_rate);
  check(writer.close());
  result.bytes = writer.bytes_written();
  return result;
}

}  // namespace flatsight::tools
