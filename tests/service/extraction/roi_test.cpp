// A frame sent as a region of interest of rows (Frame.row_offset, fewer rows than the sensor)
// gives the extraction the same strip profile, bit for bit, as the full frame it was cut from.

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include <opencv2/core.hpp>

#include "flatsight/geometry/laser_lut.hpp"
#include "flatsight/pipeline/emulated_run.hpp"
#include "flatsight/pipeline/frame_processor.hpp"
#include "flatsight/recording/frame_codec.hpp"
#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/scenario.hpp"
#include "mapping.hpp"

namespace fs = flatsight;
namespace fx = flatsight::extraction;
namespace idl = flatsight::idl;

namespace {

idl::Frame frame_of(const cv::Mat& image, std::uint64_t seq) {
  idl::Frame f;
  f.seq(seq);
  f.width(static_cast<std::uint32_t>(image.cols));
  f.height(static_cast<std::uint32_t>(image.rows));
  const int bytes = image.type() == CV_16UC1 ? 2 : 1;
  f.step(static_cast<std::uint32_t>(image.cols * bytes));
  f.bits_per_pixel(static_cast<std::uint16_t>(bytes == 2 ? 12 : 8));
  f.pixel_format(bytes == 2 ? idl::PixelFormat::MONO16 : idl::PixelFormat::MONO8);
  f.encoding(idl::FrameEncoding::RAW);
  std::vector<std::uint8_t> pixels(static_cast<std::size_t>(image.rows) * f.step());
  for (int r = 0; r < image.rows; ++r) {
    std::memcpy(pixels.data() + static_cast<std::size_t>(r) * f.step(), image.ptr(r), f.step());
  }
  f.pixels(std::move(pixels));
  return f;
}

idl::Frame rows_of(const idl::Frame& full, std::uint32_t top, std::uint32_t height) {
  idl::Frame f = full;
  f.height(height);
  f.row_offset(top);
  const auto begin = full.pixels().begin() + static_cast<std::ptrdiff_t>(std::size_t{full.step()} * top);
  f.pixels(std::vector<std::uint8_t>(begin, begin + static_cast<std::ptrdiff_t>(std::size_t{full.step()} * height)));
  return f;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

}  // namespace

TEST_CASE("a frame sent as rows around the search band gives the full frame's strip profile bit for bit",
          "[extraction]") {
  fs::sim::Scenario scenario;
  const fs::sim::StripEmulator emulator(scenario, 7);
  const auto lut = fs::geometry::LaserPlaneLut::build(emulator.camera());
  fs::pipeline::FrameProcessorParams params;
  const auto fit = fs::pipeline::characterise_roll_path(scenario, 7, params.extraction, 3);
  REQUIRE(fit.ok);
  params.extraction.roll_path = fit.roll_path;
  const int rows = lut.height();
  const int cols = lut.width();

  // The search band: the global area above the roll-path stripe, the local windows around it.
  double lowest = 1e9, highest = -1e9;
  for (int c = 0; c < cols; ++c) {
    lowest = std::min(lowest, fit.roll_path.row_at(c));
    highest = std::max(highest, fit.roll_path.row_at(c));
  }
  const int margin = 16;
  const int top = std::max(0, static_cast<int>(std::floor(lowest)) - params.extraction.strip_max_height_px - margin);
  const int bottom = std::min(rows, static_cast<int>(std::ceil(highest)) + params.extraction.roll_search_max_half_px + margin);
  REQUIRE(top > 0);
  REQUIRE(bottom - top < rows / 2);  // a real cut: less than half the sensor crosses
  const auto roi_top = static_cast<std::uint32_t>(top);
  const auto roi_height = static_cast<std::uint32_t>(bottom - top);

  fs::pipeline::FrameProcessor full_processor(params, lut);
  fs::pipeline::FrameProcessor roi_processor(params, lut);
  std::vector<std::uint8_t> storage_full, storage_roi;
  cv::Mat image_full, image_roi;
  int with_strip = 0;
  // Before the head, on the strip, as the processors' edge trackers see a sequence.
  for (int i = 0; i < 12; ++i) {
    const double t = 0.2 + 0.25 * i;
    const auto rendered = emulator.render_at(t);
    const auto full = frame_of(rendered.image, static_cast<std::uint64_t>(i));
    const auto part = rows_of(full, roi_top, roi_height);
    REQUIRE(fx::decode_frame(full, cols, rows, storage_full, image_full) == fx::FrameDefect::kNone);
    REQUIRE(fx::decode_frame(part, cols, rows, storage_roi, image_roi) == fx::FrameDefect::kNone);
    REQUIRE(image_roi.rows == rows);
    fs::pipeline::StripProfileData a, b;
    const bool ok_a = full_processor.process(image_full, full.seq(), full.stamp_ns(), a);
    const bool ok_b = roi_processor.process(image_roi, part.seq(), part.stamp_ns(), b);
    REQUIRE(ok_a == ok_b);
    CHECK(same_bits(a.x_mm, b.x_mm));
    CHECK(same_bits(a.z_mm, b.z_mm));
    CHECK(a.valid == b.valid);
    CHECK(a.strip_present == b.strip_present);
    CHECK(a.columns_found == b.columns_found);
    CHECK(std::memcmp(&a.left_edge_mm, &b.left_edge_mm, sizeof(float)) == 0);
    CHECK(std::memcmp(&a.right_edge_mm, &b.right_edge_mm, sizeof(float)) == 0);
    CHECK(std::memcmp(&a.residual_px, &b.residual_px, sizeof(float)) == 0);
    if (a.strip_present) ++with_strip;
  }
  CHECK(with_strip >= 4);

  // The same rows moved down by one: the profile is no longer the same (rows are placed by
  // row_offset, not by where they were cut).
  const auto rendered = emulator.render_at(2.0);
  const auto full = frame_of(rendered.image, 99);
  auto shifted = rows_of(full, roi_top, roi_height);
  shifted.row_offset(roi_top + 1);
  fs::pipeline::FrameProcessor p1(params, lut), p2(params, lut);
  fs::pipeline::StripProfileData a, b;
  REQUIRE(fx::decode_frame(full, cols, rows, storage_full, image_full) == fx::FrameDefect::kNone);
  REQUIRE(fx::decode_frame(shifted, cols, rows, storage_roi, image_roi) == fx::FrameDefect::kNone);
  p1.process(image_full, 99, 0, a);
  p2.process(image_roi, 99, 0, b);
  CHECK_FALSE(same_bits(a.z_mm, b.z_mm));
}

TEST_CASE("a region of interest reaching past the sensor's rows is refused as wrong_size", "[extraction]") {
  idl::Frame f;
  f.width(64);
  f.height(10);
  f.step(64);
  f.bits_per_pixel(8);
  f.pixel_format(idl::PixelFormat::MONO8);
  f.encoding(idl::FrameEncoding::RAW);
  f.pixels(std::vector<std::uint8_t>(640, 20));
  std::vector<std::uint8_t> storage;
  cv::Mat image;
  f.row_offset(30);
  CHECK(fx::decode_frame(f, 64, 40, storage, image) == fx::FrameDefect::kNone);
  CHECK(image.rows == 40);
  CHECK(image.at<std::uint8_t>(29, 5) == 0);
  CHECK(image.at<std::uint8_t>(30, 5) == 20);
  CHECK(image.at<std::uint8_t>(39, 63) == 20);
  // The same rows as a zlib stream: inflated, then moved down to row 30 in the same buffer.
  idl::Frame z = f;
  REQUIRE(fs::recording::encode_zlib(f.pixels(), z.pixels()));
  z.encoding(idl::FrameEncoding::ZLIB);
  cv::Mat image_z;
  CHECK(fx::decode_frame(z, 64, 40, storage, image_z) == fx::FrameDefect::kNone);
  CHECK(cv::countNonZero(image_z.rowRange(0, 30)) == 0);
  CHECK(cv::countNonZero(image_z.rowRange(30, 40) != 20) == 0);
  f.row_offset(31);
  CHECK(fx::decode_frame(f, 64, 40, storage, image) == fx::FrameDefect::kWrongSize);
  f.row_offset(0xFFFFFFF0u);  // no wrap-around of row_offset + height
  CHECK(fx::decode_frame(f, 64, 40, storage, image) == fx::FrameDefect::kWrongSize);
  f.row_offset(0);
  f.height(0);
  f.pixels().clear();
  CHECK(fx::decode_frame(f, 64, 40, storage, image) == fx::FrameDefect::kWrongSize);
}
