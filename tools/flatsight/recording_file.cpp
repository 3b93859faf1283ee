// Fast CDR's headers come before nlohmann/json (recording_file.hpp): the other order makes
// clang's C++20 comparisons in Cdr.h ambiguous with json's operator== templates.
#include <flatsight/idl/FramePubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>

#include "recording_file.hpp"

#include <algorithm>
#include <filesystem>

#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/topics.hpp"
#include "flatsight/recording/frame_codec.hpp"

namespace flatsight::tools {

namespace {

// A Chunk record before its records, for compression "": opcode, length, message start and end
// times, uncompressed size, uncompressed CRC, the compression string's length (0), the records'
// length.
constexpr std::uint64_t kChunkFixedBytes = 1 + 8 + 8 + 8 + 8 + 4 + 4 + 8;

void add_problem(RecordingSummary& s, std::uint64_t offset, const std::string& what) {
  if (s.problem_count++ < RecordingSummary::kMaxProblems) {
    s.problems.push_back({offset, s.path + ": offset " + std::to_string(offset) + ": " + what});
  }
}

// Checks one recorded Frame; false with the reason when its pixels do not give the image.
bool check_frame(const idl::Frame& f, bool decode, std::vector<std::uint8_t>& scratch, std::string& why) {
  const std::uint64_t bpp = f.pixel_format() == idl::PixelFormat::MONO16 ? 2 : 1;
  if (f.width() == 0 || f.height() == 0) {
    why = "frame of " + std::to_string(f.width()) + "x" + std::to_string(f.height()) + " pixels";
    return false;
  }
  if (static_cast<std::uint64_t>(f.step()) < f.width() * bpp) {
    why = "step " + std::to_string(f.step()) + " shorter than a row of " + std::to_string(f.width()) + " pixels";
    return false;
  }
  const std::uint64_t expected = static_cast<std::uint64_t>(f.step()) * f.height();
  if (f.encoding() == idl::FrameEncoding::RAW) {
    if (f.pixels().size() != expected) {
      why = "RAW pixels of " + std::to_string(f.pixels().size()) + " bytes, expected " + std::to_string(expected);
      return false;
    }
    return true;
  }
  if (f.encoding() != idl::FrameEncoding::ZLIB) {
    why = "unknown pixel encoding " + std::to_string(static_cast<int>(f.encoding()));
    return false;
  }
  if (!decode) return true;
  if (expected > idl::FRAME_MAX_BYTES) {
    why = "decoded size " + std::to_string(expected) + " bytes beyond FRAME_MAX_BYTES";
    return false;
  }
  std::string error;
  if (!recording::decode_zlib(f.pixels(), static_cast<std::size_t>(expected), scratch, &error)) {
    why = "zlib pixels: " + error;
    return false;
  }
  return true;
}

}  // namespace

std::uint64_t message_file_offset(const recording::McapMessageView& m) {
  return m.chunk_offset == 0 ? m.record_offset : m.chunk_offset + kChunkFixedBytes + m.record_offset;
}

RecordingSummary summarize_recording(const std::string& path, bool decode_frames) {
  RecordingSummary s;
  s.path = path;
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (!ec) s.file_bytes = size;
  recording::McapReader reader;
  s.status = reader.open(path);
  s.has_header = reader.has_header();
  s.complete = reader.complete();
  s.profile = reader.profile();
  s.library = reader.library();
  s.metadata = reader.metadata();
  s.chunks = reader.chunks().size();
  if (!s.has_header) return s;

  std::map<std::uint16_t, std::size_t> index;
  for (const auto& [id, c] : reader.channels()) {
    ChannelSummary cs;
    cs.id = id;
    cs.topic = c.topic;
    cs.message_encoding = c.message_encoding;
    const auto schema = reader.schemas().find(c.schema_id);
    if (schema != reader.schemas().end()) {
      cs.schema_name = schema->second.name;
      cs.schema_encoding = schema->second.encoding;
    }
    index[id] = s.channels.size();
    s.channels.push_back(std::move(cs));
  }
  for (const auto& m : s.metadata) {
    if (m.name != "flatsight.strip") continue;
    const auto id = m.entries.find("strip_id");
    if (id != m.entries.end() && std::find(s.strips.begin(), s.strips.end(), id->second) == s.strips.end()) {
      s.strips.push_back(id->second);
    }
  }

  idl::Frame frame;
  idl::StripEvent event;
  std::vector<std::uint8_t> scratch;
  std::uint64_t first_stamp = 0, last_stamp = 0;
  const recording::McapStatus reread = reader.for_each_message([&](const recording::McapMessageView& m) {
    const auto it = index.find(m.channel_id);
    if (it == index.end()) return;  // the reader refuses unknown channels; kept for safety
    ChannelSummary& c = s.channels[it->second];
    if (s.messages == 0 || m.log_time_ns < s.start_log_ns) s.start_log_ns = m.log_time_ns;
    s.end_log_ns = std::max(s.end_log_ns, m.log_time_ns);
    ++s.messages;
    if (c.messages == 0) c.first_publish_ns = m.publish_time_ns;
    c.last_publish_ns = m.publish_time_ns;
    ++c.messages;
    c.bytes += m.data.size();
    if (c.message_encoding != "cdr") return;
    if (c.topic == dds::kFramesTopic) {
      FrameSummary& f = s.frames;
      ++f.frames;
      if (!dds::from_cdr<idl::FramePubSubType>(m.data, frame)) {
        ++f.undecodable;
        add_problem(s, message_file_offset(m),
                    "frame message " + std::to_string(m.sequence) + " is not a CDR Frame sample");
        return;
      }
      std::string why;
      if (!check_frame(frame, decode_frames, scratch, why)) {
        ++f.undecodable;
        add_problem(s, message_file_offset(m), "frame seq " + std::to_string(frame.seq()) + ": " + why);
        return;
      }
      if (f.frames - f.undecodable == 1) {
        f.width = frame.width();
        f.height = frame.height();
        f.bits_per_pixel = frame.bits_per_pixel();
        first_stamp = static_cast<std::uint64_t>(frame.stamp_ns());
      }
      last_stamp = static_cast<std::uint64_t>(frame.stamp_ns());
      if (frame.encoding() == idl::FrameEncoding::ZLIB) ++f.zlib; else ++f.raw;
      f.raw_bytes += static_cast<std::uint64_t>(frame.step()) * frame.height();
      f.stored_bytes += frame.pixels().size();
    } else if (c.topic == dds::kStripEventsTopic) {
      if (!dds::from_cdr<idl::StripEventPubSubType>(m.data, event)) {
        add_problem(s, message_file_offset(m),
                    "strip event message " + std::to_string(m.sequence) + " is not a CDR StripEvent sample");
        return;
      }
      const std::string id = event.strip_id().to_string();
      if (event.kind() == idl::StripEventKind::HEAD_IN &&
          std::find(s.strips.begin(), s.strips.end(), id) == s.strips.end()) {
        s.strips.push_back(id);
      }
    }
  });
  if (!reread.ok() && s.status.ok()) s.status = reread;
  const std::uint64_t good = s.frames.frames - s.frames.undecodable;
  if (good >= 2 && last_stamp > first_stamp) {
    s.frame_rate_hz = static_cast<double>(good - 1) * 1e9 / static_cast<double>(last_stamp - first_stamp);
  }
  return s;
}

nlohmann::json to_json(const RecordingSummary& s) {
  using nlohmann::json;
  json channels = json::array();
  for (const auto& c : s.channels) {
    channels.push_back({{"id", c.id},
                        {"topic", c.topic},
                        {"schema", c.schema_name},
                        {"schema_encoding", c.schema_encoding},
                        {"message_encoding", c.message_encoding},
                        {"messages", c.messages},
                        {"bytes", c.bytes}});
  }
  json metadata = json::object();
  for (const auto& m : s.metadata) {
    json entries = json::object();
    for (const auto& [k, v] : m.entries) {
      // The stored texts (calibration, configurations) can be long: their size only.
      entries[k] = k == "text" ? json("(" + std::to_string(v.size()) + " bytes)") : json(v);
    }
    metadata[m.name] = entries;
  }
  const FrameSummary& f = s.frames;
  json problems = json::array();
  for (const auto& p : s.problems) problems.push_back({{"offset", p.offset}, {"message", p.what}});
  return {{"file", s.path},
          {"bytes", s.file_bytes},
          {"complete", s.complete},
          {"status", recording::to_string(s.status.error)},
          {"error", s.status.message},
          {"error_offset", s.status.offset},
          {"profile", s.profile},
          {"library", s.library},
          {"messages", s.messages},
          {"chunks", s.chunks},
          {"start_log_ns", s.start_log_ns},
          {"end_log_ns", s.end_log_ns},
          {"duration_s", s.duration_s()},
          {"channels", channels},
          {"frames",
           {{"count", f.frames},
            {"raw", f.raw},
            {"zlib", f.zlib},
            {"undecodable", f.undecodable},
            {"raw_bytes", f.raw_bytes},
            {"stored_bytes", f.stored_bytes},
            {"compression_ratio", f.compression_ratio()},
            {"width", f.width},
            {"height", f.height},
            {"bits_per_pixel", f.bits_per_pixel},
            {"rate_hz", s.frame_rate_hz}}},
          {"strips", s.strips},
          {"metadata", metadata},
          {"problems", problems},
          {"problem_count", s.problem_count}};
}

}  // namespace flatsight::tools
