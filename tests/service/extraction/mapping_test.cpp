#include <catch2/catch.hpp>

#include <cstring>
#include <vector>

#include "mapping.hpp"

namespace fx = flatsight::extraction;
namespace idl = flatsight::idl;

namespace {

// A RAW frame whose first `saturated_rows` rows are white (1290 columns: not a multiple of the
// check's block length, so its tail is covered too).
idl::Frame frame_with_white_rows(int bits, int rows, int saturated_rows) {
  constexpr int kCols = 1290;
  const int bytes = bits > 8 ? 2 : 1;
  idl::Frame f;
  f.width(kCols);
  f.height(static_cast<std::uint32_t>(rows));
  f.step(static_cast<std::uint32_t>(kCols * bytes));
  f.bits_per_pixel(static_cast<std::uint8_t>(bits));
  f.pixel_format(bytes == 2 ? idl::PixelFormat::MONO16 : idl::PixelFormat::MONO8);
  f.encoding(idl::FrameEncoding::RAW);
  std::vector<std::uint8_t> pixels(static_cast<std::size_t>(rows) * f.step(), 10);
  const unsigned white = (1u << bits) - 1u;
  for (int r = 0; r < saturated_rows; ++r) {
    for (int c = 0; c < kCols; ++c) {
      std::uint8_t* p =
          pixels.data() + static_cast<std::size_t>(r) * f.step() + static_cast<std::size_t>(c * bytes);
      if (bytes == 1) {
        *p = static_cast<std::uint8_t>(white);
      } else {
        const auto v = static_cast<std::uint16_t>(white);
        std::memcpy(p, &v, 2);
      }
    }
  }
  f.pixels(std::move(pixels));
  return f;
}

}  // namespace

TEST_CASE("a frame more than half saturated is refused, one just under half is used", "[extraction]") {
  // The check samples every 8th row: of 64 rows, 8 are sampled; white rows 0..39 cover 5 of them
  // (more than half), white rows 0..31 cover 4 (exactly half: not more).
  for (const int bits : {8, 12, 16}) {
    INFO("bits " << bits);
    std::vector<std::uint8_t> storage;
    cv::Mat image;
    CHECK(fx::decode_frame(frame_with_white_rows(bits, 64, 40), 1290, 64, storage, image) ==
          fx::FrameDefect::kSaturated);
    CHECK(fx::decode_frame(frame_with_white_rows(bits, 64, 32), 1290, 64, storage, image) ==
          fx::FrameDefect::kNone);
    CHECK(image.type() == (bits > 8 ? CV_16UC1 : CV_8UC1));
  }
}

TEST_CASE("a 12-bit frame counts 4095 as saturated and 4094 as not", "[extraction]") {
  auto f = frame_with_white_rows(12, 16, 16);
  std::vector<std::uint8_t> storage;
  cv::Mat image;
  CHECK(fx::decode_frame(f, 1290, 16, storage, image) == fx::FrameDefect::kSaturated);
  for (std::size_t i = 0; i < f.pixels().size(); i += 2) f.pixels()[i] = 0xFE;  // 4094 little endian
  CHECK(fx::decode_frame(f, 1290, 16, storage, image) == fx::FrameDefect::kNone);
}

TEST_CASE("a frame declaring a row step beyond a frame's bound is refused before any allocation", "[extraction]") {
  // Found by tests/fuzz/frame_decoder_fuzz.cpp: a zlib frame of 256 x 8 with a step of 2.85e9
  // made decode_frame size its buffer to 22.8 GB.
  for (const auto encoding : {idl::FrameEncoding::ZLIB, idl::FrameEncoding::RAW}) {
    idl::Frame f = frame_with_white_rows(8, 8, 0);
    f.encoding(encoding);
    f.step(0xaa000010u);
    std::vector<std::uint8_t> storage;
    cv::Mat image;
    CHECK(fx::decode_frame(f, 1290, 8, storage, image) == fx::FrameDefect::kBadFormat);
    CHECK(storage.size() < 1000000);
    // The largest frame the IDL allows still passes the bound (then fails on its pixel count).
    f.step(static_cast<std::uint32_t>(idl::FRAME_MAX_BYTES / 8));
    CHECK(fx::decode_frame(f, 1290, 8, storage, image) == fx::FrameDefect::kTruncated);
  }
}
