#include <catch2/catch.hpp>

#include <string>

#include "flatsight/recording/mcap_reader.hpp"
#include "flatsight/recording/recover.hpp"
#include "mcap_test_support.hpp"

using namespace flatsight::recording;
using namespace flatsight::recording::test;

namespace {

struct Sample {
  std::vector<Msg> messages;
  std::vector<std::uint8_t> bytes;
  std::vector<McapChunkInfo> chunks;
};

Sample make_sample(const std::string& name, int count = 120, std::size_t max_size = 600) {
  const auto path = temp_path(name);
  McapWriterOptions options;
  options.chunk_size_bytes = 4096;
  Sample s;
  s.messages = write_sample(path, options, count, max_size);
  s.bytes = load(path);
  McapReader r;
  REQUIRE(r.open(path.string()).ok());
  s.chunks = r.chunks();
  return s;
}

// The messages of the chunks that end at or before `cut`.
std::vector<Msg> expected_before(const Sample& s, std::uint64_t cut) {
  std::size_t n = 0;
  for (const auto& c : s.chunks)
    if (c.offset + c.length <= cut) n += c.message_count;
  return std::vector<Msg>(s.messages.begin(), s.messages.begin() + static_cast<long>(n));
}

}  // namespace

TEST_CASE("a file cut at any point reads up to its last complete chunk, and recover makes it whole",
          "[recording]") {
  const Sample s = make_sample("cut_source.mcap");
  REQUIRE(s.chunks.size() >= 5);
  const auto cut_path = temp_path("cut.mcap");
  const auto fixed_path = temp_path("cut_recovered.mcap");
  // Every byte near chunk boundaries and the file's ends, a stride elsewhere.
  std::vector<std::uint64_t> cuts;
  for (std::uint64_t c = 0; c < s.bytes.size(); c += 37) cuts.push_back(c);
  for (const auto& c : s.chunks)
    for (std::uint64_t d = 0; d < 12; ++d) {
      cuts.push_back(c.offset + d);
      cuts.push_back(c.offset + c.length - d);
      cuts.push_back(c.offset + c.length + d);
    }
  for (std::uint64_t d = 1; d <= 300 && d < s.bytes.size(); ++d) cuts.push_back(s.bytes.size() - d);
  int recovered = 0;
  for (const std::uint64_t cut : cuts) {
    if (cut >= s.bytes.size()) continue;
    save(cut_path, s.bytes, cut);
    McapReader r;
    const McapStatus st = r.open(cut_path.string());
    INFO("cut at " << cut << ": " << st.message);
    REQUIRE_FALSE(st.ok());
    CHECK(st.message.find(cut_path.string() + ": ") == 0);
    if (cut == 0) {
      CHECK(st.error == McapError::empty);
      continue;
    }
    CHECK(st.error == McapError::truncated);
    McapStatus read_status;
    const auto got = read_all(r, &read_status);
    REQUIRE(read_status.ok());
    CHECK(got == expected_before(s, cut));
    if (cut % 5 != 0 && cut + 300 < s.bytes.size()) continue;  // recover a fifth of the cuts (and all near the end)
    const RecoverResult rr = recover(cut_path.string(), fixed_path.string());
    if (cut < 8 + 9) {  // no complete Header: nothing to recover
      CHECK_FALSE(rr.status.ok());
      continue;
    }
    INFO(rr.status.message);
    REQUIRE(rr.status.ok());
    CHECK(rr.damage.error == McapError::truncated);
    CHECK(rr.messages_kept == got.size());
    McapReader fixed;
    const McapStatus fst = fixed.open(fixed_path.string());
    INFO(fst.message);
    REQUIRE(fst.ok());
    CHECK(read_all(fixed) == got);
    CHECK(fixed.channels().size() == r.channels().size());
    CHECK(fixed.schemas().size() == r.schemas().size());
    ++recovered;
  }
  CHECK(recovered > 50);
}

TEST_CASE("a flipped byte in a chunk gives a CRC error naming the chunk's offset", "[recording]") {
  Sample s = make_sample("flip_source.mcap");
  const McapChunkInfo& chunk = s.chunks[2];
  auto bytes = s.bytes;
  bytes[chunk.offset + chunk.length - 10] ^= 0x01;  // inside a message's data, near the chunk's end
  const auto path = temp_path("flipped.mcap");
  save(path, bytes, bytes.size());
  McapReader r;
  const McapStatus st = r.open(path.string());
  CHECK(st.error == McapError::crc_mismatch);
  CHECK(st.offset == chunk.offset);
  CHECK(st.message.find(path.string() + ": offset " + std::to_string(chunk.offset) +
                        ": chunk CRC mismatch (stored 0x") == 0);
  // The two chunks before it are still readable.
  CHECK(read_all(r) == expected_before(s, chunk.offset));

  const auto fixed_path = temp_path("flipped_recovered.mcap");
  const RecoverResult rr = recover(path.string(), fixed_path.string());
  REQUIRE(rr.status.ok());
  CHECK(rr.damage.offset == chunk.offset);
  CHECK(rr.chunks_kept == 2);
  CHECK(rr.messages_kept == s.chunks[0].message_count + s.chunks[1].message_count);
  McapReader fixed;
  CHECK(fixed.open(fixed_path.string()).ok());
}

TEST_CASE("a flipped byte outside the chunks gives the data section or summary CRC error",
          "[recording]") {
  Sample s = make_sample("flip2_source.mcap");
  const auto path = temp_path("flipped2.mcap");
  {
    // The topic of the first channel, before the first chunk.
    auto bytes = s.bytes;
    const std::string topic = "flatsight/frames";
    const auto at = std::search(bytes.begin(), bytes.end(), topic.begin(), topic.end());
    REQUIRE(at != bytes.end());
    *at = 'F';
    save(path, bytes, bytes.size());
    McapReader r;
    const McapStatus st = r.open(path.string());
    CHECK(st.error == McapError::crc_mismatch);
    CHECK(st.message.find("data section CRC mismatch") != std::string::npos);
  }
  {
    // The last byte of the summary (a SummaryOffset's group length) before the Footer.
    auto bytes = s.bytes;
    const std::size_t footer = bytes.size() - 8 - 29;
    bytes[footer - 1] ^= 0x80;
    save(path, bytes, bytes.size());
    McapReader r;
    const McapStatus st = r.open(path.string());
    CHECK(st.error == McapError::crc_mismatch);
    CHECK(st.offset == footer);
    CHECK(st.message.find("summary CRC mismatch") != std::string::npos);
    CHECK(read_all(r) == s.messages);  // the data section itself is whole
  }
}

TEST_CASE("a file that is not MCAP, an empty file and a missing file are clean errors",
          "[recording]") {
  const auto path = temp_path("not_mcap.mcap");
  const auto text = bytes_of("P6\n640 480\n255\nthis is an image, not a recording");
  save(path, text, text.size());
  McapReader r;
  McapStatus st = r.open(path.string());
  CHECK(st.error == McapError::not_mcap);
  CHECK(st.message == path.string() + ": offset 0: not an MCAP file: bad magic");
  CHECK_FALSE(r.has_header());
  CHECK(read_all(r).empty());

  save(path, text, 0);
  st = r.open(path.string());
  CHECK(st.error == McapError::empty);
  CHECK(st.message.find("empty file") != std::string::npos);

  st = r.open(temp_path("does_not_exist.mcap").string());
  CHECK(st.error == McapError::io);
  CHECK(st.message.find("cannot open") != std::string::npos);

  const RecoverResult rr = recover(path.string(), temp_path("nothing.mcap").string());
  CHECK(rr.status.error == McapError::empty);
}

TEST_CASE("a file of a future major version is refused by its version, not as garbage",
          "[recording]") {
  Sample s = make_sample("future_source.mcap", 10, 100);
  auto bytes = s.bytes;
  bytes[5] = '1';
  const auto path = temp_path("future.mcap");
  save(path, bytes, bytes.size());
  McapReader r;
  const McapStatus st = r.open(path.string());
  CHECK(st.error == McapError::unsupported_version);
  CHECK(st.message.find("MCAP major version '1' is not supported") != std::string::npos);
}

TEST_CASE("zeros where records should be (a crash that left a hole) are a clean error",
          "[recording]") {
  Sample s = make_sample("zeros_source.mcap");
  auto bytes = s.bytes;
  const McapChunkInfo& chunk = s.chunks[3];
  std::fill(bytes.begin() + static_cast<long>(chunk.offset), bytes.end(), 0);
  const auto path = temp_path("zeros.mcap");
  save(path, bytes, bytes.size());
  McapReader r;
  const McapStatus st = r.open(path.string());
  CHECK(st.error == McapError::malformed);
  CHECK(st.offset == chunk.offset);
  CHECK(read_all(r) == expected_before(s, chunk.offset));
}

TEST_CASE("random corrupt bytes never crash the reader", "[recording]") {
  Sample s = make_sample("random_source.mcap", 60, 300);
  const auto path = temp_path("random.mcap");
  std::uint32_t x = 12345;
  for (int round = 0; round < 300; ++round) {
    auto bytes = s.bytes;
    for (int k = 0; k < 1 + round % 4; ++k) {
      x = x * 1664525u + 1013904223u;
      bytes[x % bytes.size()] ^= static_cast<std::uint8_t>(1 + (x >> 24) % 255);
    }
    save(path, bytes, bytes.size());
    McapReader r;
    const McapStatus st = r.open(path.string());
    const auto got = read_all(r);
    // Whatever the reader accepts is a prefix of what was written.
    REQUIRE(got.size() <= s.messages.size());
    CHECK(std::equal(got.begin(), got.end(), s.messages.begin()));
    if (st.ok()) CHECK(got.size() == s.messages.size());
  }
}
