#include "flatsight/geometry/laser_lut.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include <opencv2/core.hpp>

using namespace flatsight::geometry;

namespace {

InstallationParams tilted_params() {
  InstallationParams p;
  p.tilt_about_x_deg = 2.0;
  p.rotation_about_z_deg = -1.0;
  p.distortion = {-0.12, 0.05, 0.0008, -0.0005, -0.01};
  return p;
}

}  // namespace

TEST_CASE("the look-up table agrees with the full model to 0.01 mm at sub-pixel rows",
          "[geometry]") {
  for (const InstallationParams& p : {InstallationParams{}, tilted_params()}) {
    const CameraModel cam = make_installation(p);
    const LaserPlaneLut lut = LaserPlaneLut::build(cam);
    REQUIRE(lut.width() == 1280);
    REQUIRE(lut.height() == 1024);
    std::mt19937 rng(7);
    std::uniform_int_distribution<int> col_d(0, 1279);
    std::uniform_real_distribution<double> row_d(-0.5, 1023.5);
    double worst = 0.0;
    for (int i = 0; i < 20000; ++i) {
      const int col = col_d(rng);
      const double row = row_d(rng);
      const auto exact = cam.image_to_laser_plane(col, row);
      const auto fast = lut.lookup(col, row);
      REQUIRE(exact);
      REQUIRE(fast);
      worst = std::max(worst, std::hypot(fast->x_mm - exact->x_mm, fast->z_mm - exact->z_mm));
    }
    // The look-up table accuracy goal is 0.01 mm; linear interpolation over one pixel plus float storage do better.
    CHECK(worst < 0.01);
    WARN("worst LUT error vs model: " << worst << " mm");
  }
}

TEST_CASE("the look-up table maps a stripe profile and flags columns without a stripe",
          "[geometry]") {
  const CameraModel cam = make_installation();
  const LaserPlaneLut lut = LaserPlaneLut::build(cam);
  std::vector<float> rows(1280);
  for (int c = 0; c < 1280; ++c) {
    const auto px = cam.laser_plane_to_image(cam.image_to_laser_plane(c, 500.0)->x_mm, 25.0);
    rows[c] = static_cast<float>(px->row);
  }
  rows[100] = std::numeric_limits<float>::quiet_NaN();
  std::vector<LaserPointF> out(rows.size());
  CHECK(lut.map_profile(rows, out) == 1279);
  CHECK(std::isnan(out[100].z_mm));
  for (int c = 0; c < 1280; c += 97) {
    if (c == 100) continue;
    // The rows were made for z = 25 mm on columns near c; the column is rounded, so x differs by
    // less than a pixel (~1.7 mm) but z stays 25 mm to the table's accuracy plus float rounding.
    CHECK(out[c].z_mm == Approx(25.0).margin(0.02));
  }
}

TEST_CASE("the look-up table rejects points outside the image", "[geometry]") {
  const LaserPlaneLut lut = LaserPlaneLut::build(make_installation());
  CHECK_FALSE(lut.lookup(-1, 500.0).has_value());
  CHECK_FALSE(lut.lookup(1280, 500.0).has_value());
  CHECK_FALSE(lut.lookup(10, -0.6).has_value());
  CHECK_FALSE(lut.lookup(10, 1023.6).has_value());
  CHECK(lut.lookup(10, -0.5).has_value());
  CHECK(lut.lookup(10, 1023.5).has_value());
  const std::vector<StripePoint> in{{5, 10.0f}, {-3, 10.0f}, {7, std::nanf("")}};
  std::vector<LaserPointF> out(3);
  CHECK(lut.map(in, out) == 1);
}

TEST_CASE("the look-up table is the same whatever the number of threads building it", "[geometry]") {
  const CameraModel cam = make_installation(tilted_params());
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const LaserPlaneLut one = LaserPlaneLut::build(cam);
  cv::setNumThreads(4);  // more rows at once than this machine has cores, whatever it has
  const LaserPlaneLut many = LaserPlaneLut::build(cam);
  cv::setNumThreads(threads);
  REQUIRE(one.width() == many.width());
  REQUIRE(one.height() == many.height());
  int differing = 0, mapped = 0;
  for (int row = 0; row < one.height(); ++row) {
    for (int col = 0; col < one.width(); ++col) {
      const auto a = one.lookup(col, row);
      const auto b = many.lookup(col, row);
      if (a.has_value() != b.has_value() ||
          (a && (std::memcmp(&a->x_mm, &b->x_mm, sizeof(float)) != 0 ||
                 std::memcmp(&a->z_mm, &b->z_mm, sizeof(float)) != 0))) {
        ++differing;
      }
      mapped += a ? 1 : 0;
    }
  }
  CHECK(mapped > one.width() * one.height() / 2);
  CHECK(differing == 0);
}
