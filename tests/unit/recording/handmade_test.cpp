// Files built byte by byte here, as the MCAP spec draws them, for what McapWriter never writes.
#include <catch2/catch.hpp>

#include <zlib.h>

#include <array>
#include <string>

#include "flatsight/recording/mcap_reader.hpp"
#include "mcap_test_support.hpp"

using namespace flatsight::recording;
using namespace flatsight::recording::test;

namespace {

constexpr std::array<std::uint8_t, 8> kMagic = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

// A file under construction (starts with the magic), or with `empty`, a record's content.
struct Bytes {
  std::vector<std::uint8_t> v;
  explicit Bytes(bool empty = false) {
    if (!empty) v.assign(kMagic.begin(), kMagic.end());
  }
  void le(std::uint64_t x, int n) {
    for (int i = 0; i < n; ++i) v.push_back(static_cast<std::uint8_t>(x >> (8 * i)));
  }
  void str(const std::string& s) {
    le(s.size(), 4);
    v.insert(v.end(), s.begin(), s.end());
  }
  // One record: opcode, length, content built by `body` into a fresh Bytes.
  template <class F>
  void record(std::uint8_t op, F body) {
    Bytes c(true);
    body(c);
    v.push_back(op);
    le(c.v.size(), 8);
    v.insert(v.end(), c.v.begin(), c.v.end());
  }
  void header() {
    record(0x01, [](Bytes& c) { c.str(""); c.str("handmade"); });
  }
  void schema(std::uint16_t id, const std::string& name) {
    record(0x03, [&](Bytes& c) { c.le(id, 2); c.str(name); c.str("omgidl"); c.le(0, 4); });
  }
  void channel(std::uint16_t id, std::uint16_t schema, const std::string& topic) {
    record(0x04, [&](Bytes& c) { c.le(id, 2); c.le(schema, 2); c.str(topic); c.str("cdr"); c.le(0, 4); });
  }
  void message(std::uint16_t channel, std::uint32_t seq, const std::string& data) {
    record(0x05, [&](Bytes& c) {
      c.le(channel, 2); c.le(seq, 4); c.le(100 + seq, 8); c.le(90 + seq, 8);
      c.v.insert(c.v.end(), data.begin(), data.end());
    });
  }
  void footer_and_magic() {
    record(0x02, [](Bytes& c) { c.le(0, 8); c.le(0, 8); c.le(0, 4); });
    v.insert(v.end(), kMagic.begin(), kMagic.end());
  }
};

McapStatus open_bytes(McapReader& r, const Bytes& b, const std::string& name) {
  const auto path = temp_path(name);
  save(path, b.v, b.v.size());
  return r.open(path.string());
}

}  // namespace

TEST_CASE("a file of loose records with no DataEnd or summary, as the spec draws it, is read",
          "[recording]") {
  Bytes b;
  b.header();
  b.schema(1, "A");
  b.channel(1, 1, "one");
  b.message(1, 0, "first");
  b.channel(2, 0, "two");
  b.message(2, 1, "");
  b.record(0x81, [](Bytes& c) { c.str("an application's own record: skipped"); });
  b.message(1, 2, "third");
  b.footer_and_magic();
  McapReader r;
  const McapStatus st = open_bytes(r, b, "handmade_loose.mcap");
  INFO(st.message);
  REQUIRE(st.ok());
  CHECK(r.profile().empty());
  CHECK(r.library() == "handmade");
  const auto got = read_all(r);
  REQUIRE(got.size() == 3);
  CHECK(got[0] == Msg{1, 0, 100, 90, bytes_of("first")});
  CHECK(got[1] == Msg{2, 1, 101, 91, {}});
  CHECK(got[2] == Msg{1, 2, 102, 92, bytes_of("third")});
  CHECK_FALSE(r.statistics().has_value());
}

TEST_CASE("a schema with the reserved id 0 is ignored, as the spec asks", "[recording]") {
  Bytes b;
  b.header();
  b.schema(0, "ignored");
  b.channel(1, 0, "t");
  b.message(1, 0, "x");
  b.footer_and_magic();
  McapReader r;
  REQUIRE(open_bytes(r, b, "handmade_schema0.mcap").ok());
  CHECK(r.schemas().empty());
  CHECK(read_all(r).size() == 1);
}

TEST_CASE("a channel defined again differently, or used before it is defined, is malformed",
          "[recording]") {
  {
    Bytes b;
    b.header();
    b.channel(1, 0, "t");
    const std::size_t at = b.v.size();
    b.channel(1, 0, "another topic");
    b.footer_and_magic();
    McapReader r;
    const McapStatus st = open_bytes(r, b, "handmade_redefined.mcap");
    CHECK(st.error == McapError::malformed);
    CHECK(st.offset == at);
    CHECK(st.message.find("channel 1 is defined again, differently") != std::string::npos);
  }
  {
    Bytes b;
    b.header();
    const std::size_t at = b.v.size();
    b.message(7, 0, "x");
    b.footer_and_magic();
    McapReader r;
    const McapStatus st = open_bytes(r, b, "handmade_undefined.mcap");
    CHECK(st.error == McapError::malformed);
    CHECK(st.offset == at);
    CHECK(st.message.find("message on channel 7, not defined before it") != std::string::npos);
  }
  {
    Bytes b;
    b.header();
    b.channel(1, 3, "t");
    b.footer_and_magic();
    McapReader r;
    CHECK(open_bytes(r, b, "handmade_noschema.mcap").error == McapError::malformed);
  }
}

TEST_CASE("a compressed chunk is reported as unsupported, not as corrupt", "[recording]") {
  Bytes b;
  b.header();
  const std::size_t at = b.v.size();
  b.record(0x06, [](Bytes& c) {
    c.le(0, 8); c.le(0, 8); c.le(10, 8); c.le(0, 4); c.str("zstd"); c.le(3, 8);
    for (std::uint8_t x = 1; x <= 3; ++x) c.v.push_back(x);
  });
  b.footer_and_magic();
  McapReader r;
  const McapStatus st = open_bytes(r, b, "handmade_zstd.mcap");
  CHECK(st.error == McapError::unsupported);
  CHECK(st.offset == at);
  CHECK(st.message.find("chunk compression 'zstd' is not supported") != std::string::npos);
}

TEST_CASE("a record longer than the file is truncation, at the record's offset", "[recording]") {
  Bytes b;
  b.header();
  const std::size_t at = b.v.size();
  b.v.push_back(0x05);
  for (int i = 0; i < 8; ++i) b.v.push_back(0xff);
  McapReader r;
  const McapStatus st = open_bytes(r, b, "handmade_long.mcap");
  CHECK(st.error == McapError::truncated);
  CHECK(st.offset == at);
  CHECK(st.message.find("extends past the end of the file") != std::string::npos);
}

TEST_CASE("schemas and channels defined inside a chunk count only if the chunk is valid",
          "[recording]") {
  for (const bool good_crc : {true, false}) {
    Bytes records(true);
    records.schema(1, "A");
    records.channel(1, 1, "inside");
    records.message(1, 0, "in a chunk");
    const auto crc = static_cast<std::uint32_t>(::crc32(0, records.v.data(), static_cast<uInt>(records.v.size())));
    Bytes b;
    b.header();
    b.record(0x06, [&](Bytes& c) {
      c.le(100, 8); c.le(100, 8); c.le(records.v.size(), 8); c.le(good_crc ? crc : crc ^ 1u, 4);
      c.str(""); c.le(records.v.size(), 8);
      c.v.insert(c.v.end(), records.v.begin(), records.v.end());
    });
    b.footer_and_magic();
    McapReader r;
    const McapStatus st = open_bytes(r, b, "handmade_chunk.mcap");
    INFO(st.message);
    if (good_crc) {
      REQUIRE(st.ok());
      CHECK(r.channels().at(1).topic == "inside");
      CHECK(r.schemas().at(1).name == "A");
      CHECK(read_all(r) == std::vector<Msg>{Msg{1, 0, 100, 90, bytes_of("in a chunk")}});
    } else {
      CHECK(st.error == McapError::crc_mismatch);
      CHECK(r.channels().empty());
      CHECK(r.schemas().empty());
      CHECK(r.counts().message_count == 0);
      CHECK(read_all(r).empty());
    }
  }
}
