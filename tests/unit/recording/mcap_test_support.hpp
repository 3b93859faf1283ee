#pragma once
// Shared by the recording tests: temporary files, sample messages, reading everything back.

#include <catch2/catch.hpp>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "flatsight/recording/mcap_reader.hpp"
#include "flatsight/recording/mcap_writer.hpp"

namespace flatsight::recording::test {

struct Msg {
  std::uint16_t channel = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time_ns = 0, publish_time_ns = 0;
  std::vector<std::uint8_t> data;
  bool operator==(const Msg&) const = default;
};

inline std::filesystem::path temp_path(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / "flatsight_recording_tests";
  std::filesystem::create_directories(dir);
  return dir / name;
}

inline std::vector<std::uint8_t> pattern(std::size_t n, std::uint32_t seed) {
  std::vector<std::uint8_t> v(n);
  std::uint32_t x = seed * 2654435761u + 1;
  for (auto& b : v) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    b = static_cast<std::uint8_t>(x);
  }
  return v;
}

inline std::vector<std::uint8_t> bytes_of(const std::string& s) {
  return std::vector<std::uint8_t>(s.begin(), s.end());
}

inline std::vector<Msg> read_all(const McapReader& reader, McapStatus* status = nullptr) {
  std::vector<Msg> out;
  const McapStatus st = reader.for_each_message([&](const McapMessageView& m) {
    out.push_back({m.channel_id, m.sequence, m.log_time_ns, m.publish_time_ns,
                   std::vector<std::uint8_t>(m.data.begin(), m.data.end())});
  });
  if (status) *status = st;
  return out;
}

inline std::vector<std::uint8_t> load(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(f), {});
}

inline void save(const std::filesystem::path& p, const std::vector<std::uint8_t>& bytes,
                 std::size_t n) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(n));
}

// Writes `messages` on three channels (two schemas) with the options, returns what was written.
inline std::vector<Msg> write_sample(const std::filesystem::path& p, const McapWriterOptions& options,
                                     int count, std::size_t max_size) {
  McapWriter w;
  REQUIRE(w.open(p.string(), options).ok());
  const auto idl = bytes_of("module flatsight { module idl { struct Frame { unsigned long seq; }; }; };");
  const std::uint16_t frame_schema = w.add_schema("flatsight::idl::Frame", "omgidl", idl);
  const std::uint16_t speed_schema = w.add_schema("flatsight::idl::SpeedSample", "omgidl", bytes_of("struct SpeedSample { double speed_mps; };"));
  REQUIRE(frame_schema == 1);
  REQUIRE(speed_schema == 2);
  const std::uint16_t frames = w.add_channel(frame_schema, "flatsight/frames", "cdr", {{"qos", "best_effort"}});
  const std::uint16_t speed = w.add_channel(speed_schema, "flatsight/speed", "cdr");
  const std::uint16_t raw = w.add_channel(0, "flatsight/raw", "application/octet-stream");
  REQUIRE(frames != 0);
  REQUIRE(speed != 0);
  REQUIRE(raw != 0);
  std::vector<Msg> written;
  for (int i = 0; i < count; ++i) {
    Msg m;
    m.channel = i % 3 == 0 ? frames : (i % 3 == 1 ? speed : raw);
    m.sequence = static_cast<std::uint32_t>(i);
    m.log_time_ns = 1'000'000'000ull + static_cast<std::uint64_t>(i) * 25'000'000ull;
    m.publish_time_ns = m.log_time_ns - 1000;
    const std::size_t size = i == 0 ? 0 : (static_cast<std::size_t>(i) * 7919u) % (max_size + 1);
    m.data = pattern(size, static_cast<std::uint32_t>(i));
    REQUIRE(w.write(m.channel, m.sequence, m.log_time_ns, m.publish_time_ns, m.data).ok());
    written.push_back(std::move(m));
  }
  REQUIRE(w.close().ok());
  return written;
}

}  // namespace flatsight::recording::test
