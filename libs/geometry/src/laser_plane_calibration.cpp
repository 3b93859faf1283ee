#include "flatsight/geometry/laser_plane_calibration.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>

#include <Eigen/QR>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include "flatsight/geometry/intrinsic_calibration.hpp"

namespace flatsight::geometry {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

bool fail(std::string* error, const std::string& why) {
  if (error != nullptr) *error = why;
  return false;
}

/// Grey image as 64-bit float in the original intensity units.
cv::Mat to_grey64(const cv::Mat& image) {
  cv::Mat grey;
  if (image.channels() == 3)
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 4)
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  else
    grey = image;
  cv::Mat out;
  grey.convertTo(out, CV_64F);
  return out;
}

cv::Mat to_grey8(const cv::Mat& grey64) {
  double maxv = 0.0;
  cv::minMaxLoc(grey64, nullptr, &maxv);
  cv::Mat g8;
  grey64.convertTo(g8, CV_8U, maxv > 255.0 ? 255.0 / maxv : 1.0);
  return g8;
}

struct Blob {
  cv::Rect box;
  double area = 0.0;
  cv::Point2d centroid;
};

/// Darkness-weighted centroid of the blob in `box` (grown by `grow` px). The white level around
/// the blob is fitted as a plane B(x, y) to the window's border (light varies across a sheet), and
/// each pixel weighs its fraction of darkness 1 - I / B, so that neither a light gradient nor its
/// level shifts the centroid. Unclipped weights keep zero-mean noise unbiased.
bool dark_centroid(const cv::Mat& grey64, cv::Rect box, int grow, cv::Point2d& out) {
  box.x -= grow;
  box.y -= grow;
  box.width += 2 * grow;
  box.height += 2 * grow;
  if ((box & cv::Rect(0, 0, grey64.cols, grey64.rows)) != box) return false;
  const cv::Mat win = grey64(box);
  std::vector<Eigen::Vector3d> rows;
  std::vector<double> values;
  auto add = [&](int r, int c) {
    rows.emplace_back(1.0, c - win.cols / 2.0, r - win.rows / 2.0);
    values.push_back(win.at<double>(r, c));
  };
  for (int c = 0; c < win.cols; ++c) {
    add(0, c);
    add(win.rows - 1, c);
  }
  for (int r = 1; r + 1 < win.rows; ++r) {
    add(r, 0);
    add(r, win.cols - 1);
  }
  Eigen::MatrixXd A(rows.size(), 3);
  Eigen::VectorXd y(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    A.row(static_cast<Eigen::Index>(i)) = rows[i].transpose();
    y(static_cast<Eigen::Index>(i)) = values[i];
  }
  const Eigen::Vector3d plane = A.colPivHouseholderQr().solve(y);
  double sw = 0.0, sx = 0.0, sy = 0.0;
  for (int r = 0; r < win.rows; ++r)
    for (int c = 0; c < win.cols; ++c) {
      const double white = plane(0) + plane(1) * (c - win.cols / 2.0) + plane(2) * (r - win.rows / 2.0);
      if (!(white > 0.0)) return false;
      const double w = 1.0 - win.at<double>(r, c) / white;
      sw += w;
      sx += w * (box.x + c);
      sy += w * (box.y + r);
    }
  if (!(sw > 0.0)) return false;
  out = {sx / sw, sy / sw};
  return true;
}

/// Orders cols x rows points into pattern order (along the row fastest, bottom row first):
/// rows of the pattern run roughly along the image columns.
bool order_grid(const std::vector<cv::Point2d>& pts, int cols, int rows, std::vector<int>& order,
                std::string& why) {
  const int n = static_cast<int>(pts.size());
  // Row direction from each point's nearest neighbour among those lying more across than down
  // (the next row may be nearer, but it lies down).
  cv::Point2d dir(0.0, 0.0);
  for (int i = 0; i < n; ++i) {
    int best = -1;
    double bd = 1e300;
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      const cv::Point2d dv = pts[j] - pts[i];
      if (std::abs(dv.x) < std::abs(dv.y)) continue;
      const double d = cv::norm(dv);
      if (d < bd) {
        bd = d;
        best = j;
      }
    }
    if (best < 0) continue;
    cv::Point2d v = pts[best] - pts[i];
    if (v.x < 0) v = -v;
    dir += v * (1.0 / cv::norm(v));
  }
  if (cv::norm(dir) < 1e-9) {
    why = "pattern rows not found along the image rows (is the sheet rotated?)";
    return false;
  }
  dir *= 1.0 / cv::norm(dir);
  const cv::Point2d down(-dir.y, dir.x);  // +90 degrees: towards increasing image rows
  std::vector<int> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](int a, int b) { return pts[a].dot(down) > pts[b].dot(down); });
  order.clear();
  double prev_min = 0.0;
  for (int j = 0; j < rows; ++j) {
    std::vector<int> row(idx.begin() + j * cols, idx.begin() + (j + 1) * cols);
    double lo = 1e300, hi = -1e300;
    for (int k : row) {
      lo = std::min(lo, pts[k].dot(down));
      hi = std::max(hi, pts[k].dot(down));
    }
    if (j > 0 && hi >= prev_min) {
      why = "pattern rows overlap in the image (sheet rotated or too curved)";
      return false;
    }
    prev_min = lo;
    std::sort(row.begin(), row.end(), [&](int a, int b) { return pts[a].dot(dir) < pts[b].dot(dir); });
    order.insert(order.end(), row.begin(), row.end());
  }
  return true;
}

PlaneView detect_rhombuses(const cv::Mat& image, const PlanePatternSpec& pattern, PlaneView v) {
  const cv::Mat grey64 = to_grey64(image);
  const cv::Mat g8 = to_grey8(grey64);
  // Dark relative to the local mean: block of ~1/16 of the image, so a rhombus is always much
  // smaller than the block and the sheet's white dominates it.
  int block = std::max(31, std::min(g8.cols, g8.rows) / 16) | 1;
  cv::Mat bin;
  cv::adaptiveThreshold(g8, bin, 255, cv::ADAPTIVE_THRESH_MEAN_C, cv::THRESH_BINARY_INV, block, 15);
  // Two-level hierarchy: every dark component's outer boundary is at the top level, also those
  // inside the white sheet that the darker surroundings enclose (RETR_EXTERNAL would lose them).
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hierarchy;
  cv::findContours(bin, contours, hierarchy, cv::RETR_CCOMP, cv::CHAIN_APPROX_NONE);
  const double max_area = 0.01 * g8.total();
  std::vector<Blob> blobs;
  for (std::size_t ci = 0; ci < contours.size(); ++ci) {
    if (hierarchy[ci][3] >= 0) continue;  // a hole
    const auto& c = contours[ci];
    const double area = cv::contourArea(c);
    if (area < 12.0 || area > max_area) continue;
    std::vector<cv::Point> hull;
    cv::convexHull(c, hull);
    const double hull_area = cv::contourArea(hull);
    if (hull_area <= 0.0 || area / hull_area < 0.8) continue;
    const cv::Rect box = cv::boundingRect(c);
    if (box.x < 3 || box.y < 3 || box.br().x > g8.cols - 3 || box.br().y > g8.rows - 3) continue;
    blobs.push_back({box, area, {}});
  }
  const int expected = pattern.cols * pattern.rows;
  if (static_cast<int>(blobs.size()) > expected) {
    // Keep the blobs of the typical size: the pattern's rhombuses are all alike.
    std::vector<double> areas;
    for (const Blob& b : blobs) areas.push_back(b.area);
    std::nth_element(areas.begin(), areas.begin() + areas.size() / 2, areas.end());
    const double med = areas[areas.size() / 2];
    std::erase_if(blobs, [&](const Blob& b) { return b.area < 0.4 * med || b.area > 2.5 * med; });
  }
  if (static_cast<int>(blobs.size()) != expected) {
    v.reason = "found " + std::to_string(blobs.size()) + " rhombus-like blobs, expected " +
               std::to_string(expected) + " (" + std::to_string(pattern.cols) + "x" +
               std::to_string(pattern.rows) + ")";
    return v;
  }
  std::vector<cv::Point2d> centroids;
  for (Blob& b : blobs) {
    if (!dark_centroid(grey64, b.box, 3, b.centroid)) {
      v.reason = "a rhombus lies too close to the image border";
      return v;
    }
    centroids.push_back(b.centroid);
  }
  std::vector<int> order;
  if (!order_grid(centroids, pattern.cols, pattern.rows, order, v.reason)) return v;
  for (int k = 0; k < expected; ++k) {
    v.image_points.push_back(centroids[order[k]]);
    v.indices.push_back(k);
  }
  v.found = true;
  return v;
}

PlaneView detect_plane_chessboard(const cv::Mat& image, const PlanePatternSpec& pattern, PlaneView v) {
  DetectionOptions opt;
  opt.border_px = 2.0;
  opt.min_corner_fraction = 0.5;
  const ViewDetection d =
      detect_chessboard(image, {pattern.cols, pattern.rows, pattern.pitch_mm}, opt, v.name);
  if (d.status != ViewStatus::used) {
    v.reason = d.reason.empty() ? to_string(d.status) : d.reason;
    return v;
  }
  // OpenCV's grid indices (c, r) from the object points; find how they run in the image.
  std::vector<int> cs, rs;
  for (const cv::Point3f& p : d.object_points) {
    cs.push_back(static_cast<int>(std::lround(p.x / pattern.pitch_mm)));
    rs.push_back(static_cast<int>(std::lround(p.y / pattern.pitch_mm)));
  }
  cv::Point2d along_c(0, 0), along_r(0, 0);
  for (std::size_t a = 0; a < cs.size(); ++a)
    for (std::size_t b = 0; b < cs.size(); ++b) {
      if (rs[a] == rs[b] && cs[b] == cs[a] + 1) along_c += cv::Point2d(d.image_points[b] - d.image_points[a]);
      if (cs[a] == cs[b] && rs[b] == rs[a] + 1) along_r += cv::Point2d(d.image_points[b] - d.image_points[a]);
    }
  if (std::abs(along_c.x) < std::abs(along_c.y)) {
    v.reason = "board rotated: lay it with its " + std::to_string(pattern.cols) +
               " corners along the laser line";
    return v;
  }
  for (std::size_t k = 0; k < cs.size(); ++k) {
    const int i = along_c.x > 0 ? cs[k] : pattern.cols - 1 - cs[k];
    const int j = along_r.y < 0 ? rs[k] : pattern.rows - 1 - rs[k];
    v.image_points.emplace_back(d.image_points[k]);
    v.indices.push_back(j * pattern.cols + i);
  }
  v.found = true;
  return v;
}

/// Pattern point (i, j) in the plane frame used for the fit: (x, s, 0) with s the in-plane
/// distance up the slope from the roll-path line.
cv::Point3d plane_point(const PlanePatternSpec& p, const LaserPlaneOptions& o, int view, int index) {
  const int i = index % p.cols, j = index / p.cols;
  const double s0 = o.z_mm / std::cos(o.angle_deg * kDegToRad);
  return {o.x_mm[view] + i * p.pitch_mm, s0 + j * p.pitch_mm, 0.0};
}

}  // namespace

bool PlanePatternSpec::validate(std::string* error) const {
  if (cols < 2 || rows < 1 || cols * rows < 4)
    return fail(error, "pattern: expected at least 2 columns and 4 reference points, got " +
                           std::to_string(cols) + "x" + std::to_string(rows));
  if (!(pitch_mm > 0.0) || !std::isfinite(pitch_mm)) return fail(error, "pitch-mm: expected > 0");
  if (kind == PlanePatternKind::rhombus &&
      (!(diag_u_mm > 0.0 && diag_u_mm < pitch_mm) || !(diag_v_mm > 0.0 && diag_v_mm < pitch_mm)))
    return fail(error, "rhombus diagonals: expected 0 < diagonal < pitch");
  return true;
}

bool LaserPlaneOptions::validate(std::string* error) const {
  if (!(angle_deg >= 1.0 && angle_deg <= 80.0))
    return fail(error, "laser-angle-deg: expected 1..80 degrees");
  if (!std::isfinite(z_mm)) return fail(error, "z-mm: expected a finite height");
  for (double x : x_mm)
    if (!std::isfinite(x)) return fail(error, "x-mm: expected finite positions");
  if (centroid_iterations < 0 || centroid_iterations > 10)
    return fail(error, "centroid_iterations: expected 0..10");
  return true;
}

PlaneView detect_plane_pattern(const cv::Mat& image, const PlanePatternSpec& pattern,
                               const std::string& name) {
  PlaneView v;
  v.name = name;
  if (image.empty()) {
    v.reason = "empty or unreadable image";
    return v;
  }
  v.image_size = image.size();
  try {
    return pattern.kind == PlanePatternKind::rhombus ? detect_rhombuses(image, pattern, v)
                                                     : detect_plane_chessboard(image, pattern, v);
  } catch (const cv::Exception& e) {
    v.reason = std::string("OpenCV error: ") + e.err;
    return v;
  }
}

LaserPlaneResult calibrate_laser_plane(const CameraModel& camera, const std::vector<PlaneView>& views,
                                       const PlanePatternSpec& pattern,
                                       const LaserPlaneOptions& options) {
  LaserPlaneResult res;
  std::string why;
  if (!pattern.validate(&why) || !options.validate(&why)) {
    res.error = why;
    return res;
  }
  if (options.x_mm.size() != views.size()) {
    res.error = "x-mm: expected one position per image (" + std::to_string(views.size()) +
                "), got " + std::to_string(options.x_mm.size());
    return res;
  }
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  std::vector<std::pair<int, int>> who;  // (view, index)
  for (std::size_t k = 0; k < views.size(); ++k) {
    const PlaneView& v = views[k];
    if (!v.found) continue;
    if (v.image_size != camera.image_size()) {
      res.error = v.name + ": image is " + std::to_string(v.image_size.width) + "x" +
                  std::to_string(v.image_size.height) + ", the camera file is for " +
                  std::to_string(camera.image_size().width) + "x" +
                  std::to_string(camera.image_size().height);
      return res;
    }
    res.used.push_back(static_cast<int>(k));
    for (std::size_t m = 0; m < v.image_points.size(); ++m) {
      obj.push_back(plane_point(pattern, options, static_cast<int>(k), v.indices[m]));
      img.push_back(v.image_points[m]);
      who.emplace_back(static_cast<int>(k), v.indices[m]);
    }
  }
  if (res.used.empty()) {
    res.error = "the pattern was found in none of the " + std::to_string(views.size()) + " images";
    return res;
  }
  if (pattern.rows < 2 && res.used.size() < 2) {
    res.error = "a one-row pattern needs at least 2 views at different heights";
    return res;
  }
  const cv::Matx33d K = camera.camera_matrix();
  const cv::Matx<double, 1, 5> D = camera.dist_coeffs();
  const double a = options.angle_deg * kDegToRad;
  // Plane frame (x, s, n) -> world: columns e_x, e_s = (0, sin a, cos a), e_n = e_x x e_s.
  Eigen::Matrix3d M;
  M << 1.0, 0.0, 0.0, 0.0, std::sin(a), -std::cos(a), 0.0, std::cos(a), std::sin(a);

  cv::Vec3d rvec, tvec;
  std::vector<cv::Point2d> corrected = img;
  const int passes = pattern.kind == PlanePatternKind::rhombus ? options.centroid_iterations + 1 : 1;
  try {
    for (int pass = 0; pass < passes; ++pass) {
      const bool guess = pass > 0;
      if (!cv::solvePnP(obj, corrected, K, D, rvec, tvec, guess, cv::SOLVEPNP_ITERATIVE)) {
        res.error = "laser-plane fit failed (solvePnP)";
        return res;
      }
      cv::solvePnPRefineLM(obj, corrected, K, D, rvec, tvec,
                           cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100,
                                            1e-12));
      if (pass + 1 == passes) break;
      // The image centroid of each rhombus vs the image of its centre, under the current pose:
      // project the outline (edges subdivided, so distortion bends them) and take its area
      // centroid. The measured darkness centroid estimates the former; remove the difference.
      constexpr int kSub = 8;
      std::vector<cv::Point3d> outline;
      const double hu = pattern.diag_u_mm / 2.0, hv = pattern.diag_v_mm / 2.0;
      const cv::Point3d verts[4] = {{hu, 0, 0}, {0, hv, 0}, {-hu, 0, 0}, {0, -hv, 0}};
      for (std::size_t m = 0; m < obj.size(); ++m) {
        outline.clear();
        for (int e = 0; e < 4; ++e)
          for (int s = 0; s < kSub; ++s) {
            const double f = double(s) / kSub;
            outline.push_back(obj[m] + verts[e] * (1.0 - f) + verts[(e + 1) % 4] * f);
          }
        outline.push_back(obj[m]);
        std::vector<cv::Point2d> proj;
        cv::projectPoints(outline, rvec, tvec, K, D, proj);
        const cv::Point2d centre = proj.back();
        proj.pop_back();
        std::vector<cv::Point2f> poly(proj.begin(), proj.end());
        const cv::Moments mo = cv::moments(poly);
        if (std::abs(mo.m00) < 1e-9) continue;
        const cv::Point2d centroid(mo.m10 / mo.m00, mo.m01 / mo.m00);
        corrected[m] = img[m] - (centroid - centre);
      }
    }
  } catch (const cv::Exception& e) {
    res.error = std::string("laser-plane fit failed: ") + e.err;
    return res;
  }

  // Camera pose in the world: p_cam = R_p * (x, s, n) + t_p and (x, s, n) = M^T p_world.
  cv::Matx33d Rp;
  cv::Rodrigues(rvec, Rp);
  Eigen::Matrix3d Rpe;
  cv::cv2eigen(cv::Mat(Rp), Rpe);
  Pose pose;
  pose.R = Rpe * M.transpose();
  pose.t = Eigen::Vector3d(tvec[0], tvec[1], tvec[2]);
  res.model = CameraModel(camera.image_size(), camera.intrinsics(), camera.distortion(), pose,
                          LaserPlane{options.angle_deg, 0.0});
  if (!res.model.validate(&why)) {
    res.error = "laser-plane fit gave an invalid model: " + why;
    return res;
  }

  std::vector<cv::Point2d> reproj;
  cv::projectPoints(obj, rvec, tvec, K, D, reproj);
  std::vector<double> px, mm;
  for (std::size_t m = 0; m < obj.size(); ++m) {
    PlanePointResidual r;
    r.view = who[m].first;
    r.index = who[m].second;
    r.px = cv::norm(corrected[m] - reproj[m]);
    const auto back = res.model.image_to_laser_plane(corrected[m].x, corrected[m].y);
    if (!back) {
      res.error = views[r.view].name + ": a reference point does not map onto the laser plane";
      return res;
    }
    // 3-D distance within the plane: dx along the line, ds = dz / cos(a) up the slope.
    const double dx = back->x_mm - obj[m].x;
    const double ds = back->z_mm / std::cos(a) - obj[m].y;
    r.mm = std::hypot(dx, ds);
    px.push_back(r.px);
    mm.push_back(r.mm);
    res.points.push_back(r);
  }
  res.residuals.points = static_cast<int>(obj.size());
  res.residuals.px = residual_stats(px);
  res.residuals.mm = residual_stats(mm);
  res.ok = true;
  return res;
}

}  // namespace flatsight::geometry
