#include "flatsight/geometry/camera_model.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>

using namespace flatsight::geometry;

namespace {

InstallationParams tilted_params() {
  InstallationParams p;
  p.tilt_about_x_deg = 3.0;
  p.tilt_about_y_deg = -2.0;
  p.rotation_about_z_deg = 1.5;
  p.principal_offset_col_px = 7.0;
  p.principal_offset_row_px = -5.0;
  p.distortion = {-0.12, 0.05, 0.0008, -0.0005, -0.01};
  return p;
}

}  // namespace

TEST_CASE("the default installation sees the whole roll path plus margin across the image",
          "[geometry]") {
  const CameraModel cam = make_installation();
  REQUIRE(cam.validate(nullptr));
  CHECK(cam.image_size() == cv::Size(1280, 1024));
  // The focal length is derived so that x = +-1100 mm at z = 0 lands on the outer pixel edges.
  const auto left = cam.project({-1100.0, 0.0, 0.0});
  const auto right = cam.project({1100.0, 0.0, 0.0});
  REQUIRE(left);
  REQUIRE(right);
  CHECK(left->col == Approx(-0.5).margin(1e-9));
  CHECK(right->col == Approx(1279.5).margin(1e-9));
  // The roll-path stripe (z = 0, y = 0) crosses the image centre row.
  const auto centre = cam.laser_plane_to_image(0.0, 0.0);
  REQUIRE(centre);
  CHECK(centre->col == Approx(639.5).margin(1e-9));
  CHECK(centre->row == Approx(511.5).margin(1e-9));
}

TEST_CASE("columns increase with x and a higher surface moves the stripe up the image",
          "[geometry]") {
  const CameraModel cam = make_installation();
  const auto a = cam.laser_plane_to_image(-300.0, 0.0);
  const auto b = cam.laser_plane_to_image(300.0, 0.0);
  const auto high = cam.laser_plane_to_image(-300.0, 50.0);
  REQUIRE((a && b && high));
  CHECK(b->col > a->col);
  CHECK(high->row < a->row);
  // The laser plane is tilted 45 degrees: a point 50 mm up is 50 mm further along y.
  const Eigen::Vector3d w = cam.laser_plane().to_world({10.0, 50.0});
  CHECK(w.y() == Approx(50.0).margin(1e-9));
}

TEST_CASE("projection matches OpenCV projectPoints including tangential distortion", "[geometry]") {
  const CameraModel cam = make_installation(tilted_params());
  std::vector<cv::Point3d> pts;
  for (double x = -1100.0; x <= 1100.0; x += 275.0)
    for (double y = -600.0; y <= 600.0; y += 300.0)
      for (double z : {0.0, 80.0, 400.0}) pts.emplace_back(x, y, z);
  cv::Matx33d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = cam.world_to_camera().R(r, c);
  cv::Vec3d rvec;
  cv::Rodrigues(R, rvec);
  const Eigen::Vector3d& t = cam.world_to_camera().t;
  std::vector<cv::Point2d> ocv;
  cv::projectPoints(pts, rvec, cv::Vec3d(t.x(), t.y(), t.z()), cam.camera_matrix(), cam.dist_coeffs(),
                    ocv);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const auto p = cam.project({pts[i].x, pts[i].y, pts[i].z});
    REQUIRE(p);
    // Both evaluate the same closed form in double precision.
    CHECK(p->col == Approx(ocv[i].x).margin(1e-7));
    CHECK(p->row == Approx(ocv[i].y).margin(1e-7));
  }
}

TEST_CASE("undistort inverts the distortion to 1e-6 px over the whole image", "[geometry]") {
  const CameraModel cam = make_installation(tilted_params());
  double worst = 0.0;
  for (double row = -0.5; row <= 1023.5; row += 31.0)
    for (double col = -0.5; col <= 1279.5; col += 37.0) {
      const auto n = cam.undistort({col, row});
      REQUIRE(n);
      const Pixel back = cam.distort(*n);
      worst = std::max(worst, std::hypot(back.col - col, back.row - row));
    }
  CHECK(worst < 1e-6);
}

TEST_CASE("image_to_laser_plane is the exact inverse of laser_plane_to_image", "[geometry]") {
  for (const InstallationParams& p : {InstallationParams{}, tilted_params()}) {
    const CameraModel cam = make_installation(p);
    double worst_mm = 0.0;
    for (double x = -1050.0; x <= 1050.0; x += 70.0)
      for (double z = -20.0; z <= 300.0; z += 16.0) {
        const auto px = cam.laser_plane_to_image(x, z);
        REQUIRE(px);
        const auto back = cam.image_to_laser_plane(px->col, px->row);
        REQUIRE(back);
        worst_mm = std::max(worst_mm, std::hypot(back->x_mm - x, back->z_mm - z));
      }
    // Limited only by the 1e-9 px undistortion residual times ~1.7 mm/px.
    CHECK(worst_mm < 1e-6);
  }
}

TEST_CASE("the laser-plane homography agrees with the ray/plane intersection", "[geometry]") {
  const CameraModel cam = make_installation(tilted_params());
  const Eigen::Matrix3d H = cam.H_undistorted_to_laser();
  for (double row = 20.0; row < 1024.0; row += 100.0)
    for (double col = 10.0; col < 1280.0; col += 120.0) {
      const auto exact = cam.image_to_laser_plane(col, row);
      const auto ideal = cam.undistort_pixel({col, row});
      REQUIRE((exact && ideal));
      const Eigen::Vector3d q = H * Eigen::Vector3d(ideal->col, ideal->row, 1.0);
      CHECK(q.x() / q.z() == Approx(exact->x_mm).margin(1e-6));
      CHECK(q.y() / q.z() == Approx(exact->z_mm).margin(1e-6));
    }
}

TEST_CASE("points behind the camera do not project", "[geometry]") {
  const CameraModel cam = make_installation();
  CHECK_FALSE(cam.project({0.0, 0.0, 2500.0}).has_value());
  CHECK(cam.project({0.0, 0.0, 1999.0}).has_value());
}

TEST_CASE("the pixel ray of the image centre points straight down", "[geometry]") {
  const CameraModel cam = make_installation();
  const auto ray = cam.pixel_ray_world({639.5, 511.5});
  REQUIRE(ray);
  CHECK(ray->first.z() == Approx(2000.0));
  CHECK(ray->second.z() == Approx(-1.0).margin(1e-12));
}

TEST_CASE("invalid installation parameters are rejected naming the field", "[geometry]") {
  std::string why;
  InstallationParams p;
  p.camera_height_mm = -5.0;
  CHECK_FALSE(p.validate(&why));
  CHECK(why.find("camera_height_mm") != std::string::npos);
  p = {};
  p.laser_plane.angle_deg = 0.0;
  CHECK_FALSE(p.validate(&why));
  CHECK(why.find("angle_deg") != std::string::npos);
  p = {};
  p.distortion.k1 = -0.9;
  CHECK_FALSE(p.validate(&why));
  CHECK(why.find("distortion") != std::string::npos);
  p = {};
  p.tilt_about_x_deg = 45.0;
  CHECK_FALSE(p.validate(&why));
  CHECK_THROWS_AS(make_installation(p), std::invalid_argument);
}

TEST_CASE("a model whose rotation is not orthonormal is invalid", "[geometry]") {
  CameraModel good = make_installation();
  Pose bad = good.world_to_camera();
  bad.R(0, 0) = 1.1;
  const CameraModel cam(good.image_size(), good.intrinsics(), good.distortion(), bad,
                        good.laser_plane());
  std::string why;
  CHECK_FALSE(cam.validate(&why));
  CHECK(why.find("extrinsics.R") != std::string::npos);
}
