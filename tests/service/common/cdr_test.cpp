// Samples as CDR bytes and back (what a recording stores), and the topic/IDL table of recordings.
#include <catch2/catch.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include <flatsight/idl/FramePubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>

#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/topic_types.hpp"

namespace idl = flatsight::idl;
using flatsight::dds::from_cdr;
using flatsight::dds::to_cdr;

TEST_CASE("a frame round-trips through its CDR bytes, encapsulation header first", "[service][cdr]") {
  idl::Frame f;
  f.seq(42);
  f.stamp_ns(-7);
  f.width(3);
  f.height(2);
  f.step(3);
  f.bits_per_pixel(8);
  f.encoding(idl::FrameEncoding::ZLIB);
  f.source("recording");
  f.pixels({1, 2, 3, 4, 5, 6});
  std::vector<std::uint8_t> bytes;
  REQUIRE(to_cdr<idl::FramePubSubType>(f, bytes));
  REQUIRE(bytes.size() > 4);
  CHECK(bytes[0] == 0x00);
  CHECK(bytes[1] == 0x01);  // CDR_LE
  idl::Frame back;
  REQUIRE(from_cdr<idl::FramePubSubType>(bytes, back));
  CHECK(back == f);
}

TEST_CASE("bytes that are not a sample of the type are refused, never thrown", "[service][cdr]") {
  idl::SpeedSample s;
  s.seq(1);
  s.speed_mps(2.5);
  s.source("emulator");
  std::vector<std::uint8_t> bytes;
  REQUIRE(to_cdr<idl::SpeedSamplePubSubType>(s, bytes));
  idl::SpeedSample back;
  CHECK_FALSE(from_cdr<idl::SpeedSamplePubSubType>(std::vector<std::uint8_t>{0, 1}, back));
  bytes.resize(bytes.size() - 6);  // the string cut
  CHECK_FALSE(from_cdr<idl::SpeedSamplePubSubType>(bytes, back));
  std::vector<std::uint8_t> huge_length = {0, 1, 0, 0, 1, 0, 0, 0, 0xFF, 0xFF, 0xFF, 0x7F};
  idl::Frame f;
  CHECK_FALSE(from_cdr<idl::FramePubSubType>(huge_length, f));
}

TEST_CASE("every flatsight topic names its type and the IDL text that defines it", "[service][cdr]") {
  REQUIRE(flatsight::dds::topic_types().size() == 9);
  for (const auto& t : flatsight::dds::topic_types()) {
    const std::string_view text = flatsight::dds::idl_text(t.idl_file);
    INFO(t.topic);
    REQUIRE_FALSE(text.empty());
    const std::string_view struct_name = t.type_name.substr(t.type_name.rfind(':') + 1);
    CHECK(text.find("struct " + std::string(struct_name)) != std::string_view::npos);
  }
  CHECK(flatsight::dds::topic_type_of("flatsight/speed")->type_name == "flatsight::idl::SpeedSample");
  CHECK(flatsight::dds::topic_type_of("flatsight/nope") == nullptr);
  CHECK(flatsight::dds::idl_text("Nope.idl").empty());
}
