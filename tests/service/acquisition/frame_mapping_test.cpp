#include <catch2/catch.hpp>

#include <cstring>

#include <opencv2/core.hpp>

#include "flatsight/acquisition/frame_mapping.hpp"
#include "flatsight/recording/frame_codec.hpp"

using flatsight::acquisition::mat_to_frame;
namespace idl = flatsight::idl;

TEST_CASE("an 8-bit image becomes a packed MONO8 frame with every pixel in place", "[acquisition]") {
  cv::Mat big(20, 40, CV_8UC1);
  cv::randu(big, 0, 256);
  const cv::Mat roi = big(cv::Rect(3, 2, 17, 11));  // not continuous: rows are 40 bytes apart
  REQUIRE_FALSE(roi.isContinuous());
  idl::Frame frame;
  std::string error;
  REQUIRE(mat_to_frame(roi, 8, frame, &error));
  CHECK(frame.width() == 17);
  CHECK(frame.height() == 11);
  CHECK(frame.step() == 17);
  CHECK(frame.bits_per_pixel() == 8);
  CHECK(frame.pixel_format() == idl::PixelFormat::MONO8);
  CHECK(frame.encoding() == idl::FrameEncoding::RAW);
  REQUIRE(frame.pixels().size() == 17u * 11u);
  for (int r = 0; r < 11; ++r)
    for (int c = 0; c < 17; ++c) REQUIRE(frame.pixels()[r * 17 + c] == roi.at<std::uint8_t>(r, c));
}

TEST_CASE("a 12-bit image becomes a little-endian MONO16 frame", "[acquisition]") {
  cv::Mat image(4, 5, CV_16UC1);
  cv::randu(image, 0, 4096);
  image.at<std::uint16_t>(1, 2) = 0x0ABC;
  idl::Frame frame;
  std::string error;
  REQUIRE(mat_to_frame(image, 12, frame, &error));
  CHECK(frame.pixel_format() == idl::PixelFormat::MONO16);
  CHECK(frame.bits_per_pixel() == 12);
  CHECK(frame.step() == 10);
  const std::size_t at = 1 * 10 + 2 * 2;
  CHECK(frame.pixels()[at] == 0xBC);
  CHECK(frame.pixels()[at + 1] == 0x0A);
}

TEST_CASE("a colour image is mapped to grey and an unsupported one is refused with a reason",
          "[acquisition]") {
  cv::Mat colour(3, 3, CV_8UC3, cv::Scalar(10, 20, 30));
  idl::Frame frame;
  std::string error;
  REQUIRE(mat_to_frame(colour, 8, frame, &error));
  CHECK(frame.pixel_format() == idl::PixelFormat::MONO8);
  CHECK(frame.pixels().size() == 9u);
  cv::Mat floats(3, 3, CV_32FC1, cv::Scalar(0.5));
  CHECK_FALSE(mat_to_frame(floats, 8, frame, &error));
  CHECK(error.find("unsupported") != std::string::npos);
  cv::Mat sixteen(3, 3, CV_16UC1, cv::Scalar(1));
  CHECK_FALSE(mat_to_frame(sixteen, 9, frame, &error));
  CHECK(error.find("10, 12 or 16") != std::string::npos);
}

TEST_CASE("a frame sent zlib-compressed keeps every field and inflates to its pixels", "[acquisition]") {
  cv::Mat image(64, 96, CV_8UC1, cv::Scalar(3));
  cv::randu(image(cv::Rect(0, 20, 96, 8)), 0, 256);  // a noisy band in a flat frame
  idl::Frame raw;
  std::string error;
  REQUIRE(mat_to_frame(image, 8, raw, &error));
  raw.seq(41);
  raw.stamp_ns(123456789);
  raw.exposure_us(250.0);
  raw.rate_hz(200.0);
  raw.source("emulator");
  idl::Frame z;
  REQUIRE(flatsight::acquisition::encode_frame_zlib(raw, 1, z));
  CHECK(z.encoding() == idl::FrameEncoding::ZLIB);
  CHECK(z.pixels().size() < raw.pixels().size());
  CHECK(z.seq() == 41);
  CHECK(z.stamp_ns() == 123456789);
  CHECK(z.width() == 96);
  CHECK(z.height() == 64);
  CHECK(z.step() == 96);
  CHECK(z.bits_per_pixel() == 8);
  CHECK(z.exposure_us() == 250.0);
  CHECK(z.rate_hz() == 200.0);
  CHECK(z.source() == "emulator");
  std::vector<std::uint8_t> back;
  REQUIRE(flatsight::recording::decode_zlib(z.pixels(), raw.pixels().size(), back, &error));
  CHECK(back == raw.pixels());
  // A frame already encoded is not encoded twice.
  idl::Frame again;
  CHECK_FALSE(flatsight::acquisition::encode_frame_zlib(z, 1, again));
}

TEST_CASE("a frame cut to a region of rows keeps every field, says its first row and combines with zlib",
          "[acquisition]") {
  cv::Mat image(64, 96, CV_8UC1);
  cv::randu(image, 0, 256);
  idl::Frame raw;
  std::string error;
  REQUIRE(mat_to_frame(image, 8, raw, &error));
  CHECK(raw.row_offset() == 0);
  raw.seq(7);
  raw.stamp_ns(99);
  raw.source("emulator");
  idl::Frame roi;
  REQUIRE(flatsight::acquisition::crop_frame_rows(raw, 20, 30, roi, &error));
  CHECK(roi.height() == 30);
  CHECK(roi.row_offset() == 20);
  CHECK(roi.width() == 96);
  CHECK(roi.step() == 96);
  CHECK(roi.seq() == 7);
  CHECK(roi.stamp_ns() == 99);
  CHECK(roi.source() == "emulator");
  REQUIRE(roi.pixels().size() == 30u * 96u);
  CHECK(std::memcmp(roi.pixels().data(), image.ptr(20), roi.pixels().size()) == 0);
  idl::Frame z;
  REQUIRE(flatsight::acquisition::encode_frame_zlib(roi, 1, z));
  CHECK(z.row_offset() == 20);
  CHECK(z.height() == 30);
  // The last row may be the frame's last; one more is refused naming the keys and the values.
  CHECK(flatsight::acquisition::crop_frame_rows(raw, 34, 30, roi, &error));
  CHECK_FALSE(flatsight::acquisition::crop_frame_rows(raw, 35, 30, roi, &error));
  CHECK(error.find("frames.roi_top 35") != std::string::npos);
  CHECK(error.find("frames.roi_height 30") != std::string::npos);
  CHECK(error.find("64 rows") != std::string::npos);
  CHECK_FALSE(flatsight::acquisition::crop_frame_rows(z, 0, 10, roi, &error));  // not RAW
}
