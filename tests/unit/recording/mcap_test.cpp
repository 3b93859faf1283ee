#include <catch2/catch.hpp>

#include "flatsight/recording/mcap_reader.hpp"
#include "flatsight/recording/mcap_writer.hpp"
#include "mcap_test_support.hpp"

using namespace flatsight::recording;
using namespace flatsight::recording::test;

TEST_CASE("messages of 0 bytes to 3 MB on three channels come back bit for bit across many chunks",
          "[recording]") {
  const auto path = temp_path("round_trip.mcap");
  McapWriterOptions options;
  options.chunk_size_bytes = 64 * 1024;
  auto written = write_sample(path, options, 300, 20000);
  // A few MB message, and one exactly at the chunk target.
  {
    McapWriter w;
    REQUIRE(w.open(path.string(), options).ok());
    const auto ch = w.add_channel(0, "big", "application/octet-stream");
    const auto big = pattern(3u << 20, 7);
    const auto exact = pattern(64 * 1024, 8);
    REQUIRE(w.write(ch, 1, 10, 9, {}).ok());
    REQUIRE(w.write(ch, 2, 20, 19, big).ok());
    REQUIRE(w.write(ch, 3, 30, 29, exact).ok());
    REQUIRE(w.write(ch, 4, 40, 39, std::vector<std::uint8_t>{0x42}).ok());
    REQUIRE(w.close().ok());
    McapReader r;
    REQUIRE(r.open(path.string()).ok());
    const auto got = read_all(r);
    REQUIRE(got.size() == 4);
    CHECK(got[0].data.empty());
    CHECK(got[1].data == big);
    CHECK(got[2].data == exact);
    CHECK(got[3].data == std::vector<std::uint8_t>{0x42});
    CHECK(r.chunks().size() == 3);  // big alone, exact alone, the last at close
  }
  write_sample(path, options, 300, 20000);
  McapReader reader;
  const McapStatus st = reader.open(path.string());
  INFO(st.message);
  REQUIRE(st.ok());
  CHECK(reader.complete());
  CHECK(reader.profile() == "flatsight");
  CHECK(reader.library().rfind("flatsight ", 0) == 0);
  CHECK(reader.chunks().size() > 20);
  McapStatus read_status;
  const auto got = read_all(reader, &read_status);
  REQUIRE(read_status.ok());
  REQUIRE(got.size() == written.size());
  CHECK(got == written);

  REQUIRE(reader.schemas().size() == 2);
  CHECK(reader.schemas().at(1).name == "flatsight::idl::Frame");
  CHECK(reader.schemas().at(1).encoding == "omgidl");
  CHECK(reader.schemas().at(2).data == bytes_of("struct SpeedSample { double speed_mps; };"));
  REQUIRE(reader.channels().size() == 3);
  CHECK(reader.channels().at(1).topic == "flatsight/frames");
  CHECK(reader.channels().at(1).message_encoding == "cdr");
  CHECK(reader.channels().at(1).metadata == std::map<std::string, std::string>{{"qos", "best_effort"}});
  CHECK(reader.channels().at(3).schema_id == 0);
}

TEST_CASE("statistics count the messages per channel and the first and last log times",
          "[recording]") {
  const auto path = temp_path("statistics.mcap");
  McapWriterOptions options;
  options.chunk_size_bytes = 4096;
  const auto written = write_sample(path, options, 100, 500);
  McapReader reader;
  REQUIRE(reader.open(path.string()).ok());
  REQUIRE(reader.statistics().has_value());
  const McapStatistics& s = *reader.statistics();
  CHECK(s.message_count == 100);
  CHECK(s.schema_count == 2);
  CHECK(s.channel_count == 3);
  CHECK(s.chunk_count == reader.chunks().size());
  CHECK(s.message_start_time_ns == 1'000'000'000ull);
  CHECK(s.message_end_time_ns == 1'000'000'000ull + 99ull * 25'000'000ull);
  const std::map<std::uint16_t, std::uint64_t> expected{{1, 34}, {2, 33}, {3, 33}};
  CHECK(s.channel_message_counts == expected);
  CHECK(reader.counts().channel_message_counts == expected);
  CHECK(reader.counts().message_start_time_ns == s.message_start_time_ns);
  CHECK(reader.counts().message_end_time_ns == s.message_end_time_ns);
  std::uint64_t in_chunks = 0;
  for (const auto& c : reader.chunks()) in_chunks += c.message_count;
  CHECK(in_chunks == 100);
}

TEST_CASE("metadata records come back with their names and entries in order", "[recording]") {
  const auto path = temp_path("metadata.mcap");
  McapWriter w;
  REQUIRE(w.open(path.string()).ok());
  REQUIRE(w.add_metadata("recording", {{"line", "mill 2"}, {"operator", "A. B."}}).ok());
  const auto ch = w.add_channel(0, "t", "cdr");
  REQUIRE(w.write(ch, 0, 5, 5, bytes_of("x")).ok());
  REQUIRE(w.add_metadata("calibration", {}).ok());
  REQUIRE(w.close().ok());
  McapReader r;
  REQUIRE(r.open(path.string()).ok());
  REQUIRE(r.metadata().size() == 2);
  CHECK(r.metadata()[0].name == "recording");
  CHECK(r.metadata()[0].entries ==
        std::map<std::string, std::string>{{"line", "mill 2"}, {"operator", "A. B."}});
  CHECK(r.metadata()[1].name == "calibration");
  CHECK(r.metadata()[1].entries.empty());
  CHECK(r.statistics()->metadata_count == 2);
}

TEST_CASE("a file without chunks gives its loose messages in file order", "[recording]") {
  const auto path = temp_path("loose.mcap");
  McapWriterOptions options;
  options.use_chunks = false;
  const auto written = write_sample(path, options, 50, 3000);
  McapReader r;
  const auto st = r.open(path.string());
  INFO(st.message);
  REQUIRE(st.ok());
  CHECK(r.chunks().empty());
  CHECK(read_all(r) == written);
  CHECK(r.statistics()->message_count == 50);
}

TEST_CASE("an empty recording is a valid file with no messages", "[recording]") {
  const auto path = temp_path("no_messages.mcap");
  McapWriter w;
  REQUIRE(w.open(path.string()).ok());
  REQUIRE(w.close().ok());
  McapReader r;
  REQUIRE(r.open(path.string()).ok());
  CHECK(r.counts().message_count == 0);
  CHECK(read_all(r).empty());
}

TEST_CASE("the writer refuses unknown channels and schemas without damaging the file",
          "[recording]") {
  const auto path = temp_path("refuse.mcap");
  McapWriter w;
  REQUIRE(w.open(path.string()).ok());
  CHECK(w.add_channel(9, "t", "cdr") == 0);
  const auto ch = w.add_channel(0, "t", "cdr");
  CHECK(w.write(static_cast<std::uint16_t>(ch + 1), 0, 0, 0, {}).error == McapError::invalid_argument);
  CHECK(w.write(ch, 0, 0, 0, {}).ok());
  CHECK(w.add_schema_with_id(0, "s", "omgidl", {}).error == McapError::invalid_argument);
  REQUIRE(w.close().ok());
  McapReader r;
  CHECK(r.open(path.string()).ok());
  McapWriterOptions bad;
  bad.chunk_size_bytes = 0;
  std::string error;
  CHECK_FALSE(bad.validate(&error));
  CHECK(error.find("chunk_size_bytes") != std::string::npos);
}

TEST_CASE("fsync after every chunk gives the same file", "[recording]") {
  const auto a = temp_path("nosync.mcap");
  const auto b = temp_path("sync.mcap");
  McapWriterOptions options;
  options.chunk_size_bytes = 8192;
  write_sample(a, options, 60, 1000);
  options.fsync = FsyncPolicy::every_chunk;
  write_sample(b, options, 60, 1000);
  CHECK(load(a) == load(b));
}

TEST_CASE("with direct_io the file holds the same bytes as without it, after every call and at close",
          "[recording]") {
  const auto direct_path = temp_path("direct.mcap");
  const auto cached_path = temp_path("cached.mcap");
  McapWriterOptions direct, cached;
  direct.direct_io = true;
  cached.direct_io = false;
  direct.chunk_size_bytes = cached.chunk_size_bytes = 100 * 1000;  // chunks end anywhere in a 4 KiB block
  McapWriter a, b;
  REQUIRE(a.open(direct_path.string(), direct).ok());
  REQUIRE(b.open(cached_path.string(), cached).ok());
  const auto schema = bytes_of("struct Frame { sequence<octet> pixels; };");
  REQUIRE(a.add_schema("flatsight::idl::Frame", "omgidl", schema) == 1);
  REQUIRE(b.add_schema("flatsight::idl::Frame", "omgidl", schema) == 1);
  REQUIRE(a.add_channel(1, "flatsight/frames", "cdr") == 1);
  REQUIRE(b.add_channel(1, "flatsight/frames", "cdr") == 1);
  CHECK(load(direct_path) == load(cached_path));
  for (std::uint32_t i = 0; i < 60; ++i) {
    const auto message = pattern(1 + (i * 7919u) % 150000, i);
    REQUIRE(a.write(1, i, 100 + i, 50 + i, message).ok());
    REQUIRE(b.write(1, i, 100 + i, 50 + i, message).ok());
    if (i % 7 == 0) {
      REQUIRE(a.add_metadata("m", {{"i", std::to_string(i)}}).ok());
      REQUIRE(b.add_metadata("m", {{"i", std::to_string(i)}}).ok());
    }
    // What a reader (or a crash) finds in the file while it is open: the same bytes.
    CHECK(a.bytes_written() == b.bytes_written());
    CHECK(load(direct_path) == load(cached_path));
  }
  REQUIRE(a.close().ok());
  REQUIRE(b.close().ok());
  const auto bytes = load(direct_path);
  CHECK(bytes == load(cached_path));
  McapReader r;
  REQUIRE(r.open(direct_path.string()).ok());
  CHECK(read_all(r).size() == 60);
  std::filesystem::remove(direct_path);
  std::filesystem::remove(cached_path);
}
