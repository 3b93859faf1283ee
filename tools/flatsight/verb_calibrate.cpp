// flatsight calibrate: intrinsic calibration from checkerboard images, and laser-plane calibration
// from a pattern lying in the laser plane (docs/calibration.md).
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/geometry/intrinsic_calibration.hpp"
#include "flatsight/geometry/laser_plane_calibration.hpp"
#include "verbs.hpp"

namespace flatsight::tools {
namespace {

using nlohmann::json;

struct IntrinsicArgs {
  std::string board = "chessboard";
  int cols = 0;
  int rows = 0;
  double square_mm = 0.0;
  std::string out;
  std::vector<std::string> images;
  bool json = false;
  bool tangential = false;
  bool no_k3 = false;
  double warn_edge_width_ratio = 0.14;
  double max_edge_width_ratio = 0.20;
  double max_edge_width_px = 0.0;
};

struct LaserArgs {
  std::string camera;
  std::string pattern = "rhombus";
  int cols = 13;
  int rows = 4;
  double pitch_mm = 0.0;
  double diag_u_mm = 0.0;
  double diag_v_mm = 0.0;
  std::vector<double> x_mm;
  double x_start_mm = NAN;
  double x_step_mm = NAN;
  double z_mm = 0.0;
  double angle_deg = 45.0;
  std::string out;
  std::vector<std::string> images;
  bool json = false;
};

cv::Mat read_image(const std::string& path) {
  try {
    return cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    return {};
  }
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

int run_intrinsic(const IntrinsicArgs& a) {
  if (a.board != "chessboard") {
    std::fprintf(stderr, "calibrate intrinsic: --board %s: only 'chessboard' is supported\n",
                 a.board.c_str());
    return 2;
  }
  const geometry::ChessboardSpec board{a.cols, a.rows, a.square_mm};
  std::string why;
  if (!board.validate(&why)) {
    std::fprintf(stderr, "calibrate intrinsic: %s\n", why.c_str());
    return 2;
  }
  geometry::DetectionOptions det;
  det.warn_edge_width_ratio = a.warn_edge_width_ratio;
  det.max_edge_width_ratio = a.max_edge_width_ratio;
  det.max_edge_width_px = a.max_edge_width_px;
  if (!det.validate(&why)) {
    std::fprintf(stderr, "calibrate intrinsic: %s\n", why.c_str());
    return 2;
  }
  std::vector<geometry::ViewDetection> views;
  const std::size_t n = a.images.size();
  for (std::size_t i = 0; i < n; ++i) {
    const cv::Mat img = read_image(a.images[i]);
    views.push_back(geometry::detect_chessboard(img, board, det, a.images[i]));
    const auto& v = views.back();
    const std::string what = v.status != geometry::ViewStatus::used ? v.reason
                             : v.warning.empty()                    ? "board found"
                                                                    : "board found, " + v.warning;
    std::fprintf(stderr, "calibrate: [%zu/%zu] %s: %s\n", i + 1, n, a.images[i].c_str(),
                 what.c_str());
  }
  std::size_t soft = 0;
  for (const auto& v : views)
    if (v.status == geometry::ViewStatus::used && !v.warning.empty()) ++soft;
  geometry::IntrinsicOptions opt;
  opt.tangential = a.tangential;
  opt.k3 = !a.no_k3;
  std::fprintf(stderr, "calibrate: calibrating from the views found\n");
  const geometry::IntrinsicResult r = geometry::calibrate_intrinsics(views, opt);
  if (!r.ok) {
    std::fprintf(stderr, "calibrate intrinsic: %s\n", r.error.c_str());
    return 1;
  }
  geometry::CalibrationData data;
  // A nominal pose that passes validation (camera 1 m above the plane), not a measurement:
  // has_laser_plane = false tells readers that only the intrinsics are meaningful.
  geometry::Pose nominal_pose;
  nominal_pose.R << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  nominal_pose.t = Eigen::Vector3d(0.0, 0.0, 1000.0);
  data.model = geometry::CameraModel(r.image_size, r.intrinsics, r.distortion, nominal_pose, {});
  data.has_laser_plane = false;
  data.intrinsic.rms_px = r.rms_px;
  data.intrinsic.views_used = static_cast<int>(r.used.size());
  data.intrinsic.views_rejected = static_cast<int>(views.size() - r.used.size());
  data.intrinsic.per_view_rms_px = r.per_view_rms_px;
  for (int i : r.used) data.intrinsic_images.push_back(views[i].name);
  data.settings = {{"board", a.board},
                   {"cols", std::to_string(a.cols)},
                   {"rows", std::to_string(a.rows)},
                   {"square_mm", fmt("%.4f", a.square_mm)},
                   {"tangential", a.tangential ? "true" : "false"},
                   {"k3", a.no_k3 ? "false" : "true"},
                   {"warn_edge_width_ratio", fmt("%.3f", a.warn_edge_width_ratio)},
                   {"max_edge_width_ratio", fmt("%.3f", a.max_edge_width_ratio)},
                   {"max_edge_width_px", fmt("%.3f", a.max_edge_width_px)}};
  data.source = "flatsight calibrate intrinsic";
  try {
    geometry::write_calibration(a.out, data);
  } catch (const geometry::CalibrationFileError& e) {
    std::fprintf(stderr, "calibrate intrinsic: %s\n", e.what());
    return 1;
  }

  if (a.json) {
    json j;
    j["rms_px"] = r.rms_px;
    j["views_used"] = r.used.size();
    j["views_rejected"] = views.size() - r.used.size();
    j["views_soft"] = soft;
    j["image_width"] = r.image_size.width;
    j["image_height"] = r.image_size.height;
    j["fx"] = r.intrinsics.fx;
    j["fy"] = r.intrinsics.fy;
    j["cx"] = r.intrinsics.cx;
    j["cy"] = r.intrinsics.cy;
    j["fx_std"] = r.intrinsics_std.fx;
    j["fy_std"] = r.intrinsics_std.fy;
    j["cx_std"] = r.intrinsics_std.cx;
    j["cy_std"] = r.intrinsics_std.cy;
    j["distortion"] = {{"k1", r.distortion.k1}, {"k2", r.distortion.k2}, {"p1", r.distortion.p1},
                       {"p2", r.distortion.p2}, {"k3", r.distortion.k3}};
    j["out"] = a.out;
    json vs = json::array();
    std::size_t u = 0;
    for (std::size_t i = 0; i < views.size(); ++i) {
      json v{{"file", views[i].name}, {"status", geometry::to_string(views[i].status)}};
      if (!views[i].detector.empty()) {
        v["detector"] = views[i].detector;
        v["edge_width_px"] = views[i].edge_width_px;
        v["square_px"] = views[i].square_px;
        v["edge_width_ratio"] = views[i].edge_width_ratio;
      }
      if (views[i].status == geometry::ViewStatus::used && u < r.used.size() &&
          r.used[u] == static_cast<int>(i))
        v["rms_px"] = r.per_view_rms_px[u++];
      else
        v["reason"] = views[i].reason;
      if (!views[i].warning.empty()) v["warning"] = views[i].warning;
      vs.push_back(v);
    }
    j["views"] = vs;
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("intrinsic calibration: %zu views used (%zu of them soft), %zu rejected, image %dx%d\n",
                r.used.size(), soft, views.size() - r.used.size(), r.image_size.width,
                r.image_size.height);
    std::printf("  RMS re-projection error  %.4f px\n", r.rms_px);
    std::printf("  fx %.3f  fy %.3f  cx %.3f  cy %.3f  (px; std %.3f %.3f %.3f %.3f)\n",
                r.intrinsics.fx, r.intrinsics.fy, r.intrinsics.cx, r.intrinsics.cy,
                r.intrinsics_std.fx, r.intrinsics_std.fy, r.intrinsics_std.cx, r.intrinsics_std.cy);
    std::printf("  k1 %.6f  k2 %.6f  p1 %.6f  p2 %.6f  k3 %.6f\n", r.distortion.k1,
                r.distortion.k2, r.distortion.p1, r.distortion.p2, r.distortion.k3);
    std::printf("  per view:\n");
    std::size_t u = 0;
    for (std::size_t i = 0; i < views.size(); ++i) {
      if (u < r.used.size() && r.used[u] == static_cast<int>(i))
        std::printf("    %-40s %.4f px%s\n", views[i].name.c_str(), r.per_view_rms_px[u++],
                    views[i].warning.empty() ? "" : "  (soft)");
      else
        std::printf("    %-40s rejected: %s\n", views[i].name.c_str(), views[i].reason.c_str());
    }
    std::printf("  written to %s\n", a.out.c_str());
  }
  return 0;
}

int run_laser(LaserArgs a) {
  geometry::PlanePatternSpec pattern;
  if (a.pattern == "rhombus")
    pattern.kind = geometry::PlanePatternKind::rhombus;
  else if (a.pattern == "chessboard")
    pattern.kind = geometry::PlanePatternKind::chessboard;
  else {
    std::fprintf(stderr, "calibrate laser-plane: --pattern %s: expected rhombus or chessboard\n",
                 a.pattern.c_str());
    return 2;
  }
  pattern.cols = a.cols;
  pattern.rows = a.rows;
  pattern.pitch_mm = a.pitch_mm;
  pattern.diag_u_mm = a.diag_u_mm > 0.0 ? a.diag_u_mm : 0.6 * a.pitch_mm;
  pattern.diag_v_mm = a.diag_v_mm > 0.0 ? a.diag_v_mm : 0.6 * a.pitch_mm;
  std::string why;
  if (!pattern.validate(&why)) {
    std::fprintf(stderr, "calibrate laser-plane: %s\n", why.c_str());
    return 2;
  }
  if (a.x_mm.empty()) {
    if (std::isnan(a.x_start_mm) || std::isnan(a.x_step_mm)) {
      std::fprintf(stderr,
                   "calibrate laser-plane: give the pattern position of every image: --x-mm "
                   "X1,X2,... or --x-start-mm X0 --x-step-mm DX\n");
      return 2;
    }
    for (std::size_t i = 0; i < a.images.size(); ++i) a.x_mm.push_back(a.x_start_mm + i * a.x_step_mm);
  } else if (a.x_mm.size() != a.images.size()) {
    std::fprintf(stderr, "calibrate laser-plane: --x-mm: %zu positions for %zu images\n",
                 a.x_mm.size(), a.images.size());
    return 2;
  }
  geometry::CalibrationData cam;
  try {
    cam = geometry::read_calibration(a.camera);
  } catch (const geometry::CalibrationFileError& e) {
    std::fprintf(stderr, "calibrate laser-plane: --camera: %s\n", e.what());
    return 1;
  }
  std::vector<geometry::PlaneView> views;
  const std::size_t n = a.images.size();
  for (std::size_t i = 0; i < n; ++i) {
    const cv::Mat img = read_image(a.images[i]);
    views.push_back(geometry::detect_plane_pattern(img, pattern, a.images[i]));
    const auto& v = views.back();
    std::fprintf(stderr, "calibrate: [%zu/%zu] %s: %s\n", i + 1, n, a.images[i].c_str(),
                 v.found ? (std::to_string(v.image_points.size()) + " reference points").c_str()
                         : v.reason.c_str());
  }
  geometry::LaserPlaneOptions opt;
  opt.angle_deg = a.angle_deg;
  opt.x_mm = a.x_mm;
  opt.z_mm = a.z_mm;
  const geometry::LaserPlaneResult r = geometry::calibrate_laser_plane(cam.model, views, pattern, opt);
  if (!r.ok) {
    std::fprintf(stderr, "calibrate laser-plane: %s\n", r.error.c_str());
    return 1;
  }
  geometry::CalibrationData data = cam;
  data.model = r.model;
  data.has_laser_plane = true;
  data.laser = r.residuals;
  data.laser_plane_images.clear();
  for (int i : r.used) data.laser_plane_images.push_back(views[i].name);
  std::ostringstream xs;
  for (std::size_t i = 0; i < a.x_mm.size(); ++i) xs << (i ? "," : "") << a.x_mm[i];
  data.settings["camera"] = a.camera;
  data.settings["pattern"] = a.pattern;
  data.settings["pattern_cols"] = std::to_string(a.cols);
  data.settings["pattern_rows"] = std::to_string(a.rows);
  data.settings["pitch_mm"] = fmt("%.4f", a.pitch_mm);
  data.settings["diag_u_mm"] = fmt("%.4f", pattern.diag_u_mm);
  data.settings["diag_v_mm"] = fmt("%.4f", pattern.diag_v_mm);
  data.settings["x_mm"] = xs.str();
  data.settings["z_mm"] = fmt("%.4f", a.z_mm);
  data.settings["laser_angle_deg"] = fmt("%.4f", a.angle_deg);
  data.source = "flatsight calibrate laser-plane";
  data.date_utc.clear();
  try {
    geometry::write_calibration(a.out, data);
  } catch (const geometry::CalibrationFileError& e) {
    std::fprintf(stderr, "calibrate laser-plane: %s\n", e.what());
    return 1;
  }
  // Per-view means.
  std::vector<double> sum_px(views.size(), 0.0), sum_mm(views.size(), 0.0);
  std::vector<int> count(views.size(), 0);
  for (const auto& p : r.points) {
    sum_px[p.view] += p.px;
    sum_mm[p.view] += p.mm;
    ++count[p.view];
  }
  const auto& q = r.residuals;
  if (a.json) {
    json j;
    j["points"] = q.points;
    j["views_used"] = r.used.size();
    j["views_rejected"] = views.size() - r.used.size();
    j["px"] = {{"mean", q.px.mean}, {"std", q.px.std}, {"max", q.px.max}};
    j["mm"] = {{"mean", q.mm.mean}, {"std", q.mm.std}, {"max", q.mm.max}};
    const auto c = r.model.camera_centre_world();
    j["camera_centre_mm"] = {c.x(), c.y(), c.z()};
    j["out"] = a.out;
    json vs = json::array();
    for (std::size_t i = 0; i < views.size(); ++i) {
      json v{{"file", views[i].name}, {"found", views[i].found}, {"x_mm", a.x_mm[i]}};
      if (views[i].found) {
        v["mean_px"] = sum_px[i] / std::max(1, count[i]);
        v["mean_mm"] = sum_mm[i] / std::max(1, count[i]);
      } else {
        v["reason"] = views[i].reason;
      }
      vs.push_back(v);
    }
    j["views"] = vs;
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("laser-plane calibration: %d reference points in %zu of %zu images\n", q.points,
                r.used.size(), views.size());
    std::printf("  back-projection error      mean      std      max\n");
    std::printf("    image (px)            %8.4f %8.4f %8.4f\n", q.px.mean, q.px.std, q.px.max);
    std::printf("    laser plane (mm)      %8.4f %8.4f %8.4f\n", q.mm.mean, q.mm.std, q.mm.max);
    const auto c = r.model.camera_centre_world();
    std::printf("  camera centre (world, mm): x %.1f  y %.1f  z %.1f\n", c.x(), c.y(), c.z());
    std::printf("  per image:\n");
    for (std::size_t i = 0; i < views.size(); ++i) {
      if (views[i].found)
        std::printf("    %-40s x %8.1f mm: mean %.4f px %.4f mm\n", views[i].name.c_str(),
                    a.x_mm[i], sum_px[i] / std::max(1, count[i]), sum_mm[i] / std::max(1, count[i]));
      else
        std::printf("    %-40s skipped: %s\n", views[i].name.c_str(), views[i].reason.c_str());
    }
    std::printf("  written to %s\n", a.out.c_str());
  }
  return 0;
}

}  // namespace

void add_calibrate_verb(CLI::App& app, int& exit_code) {
  CLI::App* cal = app.add_subcommand(
      "calibrate",
      "Calibrate the camera: 'intrinsic' from checkerboard images, then 'laser-plane' from a "
      "pattern lying in the laser plane. See docs/calibration.md.");
  cal->require_subcommand(1);

  auto ia = std::make_shared<IntrinsicArgs>();
  CLI::App* in = cal->add_subcommand(
      "intrinsic",
      "Intrinsic calibration (camera matrix, distortion) from checkerboard images. Views where the "
      "board is not found, blurred or cut are listed and skipped; soft views are used and listed "
      "with a warning. Writes a calibration file without laser plane.");
  in->add_option("--board", ia->board, "Board type (chessboard)")->capture_default_str();
  in->add_option("--cols", ia->cols, "Inner corners along the board's rows (e.g. 16 for 17 squares)")
      ->required();
  in->add_option("--rows", ia->rows, "Inner corners along the board's columns (e.g. 11 for 12 squares)")
      ->required();
  in->add_option("--square-mm", ia->square_mm, "Side of one square, mm")->required();
  in->add_option("--out", ia->out, "Calibration file to write (calibration.yaml)")->required();
  in->add_flag("--json", ia->json, "Print one JSON object instead of text");
  in->add_flag("--tangential", ia->tangential, "Also estimate tangential distortion p1, p2");
  in->add_flag("--no-k3", ia->no_k3, "Fix k3 = 0 (few views or a narrow lens)");
  in->add_option("--warn-edge-width-ratio", ia->warn_edge_width_ratio,
                 "Views whose mean edge width (10-90 %) exceeds this fraction of the square side "
                 "in the image are used but listed as soft")
      ->capture_default_str();
  in->add_option("--max-edge-width-ratio", ia->max_edge_width_ratio,
                 "Views whose mean edge width exceeds this fraction of the square side are "
                 "rejected as blurred")
      ->capture_default_str();
  in->add_option("--max-edge-width-px", ia->max_edge_width_px,
                 "Also reject as blurred views whose mean edge width exceeds this many pixels "
                 "(0 = no absolute limit)")
      ->capture_default_str();
  in->add_option("images", ia->images, "Checkerboard images (grey or colour, 8/16 bit)")
      ->required()
      ->check(CLI::ExistingFile);
  in->callback([ia, &exit_code] { exit_code = run_intrinsic(*ia); });

  auto la = std::make_shared<LaserArgs>();
  CLI::App* lp = cal->add_subcommand(
      "laser-plane",
      "Laser-plane calibration from a pattern lying in the laser plane, imaged at several "
      "positions across the field of view. Needs the intrinsic calibration (--camera). Reports the "
      "back-projection error in px and mm (mean, std, max) and writes the full calibration file.");
  lp->add_option("--camera", la->camera, "Calibration file with the intrinsics")->required();
  lp->add_option("--pattern", la->pattern, "rhombus (centroids) or chessboard (inner corners)")
      ->capture_default_str();
  lp->add_option("--cols", la->cols, "Reference points along the laser line")->capture_default_str();
  lp->add_option("--rows", la->rows, "Reference points up the sheet")->capture_default_str();
  lp->add_option("--pitch-mm", la->pitch_mm, "Spacing of the reference points, mm")->required();
  lp->add_option("--diag-u-mm", la->diag_u_mm,
                 "Rhombus diagonal along the laser line, mm (default 0.6 x pitch)");
  lp->add_option("--diag-v-mm", la->diag_v_mm,
                 "Rhombus diagonal up the sheet, mm (default 0.6 x pitch)");
  lp->add_option("--x-mm", la->x_mm,
                 "x of the first (left, bottom) reference point in each image, mm, comma separated")
      ->delimiter(',');
  lp->add_option("--x-start-mm", la->x_start_mm, "Instead of --x-mm: x of the first image, mm");
  lp->add_option("--x-step-mm", la->x_step_mm, "Instead of --x-mm: shift between images, mm");
  lp->add_option("--z-mm", la->z_mm, "Height of the bottom row of reference points above the roll "
                                     "path, mm")
      ->capture_default_str();
  lp->add_option("--laser-angle-deg", la->angle_deg, "Laser plane tilt from the vertical, degrees")
      ->capture_default_str();
  lp->add_option("--out", la->out, "Calibration file to write")->required();
  lp->add_flag("--json", la->json, "Print one JSON object instead of text");
  lp->add_option("images", la->images, "Images of the pattern, one per position")
      ->required()
      ->check(CLI::ExistingFile);
  lp->callback([la, &exit_code] { exit_code = run_laser(*la); });
}

}  // namespace flatsight::tools
