// flatsight simulate: renders a scenario of the strip emulator to PNG frames and truth files.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/sim/calibration_targets.hpp"
#include "flatsight/sim/emulator.hpp"
#include "emulated_recording.hpp"
#include "flatsight/sim/scenario.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {

namespace fs = std::filesystem;

struct SimulateOptions {
  std::string scenario;
  int frames = -1;
  long long seed = -1;
  std::string out;
  bool calibration_targets = false;
  int checkerboard_views = 20;
  int laser_plane_views = 8;
  std::string record;
  int record_raw_every = 0;
};

std::string frame_name(int k) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d.png", k);
  return buf;
}

bool write_png(const fs::path& path, const cv::Mat& image) {
  try {
    return cv::imwrite(path.string(), image, {cv::IMWRITE_PNG_COMPRESSION, 1});
  } catch (const cv::Exception&) {
    return false;
  }
}

void write_true_calibration(const fs::path& path, const sim::StripEmulator& emu,
                            const std::string& source) {
  geometry::CalibrationData data;
  data.model = emu.camera();
  data.has_laser_plane = true;
  data.date_utc = geometry::utc_now_iso8601();
  data.source = source;
  data.settings["scenario"] = emu.scenario().name;
  data.settings["seed"] = std::to_string(emu.seed());
  geometry::write_calibration(path.string(), data);
}

int run_frames(const SimulateOptions& opt, const sim::Scenario& scenario, std::uint64_t seed) {
  const fs::path out(opt.out);
  fs::create_directories(out / "frames");
  fs::create_directories(out / "truth");
  const sim::StripEmulator emu(scenario, seed);
  const int frames = opt.frames > 0 ? opt.frames : scenario.camera.frames;

  {
    std::ofstream f(out / "scenario.yaml");
    sim::Scenario written = scenario;
    written.seed = seed;
    f << sim::scenario_to_yaml(written);
    if (!f) throw std::runtime_error((out / "scenario.yaml").string() + ": cannot write");
  }
  write_true_calibration(out / "calibration.yaml", emu,
                         "flatsight simulate --scenario " + opt.scenario);

  std::ofstream stripe(out / "truth" / "stripe.csv");
  std::ofstream frames_csv(out / "truth" / "frames.csv");
  std::ofstream heights(out / "truth" / "fibre_heights.csv");
  if (!stripe || !frames_csv || !heights) {
    throw std::runtime_error((out / "truth").string() + ": cannot write the truth files");
  }
  stripe << "frame,column,row\n";
  frames_csv << "frame,stamp_ns,s_m,speed_mps,strip_present,edge_left_x_mm,edge_right_x_mm,"
                "edge_left_col,edge_right_col,flutter_mm\n";
  heights << "frame,fibre,x_mm,z_mm\n";
  char line[256];

  cv::Mat image;
  sim::FrameTruth truth;
  double t = 0.0;
  for (int k = 0; k < frames; ++k) {
    emu.render_into(t, image, truth);
    const fs::path png = out / "frames" / frame_name(k);
    if (!write_png(png, image)) throw std::runtime_error(png.string() + ": cannot write the frame");
    for (int c = 0; c < image.cols; ++c) {
      if (!truth.visible(c)) continue;
      std::snprintf(line, sizeof(line), "%d,%d,%.6f\n", k, c, truth.row[c]);
      stripe << line;
    }
    std::snprintf(line, sizeof(line), "%d,%lld,%.9f,%.6f,%d,%.4f,%.4f,%.4f,%.4f,%.6f\n", k,
                  static_cast<long long>(truth.stamp_ns), truth.s_m, truth.speed_mps,
                  truth.strip_present ? 1 : 0, truth.edge_left_x_mm, truth.edge_right_x_mm,
                  truth.edge_left_col, truth.edge_right_col, truth.flutter_mm);
    frames_csv << line;
    if (truth.strip_present) {
      for (std::size_t j = 0; j < truth.fibre_z_mm.size(); ++j) {
        if (!std::isfinite(truth.fibre_z_mm[j])) continue;
        std::snprintf(line, sizeof(line), "%d,%zu,%.4f,%.6f\n", k, j, truth.fibre_x_mm[j],
                      truth.fibre_z_mm[j]);
        heights << line;
      }
    }
    if ((k + 1) % std::max(1, frames / 20) == 0 || k + 1 == frames) {
      std::fprintf(stderr, "simulate: frame %d/%d  t=%.3f s  s=%.3f m  speed=%.3f m/s%s\n", k + 1,
                   frames, t, truth.s_m, truth.speed_mps, truth.strip_present ? "" : "  (no strip)");
    }
    if (k + 1 < frames) t = emu.next_frame_time_s(t);
  }

  // Velocimeter samples over the frames' time span.
  {
    std::ofstream speed(out / "speed.csv");
    speed << "stamp_ns,speed_mps,true_speed_mps\n";
    const double rate = scenario.velocimeter.rate_hz;
    const auto last = static_cast<long long>(std::floor(t * rate + 1e-9));
    for (long long i = 0; i <= last; ++i) {
      const sim::SpeedReading r = emu.velocimeter_at(static_cast<double>(i) / rate);
      if (r.valid) {
        std::snprintf(line, sizeof(line), "%lld,%.6f,%.6f\n", static_cast<long long>(r.stamp_ns),
                      r.speed_mps, r.true_speed_mps);
      } else {
        std::snprintf(line, sizeof(line), "%lld,nan,%.6f\n", static_cast<long long>(r.stamp_ns),
                      r.true_speed_mps);
      }
      speed << line;
    }
  }

  // Integration intervals that have passed the laser line by the last frame.
  {
    std::ofstream fibres(out / "truth" / "fibres.csv");
    fibres << "interval,fibre,x_mm,iunits\n";
    const int intervals = emu.intervals_completed_by(t);
    for (int i = 0; i < intervals; ++i) {
      const sim::IntervalTruth it = emu.interval_truth(i);
      for (std::size_t j = 0; j < it.iunits.size(); ++j) {
        std::snprintf(line, sizeof(line), "%d,%zu,%.4f,%.6f\n", i, j, it.fibre_x_mm[j], it.iunits[j]);
        fibres << line;
      }
      std::fprintf(stderr, "simulate: interval %d/%d truth (s %.2f..%.2f m)\n", i + 1, intervals,
                   it.s0_m, it.s1_m);
    }
  }
  std::fprintf(stderr, "simulate: wrote %d frames to %s\n", frames, out.string().c_str());
  return 0;
}

int run_targets(const SimulateOptions& opt, const sim::Scenario& scenario, std::uint64_t seed) {
  const fs::path out(opt.out);
  const fs::path intr = out / "calibration" / "intrinsics";
  const fs::path lasr = out / "calibration" / "laser_plane";
  fs::create_directories(intr);
  fs::create_directories(lasr);
  const sim::StripEmulator emu(scenario, seed);
  write_true_calibration(out / "calibration.yaml", emu,
                         "flatsight simulate --calibration-targets --scenario " + opt.scenario);
  {
    std::ofstream f(out / "scenario.yaml");
    sim::Scenario written = scenario;
    written.seed = seed;
    f << sim::scenario_to_yaml(written);
  }
  std::fprintf(stderr, "simulate: preparing the target renderer\n");
  const sim::TargetRenderer renderer(emu.camera());
  sim::TargetImageOptions io;
  io.bit_depth = scenario.camera.bit_depth;
  io.seed = seed;
  char line[256];

  const sim::CheckerboardSpec board;
  const auto poses = sim::checkerboard_poses(emu.camera(), board, opt.checkerboard_views, seed);
  std::ofstream ic(out / "calibration" / "intrinsics_points.csv");
  ic << "image,point,u_mm,v_mm,col,row\n";
  for (std::size_t k = 0; k < poses.size(); ++k) {
    io.seed = seed + k;
    const sim::RenderedTarget t = renderer.render_checkerboard(board, poses[k], io);
    if (!write_png(intr / frame_name(static_cast<int>(k)), t.image)) {
      throw std::runtime_error((intr / frame_name(static_cast<int>(k))).string() + ": cannot write");
    }
    for (std::size_t p = 0; p < t.reference_px.size(); ++p) {
      std::snprintf(line, sizeof(line), "%zu,%zu,%.4f,%.4f,%.6f,%.6f\n", k, p,
                    t.reference_target_mm[p].x(), t.reference_target_mm[p].y(), t.reference_px[p].x,
                    t.reference_px[p].y);
      ic << line;
    }
    std::fprintf(stderr, "simulate: checkerboard %zu/%zu\n", k + 1, poses.size());
  }

  const sim::RhombusPatternSpec sheet;
  const double half = scenario.installation.roll_path_width_mm / 2.0;
  const auto xs = sim::rhombus_sheet_positions(sheet, half, opt.laser_plane_views);
  std::ofstream lc(out / "calibration" / "laser_plane_points.csv");
  lc << "image,point,x_mm,z_mm,col,row\n";
  for (std::size_t k = 0; k < xs.size(); ++k) {
    io.seed = seed + 1000 + k;
    const sim::RenderedTarget t = renderer.render_rhombus_in_laser_plane(sheet, xs[k], sheet.margin_mm, io);
    if (!write_png(lasr / frame_name(static_cast<int>(k)), t.image)) {
      throw std::runtime_error((lasr / frame_name(static_cast<int>(k))).string() + ": cannot write");
    }
    for (std::size_t p = 0; p < t.reference_px.size(); ++p) {
      std::snprintf(line, sizeof(line), "%zu,%zu,%.4f,%.4f,%.6f,%.6f\n", k, p,
                    t.reference_laser[p].x_mm, t.reference_laser[p].z_mm, t.reference_px[p].x,
                    t.reference_px[p].y);
      lc << line;
    }
    std::fprintf(stderr, "simulate: laser-plane sheet %zu/%zu\n", k + 1, xs.size());
  }
  std::fprintf(stderr, "simulate: wrote calibration targets to %s\n", out.string().c_str());
  return 0;
}

}  // namespace

void add_simulate_verb(CLI::App& app, int& exit_code) {
  auto opt = std::make_shared<SimulateOptions>();
  CLI::App* sub = app.add_subcommand(
      "simulate",
      "Render a strip-emulator scenario: DIR/frames/NNNNNN.png, DIR/truth/stripe.csv "
      "(frame,column,row), DIR/truth/fibres.csv (interval,fibre,x_mm,iunits), DIR/speed.csv "
      "(stamp_ns,speed_mps,true_speed_mps), DIR/calibration.yaml (the true camera and laser "
      "plane), DIR/scenario.yaml (every default filled in); also DIR/truth/frames.csv (stamps, "
      "edges) and DIR/truth/fibre_heights.csv. See docs/simulator.md.");
  sub->add_option("--scenario", opt->scenario, "Scenario YAML file (deploy/scenarios/*.yaml)")
      ->required();
  sub->add_option("--frames", opt->frames, "Number of frames (default: the scenario's camera.frames)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--seed", opt->seed, "Random seed (default: the scenario's seed)")
      ->check(CLI::NonNegativeNumber);
  auto* out = sub->add_option("--out", opt->out, "Output directory (created)");
  auto* record = sub->add_option(
      "--record", opt->record,
      "Instead of PNG frames and truth files, write the frames and the velocimeter's samples into\n"
      "the recording FILE (MCAP, as the recorder writes one: docs/recording.md), with the true\n"
      "calibration in its metadata");
  out->excludes(record);
  sub->add_option("--record-raw-every", opt->record_raw_every,
                  "With --record: store every Nth frame RAW instead of zlib (as the recorder does when "
                  "compression falls behind)")
      ->check(CLI::NonNegativeNumber);
  sub->add_flag("--calibration-targets", opt->calibration_targets,
                "Render the calibration image sets instead (checkerboard poses for the intrinsics, "
                "rhombus sheet in the laser plane moved across the field of view)");
  sub->add_option("--checkerboard-views", opt->checkerboard_views,
                  "With --calibration-targets: number of checkerboard poses")
      ->check(CLI::Range(1, 500));
  sub->add_option("--laser-plane-views", opt->laser_plane_views,
                  "With --calibration-targets: number of rhombus-sheet positions")
      ->check(CLI::Range(1, 100));
  sub->callback([opt, &exit_code]() {
    const sim::ScenarioLoad load = sim::load_scenario_file(opt->scenario);
    if (!load.ok()) {
      for (const auto& e : load.errors) std::fprintf(stderr, "flatsight simulate: %s\n", e.c_str());
      exit_code = 1;
      return;
    }
    const std::uint64_t seed =
        opt->seed >= 0 ? static_cast<std::uint64_t>(opt->seed) : load.scenario.seed;
    if (opt->out.empty() && opt->record.empty()) {
      std::fprintf(stderr, "flatsight simulate: give --out DIR or --record FILE\n");
      exit_code = 2;
      return;
    }
    try {
      if (!opt->record.empty()) {
        EmulatedRecordingOptions ro;
        ro.frames = opt->frames;
        ro.seed = seed;
        ro.raw_every = opt->record_raw_every;
        ro.name = load.scenario.name;
        ro.scenario_file = opt->scenario;
        const EmulatedRecordingResult r = write_emulated_recording(load.scenario, opt->record, ro);
        std::fprintf(stderr, "simulate: wrote %llu frames and %llu speed samples to %s (%llu bytes)\n",
                     static_cast<unsigned long long>(r.frames), static_cast<unsigned long long>(r.speed_samples),
                     opt->record.c_str(), static_cast<unsigned long long>(r.bytes));
        exit_code = 0;
        return;
      }
      exit_code = opt->calibration_targets ? run_targets(*opt, load.scenario, seed)
                                           : run_frames(*opt, load.scenario, seed);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "flatsight simulate: %s\n", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace flatsight::tools
