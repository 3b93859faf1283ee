#pragma once
// Recordings for tests, written as the recorder writes them (docs/recording.md): one channel per
// topic (schema = the topic's IDL type, encoding omgidl with the IDL text; message encoding cdr),
// message data = the sample's CDR bytes, log time = a receive time, publish time = stamp_ns,
// sequence per channel from 0; frames' pixels a zlib stream (encoding ZLIB) or RAW.
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <vector>

#include <flatsight/idl/FramePubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>

#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/topic_types.hpp"
#include "flatsight/dds/topics.hpp"
#include "flatsight/recording/frame_codec.hpp"
#include "flatsight/recording/mcap_writer.hpp"

namespace flatsight::testing {

/// A RAW MONO8 frame with pixels that compress (a gradient with a bright stripe and some noise).
inline idl::Frame make_test_frame(std::uint64_t seq, std::int64_t stamp_ns, std::uint32_t width = 64,
                                  std::uint32_t height = 48) {
  idl::Frame f;
  f.seq(seq);
  f.stamp_ns(stamp_ns);
  f.width(width);
  f.height(height);
  f.step(width);
  f.bits_per_pixel(8);
  f.pixel_format(idl::PixelFormat::MONO8);
  f.encoding(idl::FrameEncoding::RAW);
  f.exposure_us(250.0 + static_cast<double>(seq % 7));
  f.rate_hz(50.0);
  f.source("emulator:test");
  std::vector<std::uint8_t> px(static_cast<std::size_t>(width) * height);
  std::uint32_t noise = static_cast<std::uint32_t>(seq * 2654435761u + 1u);
  for (std::uint32_t y = 0; y < height; ++y) {
    for (std::uint32_t x = 0; x < width; ++x) {
      noise = noise * 1664525u + 1013904223u;
      const bool stripe = y == (x / 3 + seq) % height;
      px[static_cast<std::size_t>(y) * width + x] =
          static_cast<std::uint8_t>((stripe ? 200 : (x + y) / 4) + ((noise >> 28) & 3));
    }
  }
  f.pixels(std::move(px));
  return f;
}

inline idl::SpeedSample make_test_speed(std::uint64_t seq, std::int64_t stamp_ns, double speed_mps,
                                        bool valid = true) {
  idl::SpeedSample s;
  s.seq(seq);
  s.stamp_ns(stamp_ns);
  s.speed_mps(speed_mps);
  s.valid(valid);
  s.source("emulator:test");
  return s;
}

/// Writes a recording of frames and speed as the recorder does.
class RecordingFile {
 public:
  /// Opens `path`; `chunk_size_bytes` small gives many chunks (for truncation tests).
  bool open(const std::string& path, std::uint64_t chunk_size_bytes = 1u << 20) {
    recording::McapWriterOptions options;
    options.chunk_size_bytes = chunk_size_bytes;
    if (!writer_.open(path, options).ok()) return false;
    frames_ = add_channel(dds::kFramesTopic);
    speed_ = add_channel(dds::kSpeedTopic);
    return frames_ != 0 && speed_ != 0;
  }

  /// Writes `raw` (RAW pixels) as recorded: compressed when `compress`, else RAW. `corrupt`
  /// flips a byte in the middle of the zlib stream (a damaged frame).
  bool frame(const idl::Frame& raw, std::uint64_t log_time_ns, bool compress = true, bool corrupt = false) {
    idl::Frame f = raw;
    if (compress) {
      std::vector<std::uint8_t> z;
      if (!recording::encode_zlib(raw.pixels(), z)) return false;
      if (corrupt) z[z.size() / 2] ^= 0x5A;
      f.pixels(std::move(z));
      f.encoding(idl::FrameEncoding::ZLIB);
    }
    std::vector<std::uint8_t> cdr;
    if (!dds::to_cdr<idl::FramePubSubType>(f, cdr)) return false;
    return writer_.write(frames_, frame_seq_++, log_time_ns, static_cast<std::uint64_t>(raw.stamp_ns()), cdr).ok();
  }

  bool speed(const idl::SpeedSample& s, std::uint64_t log_time_ns) {
    std::vector<std::uint8_t> cdr;
    if (!dds::to_cdr<idl::SpeedSamplePubSubType>(s, cdr)) return false;
    return writer_.write(speed_, speed_seq_++, log_time_ns, static_cast<std::uint64_t>(s.stamp_ns()), cdr).ok();
  }

  /// Bytes of a message written as it is (e.g. CDR that is not a valid sample).
  bool raw_frame_message(std::span<const std::uint8_t> bytes, std::uint64_t log_time_ns, std::uint64_t publish_ns) {
    return writer_.write(frames_, frame_seq_++, log_time_ns, publish_ns, bytes).ok();
  }

  bool close() { return writer_.close().ok(); }
  recording::McapWriter& writer() { return writer_; }

 private:
  std::uint16_t add_channel(const char* topic) {
    const dds::TopicType* type = dds::topic_type_of(topic);
    if (type == nullptr) return 0;
    const std::string_view idl = dds::idl_text(type->idl_file);
    const auto schema = writer_.add_schema(
        type->type_name, "omgidl",
        std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(idl.data()), idl.size()));
    if (schema == 0) return 0;
    return writer_.add_channel(schema, topic, "cdr");
  }

  recording::McapWriter writer_;
  std::uint16_t frames_ = 0, speed_ = 0;
  std::uint32_t frame_seq_ = 0, speed_seq_ = 0;
};

}  // namespace flatsight::testing
