// The frames' zlib-stream codec: ISA-L's output inflates with plain zlib bit for bit, and a
// damaged, short or long stream is refused with its reason.
#include <catch2/catch.hpp>

#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "flatsight/recording/frame_codec.hpp"

using flatsight::recording::decode_zlib;
using flatsight::recording::encode_zlib;

namespace {

std::vector<std::uint8_t> noisy_frame(std::size_t size, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(20.0, 4.0);
  std::vector<std::uint8_t> f(size);
  for (std::size_t i = 0; i < size; ++i) {
    const double v = noise(rng) + ((i % 1280) > 600 && (i % 1280) < 610 ? 200.0 : 0.0);
    f[i] = static_cast<std::uint8_t>(std::clamp(v, 0.0, 255.0));
  }
  return f;
}

}  // namespace

TEST_CASE("every level's stream inflates with plain zlib to the frame bit for bit", "[recording][codec]") {
  const auto raw = noisy_frame(1280 * 64, 7);
  for (int level = 0; level <= 3; ++level) {
    std::vector<std::uint8_t> z;
    REQUIRE(encode_zlib(raw, z, level));
    CHECK(z.size() < raw.size());
    std::vector<std::uint8_t> back(raw.size());
    uLongf n = back.size();
    REQUIRE(uncompress(back.data(), &n, z.data(), z.size()) == Z_OK);
    CHECK(n == raw.size());
    CHECK(back == raw);
    std::vector<std::uint8_t> ours;
    REQUIRE(decode_zlib(z, raw.size(), ours));
    CHECK(ours == raw);
  }
}

TEST_CASE("an empty frame and incompressible bytes round-trip", "[recording][codec]") {
  std::vector<std::uint8_t> z, back;
  REQUIRE(encode_zlib({}, z));
  REQUIRE(decode_zlib(z, 0, back));
  CHECK(back.empty());
  std::mt19937 rng(3);
  std::vector<std::uint8_t> random(200000);
  for (auto& b : random) b = static_cast<std::uint8_t>(rng());
  REQUIRE(encode_zlib(random, z));
  REQUIRE(decode_zlib(z, random.size(), back));
  CHECK(back == random);
}

TEST_CASE("the stream written into a kept buffer is the same, and a buffer too small is refused", "[recording][codec]") {
  const auto raw = noisy_frame(1280 * 48, 5);
  std::vector<std::uint8_t> z;
  REQUIRE(encode_zlib(raw, z, 1));
  std::vector<std::uint8_t> kept(flatsight::recording::zlib_bound(raw.size()), 0xAB);
  const std::size_t n = encode_zlib(raw, std::span<std::uint8_t>(kept), 1);
  REQUIRE(n == z.size());
  CHECK(std::equal(z.begin(), z.end(), kept.begin()));
  // Again into the same bytes (what the recorder's workers do frame after frame).
  CHECK(encode_zlib(raw, std::span<std::uint8_t>(kept), 1) == n);
  CHECK(std::equal(z.begin(), z.end(), kept.begin()));
  std::vector<std::uint8_t> small(flatsight::recording::zlib_bound(raw.size()) - 1);
  CHECK(encode_zlib(raw, std::span<std::uint8_t>(small), 1) == 0);
  CHECK(encode_zlib(raw, std::span<std::uint8_t>(kept), 4) == 0);
}

TEST_CASE("a level out of range is refused", "[recording][codec]") {
  std::vector<std::uint8_t> z = {1, 2, 3};
  const std::vector<std::uint8_t> raw(100, 5);
  CHECK_FALSE(encode_zlib(raw, z, 4));
  CHECK(z.empty());
  CHECK_FALSE(encode_zlib(raw, z, -1));
}

TEST_CASE("damaged, truncated, long and short streams are refused with the reason", "[recording][codec]") {
  const auto raw = noisy_frame(50000, 11);
  std::vector<std::uint8_t> z, back;
  REQUIRE(encode_zlib(raw, z));
  std::string why;
  SECTION("expected size larger than the stream gives") {
    CHECK_FALSE(decode_zlib(z, raw.size() + 1, back, &why));
    CHECK(why.find("expected") != std::string::npos);
  }
  SECTION("expected size smaller than the stream gives") {
    CHECK_FALSE(decode_zlib(z, raw.size() - 1, back, &why));
    CHECK(why.find("more than") != std::string::npos);
  }
  SECTION("truncated") {
    z.resize(z.size() / 2);
    CHECK_FALSE(decode_zlib(z, raw.size(), back, &why));
    CHECK(why.find("early") != std::string::npos);
  }
  SECTION("a flipped byte in the adler32 trailer") {
    z.back() ^= 0x40;
    CHECK_FALSE(decode_zlib(z, raw.size(), back, &why));
    CHECK(why.find("damaged") != std::string::npos);
  }
  SECTION("bytes after the stream") {
    z.push_back(0);
    CHECK_FALSE(decode_zlib(z, raw.size(), back, &why));
    CHECK(why.find("after the end") != std::string::npos);
  }
  SECTION("not a zlib stream") {
    const std::vector<std::uint8_t> junk(64, 0xAB);
    CHECK_FALSE(decode_zlib(junk, raw.size(), back, &why));
    CHECK(why.find("damaged") != std::string::npos);
  }
}
