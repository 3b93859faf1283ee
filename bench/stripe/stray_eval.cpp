// Stripe extraction against stray light shaped like the stripe, on the held-out (or tuning) set
// of libs/sim's evaluation split, and on the real photos. JSON on stdout (or --json FILE).
//
// Per condition (scenario family) and combined: columns found of the visible ones, RMS px of the
// inliers, points > 1 px off, bridged (filled) columns > 2 px off, false points (reported where
// there is no stripe or > 3 px off), and the CPU time per frame with the CPU time of a memcpy of
// the same frames in the same rotation (fresh frames: neither finds the frame in cache).
// With --realdata DIR (the directory holding ros2_surface_scanner/): the share of the board's
// span followed on the filtered laser photo and the points on the photo without laser.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/evaluation_split.hpp"
#include "flatsight/sim/scenario.hpp"
#include "flatsight/stripe/config.hpp"
#include "flatsight/stripe/evaluation.hpp"
#include "flatsight/stripe/extractor.hpp"
#include "flatsight/stripe/overlay.hpp"
#include "real_photo_span.hpp"

namespace fs = flatsight;
using namespace flatsight::stripe;

namespace {

struct Options {
  std::string set = "heldout";
  int frames = 4;
  std::string scenario_dir = FLATSIGHT_SCENARIO_DIR;
  std::string config;
  std::string json;
  std::string realdata;
  std::string overlay_dir;
  std::string dump;
  int rounds = 20;
};

void usage(FILE* f) {
  std::fprintf(f,
               "usage: bench_stripe_stray [--set heldout|tuning] [--frames N] [--rounds N]\n"
               "                          [--scenarios DIR] [--config EXTRACTION.yaml] [--json OUT]\n"
               "                          [--realdata DIR] [--overlay-dir DIR] [--dump CSV]\n"
               "Stripe extraction on the stray-light families of the evaluation split (libs/sim\n"
               "evaluation_split.cpp): every family at the held-out seeds (default) or the tuning\n"
               "families at the tuning seeds; N frames per family and seed (default 4); the timing\n"
               "loop runs N rounds over the frames (default 20). --realdata: the directory holding\n"
               "ros2_surface_scanner/ (span followed on the laser photo, points on the photo without\n"
               "laser). --overlay-dir: overlay PNGs of the worst frame of each family\n"
               "and of every frame with a false point. --dump: one\n"
               "CSV line per column of every frame (family, frame, column, true row, visible, reported\n"
               "row, state 0 none / 1 measured / 2 filled, region 1 roll path / 2 product).\n");
}

double thread_cpu_us() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e6 + static_cast<double>(t.tv_nsec) * 1e-3;
}

std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

std::string stats_json(const AccuracyStats& a) {
  std::ostringstream o;
  o << "{\"frames\": " << a.frames << ", \"visible_columns\": " << a.visible_columns
    << ", \"found\": " << num(a.found_fraction()) << ", \"rms_px\": " << num(a.rms_px())
    << ", \"over_1px\": " << a.over_1px << ", \"over_1px_pct\": " << num(a.over_1px_percent())
    << ", \"bridged\": " << a.bridged << ", \"bridged_over_2px\": " << a.bridged_over_2px
    << ", \"bridged_over_2px_pct\": " << num(a.bridged_over_2px_percent())
    << ", \"false_points\": " << a.false_points << "}";
  return o.str();
}

std::optional<RollPath> characterise(const fs::sim::Scenario& sc, const ExtractionParams& p) {
  fs::sim::Scenario empty = sc;
  empty.adverse = fs::sim::AdverseSettings{};
  empty.strip.head_gap_m = 1000.0;
  fs::sim::StripEmulator em(empty, 1);
  const RollPathFit fit = fit_roll_path({em.render_at(0.0).image}, p);
  if (!fit.ok) return std::nullopt;
  return fit.roll_path;
}

struct Family {
  std::string name;
  bool heldout_family = false;
  AccuracyStats acc;
  double cpu_us = 0, memcpy_us = 0;
  int frames = 0;
};

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* what) -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "bench_stripe_stray: %s needs a value\n", what);
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      usage(stdout);
      return 0;
    } else if (a == "--set") {
      o.set = value("--set");
      if (o.set != "heldout" && o.set != "tuning") {
        std::fprintf(stderr, "bench_stripe_stray: --set: expected heldout or tuning, got '%s'\n", o.set.c_str());
        return 2;
      }
    } else if (a == "--frames" || a == "--rounds") {
      const std::string v = value(a.c_str());
      char* end = nullptr;
      const long n = std::strtol(v.c_str(), &end, 10);
      if (!end || *end || n < 1 || n > 10000) {
        std::fprintf(stderr, "bench_stripe_stray: %s: expected an integer in [1, 10000], got '%s'\n", a.c_str(),
                     v.c_str());
        return 2;
      }
      (a == "--frames" ? o.frames : o.rounds) = static_cast<int>(n);
    } else if (a == "--scenarios") {
      o.scenario_dir = value("--scenarios");
    } else if (a == "--config") {
      o.config = value("--config");
    } else if (a == "--json") {
      o.json = value("--json");
    } else if (a == "--realdata") {
      o.realdata = value("--realdata");
    } else if (a == "--overlay-dir") {
      o.overlay_dir = value("--overlay-dir");
    } else if (a == "--dump") {
      o.dump = value("--dump");
    } else {
      std::fprintf(stderr, "bench_stripe_stray: unknown argument '%s' (see --help)\n", a.c_str());
      return 2;
    }
  }
  ExtractionParams base;
  if (!o.config.empty()) {
    std::string err;
    if (!load_extraction_params(o.config, base, &err)) {
      std::fprintf(stderr, "bench_stripe_stray: %s\n", err.c_str());
      return 2;
    }
  }
  const fs::sim::EvaluationSplit& split = fs::sim::stray_evaluation_split();
  const bool heldout = o.set == "heldout";
  const auto& seeds = heldout ? split.heldout_seeds : split.tuning_seeds;
  std::vector<Family> fams;
  for (const auto& n : split.tuning_families) fams.push_back({n, false, {}, 0, 0, 0});
  if (heldout) {
    for (const auto& n : split.heldout_families) fams.push_back({n, true, {}, 0, 0, 0});
  }
  std::vector<Family> refs;
  for (const auto& n : split.reference_families) refs.push_back({n, false, {}, 0, 0, 0});
  FILE* dump = nullptr;
  if (!o.dump.empty()) {
    dump = std::fopen(o.dump.c_str(), "w");
    if (!dump) {
      std::fprintf(stderr, "bench_stripe_stray: %s: cannot write\n", o.dump.c_str());
      return 1;
    }
    std::fputs("family,frame,column,truth,visible,row,state,region\n", dump);
  }
  AccuracyStats combined;
  double all_cpu = 0, all_copy = 0;
  int all_frames = 0;
  auto run_family = [&](Family& f) -> bool {
    const std::string path = o.scenario_dir + "/" + f.name + ".yaml";
    const fs::sim::ScenarioLoad ld = fs::sim::load_scenario_file(path);
    if (!ld.ok()) {
      std::fprintf(stderr, "bench_stripe_stray: %s\n", ld.errors.front().c_str());
      return false;
    }
    std::vector<cv::Mat> frames;
    std::vector<fs::sim::FrameTruth> truths;
    ExtractionParams p = base;
    for (const std::uint64_t seed : seeds) {
      fs::sim::StripEmulator em(ld.scenario, seed);
      if (p.white_level <= 0) p.white_level = em.max_value();
      if (!p.roll_path) p.roll_path = characterise(ld.scenario, p);
      int k = 0;
      for (double t = split.first_time_s; k < o.frames && t < 600.0; t += split.time_step_s) {
        if (!em.strip_present_at(t)) continue;
        fs::sim::EmulatedFrame fr = em.render_at(t);
        frames.push_back(fr.image);
        truths.push_back(std::move(fr.truth));
        ++k;
      }
    }
    if (frames.empty()) return false;
    StripeExtractor ex(p);
    ExtractionResult r;
    double worst = -1;
    std::size_t worst_i = 0;
    for (std::size_t i = 0; i < frames.size(); ++i) {
      ex.extract(frames[i], r);
      std::vector<bool> vis(truths[i].row.size());
      for (std::size_t c = 0; c < vis.size(); ++c) vis[c] = truths[i].visible(static_cast<int>(c));
      AccuracyStats one;
      one.add(r, truths[i].row, vis);
      if (dump) {
        for (std::size_t c = 0; c < vis.size(); ++c) {
          const StripePoint& pt = r.points[c];
          std::fprintf(dump, "%s,%zu,%zu,%.4f,%d,%.4f,%d,%d\n", f.name.c_str(), i, c, truths[i].row[c], vis[c] ? 1 : 0,
                       pt.state != PointState::kNone ? pt.row : std::nan(""), static_cast<int>(pt.state),
                       static_cast<int>(pt.region));
        }
      }
      const double bad = static_cast<double>(one.over_1px + one.missing + one.false_points);
      if (bad > worst) {
        worst = bad;
        worst_i = i;
      }
      f.acc.merge(one);
      if (!o.overlay_dir.empty() && one.false_points > 0) {
        const std::string stem = o.overlay_dir + "/" + f.name + "_false_" + std::to_string(i);
        cv::imwrite(stem + ".png", draw_overlay(frames[i], r));
        cv::imwrite(stem + "_frame.png", frames[i]);
      }
    }
    if (!o.overlay_dir.empty()) {
      ex.extract(frames[worst_i], r);
      cv::imwrite(o.overlay_dir + "/" + f.name + "_worst.png", draw_overlay(frames[worst_i], r));
      cv::imwrite(o.overlay_dir + "/" + f.name + "_worst_frame.png", frames[worst_i]);
    }
    // Timing: the frames in rotation, then a memcpy of each in the same rotation.
    const std::size_t bytes = frames[0].total() * frames[0].elemSize();
    std::vector<unsigned char> dst(bytes);
    std::memcpy(dst.data(), frames[0].data, bytes);
    double t_ex = 0, t_cp = 0;
    long long n = 0;
    for (int round = 0; round < o.rounds; ++round) {
      for (std::size_t i = 0; i < frames.size(); ++i) {
        const double t0 = thread_cpu_us();
        ex.extract(frames[i], r);
        const double t1 = thread_cpu_us();
        std::memcpy(dst.data(), frames[(i + frames.size() / 2) % frames.size()].data, bytes);
        const double t2 = thread_cpu_us();
        t_ex += t1 - t0;
        t_cp += t2 - t1;
        ++n;
      }
    }
    f.frames = static_cast<int>(frames.size());
    f.cpu_us = t_ex / static_cast<double>(n);
    f.memcpy_us = t_cp / static_cast<double>(n);
    std::fprintf(stderr,
                 "bench_stripe_stray: %-22s %3d frames  found %.4f  rms %.3f px  >1px %.3f %%  bridged>2px "
                 "%lld/%lld  false %lld  %.0f us (x%.1f memcpy)\n",
                 f.name.c_str(), f.frames, f.acc.found_fraction(), f.acc.rms_px(), f.acc.over_1px_percent(),
                 f.acc.bridged_over_2px, f.acc.bridged, f.acc.false_points, f.cpu_us, f.cpu_us / f.memcpy_us);
    return true;
  };
  for (Family& f : fams) {
    if (!run_family(f)) return 1;
    combined.merge(f.acc);
    all_cpu += f.cpu_us * f.frames;
    all_copy += f.memcpy_us * f.frames;
    all_frames += f.frames;
  }
  for (Family& f : refs)
    if (!run_family(f)) return 1;

  std::ostringstream j;
  j << "{\n  \"set\": \"" << o.set << "\",\n  \"seeds\": [";
  for (std::size_t i = 0; i < seeds.size(); ++i) j << (i ? ", " : "") << seeds[i];
  j << "],\n  \"frames_per_seed\": " << o.frames << ",\n  \"conditions\": {\n";
  auto fam_json = [&](const Family& f) {
    return stats_json(f.acc).substr(0, stats_json(f.acc).size() - 1) + ", \"heldout_family\": " +
           (f.heldout_family ? "true" : "false") + ", \"cpu_us\": " + num(f.cpu_us) + ", \"memcpy_us\": " +
           num(f.memcpy_us) + ", \"x_memcpy\": " + num(f.cpu_us / f.memcpy_us) + "}";
  };
  for (std::size_t i = 0; i < fams.size(); ++i)
    j << "    \"" << fams[i].name << "\": " << fam_json(fams[i]) << (i + 1 < fams.size() ? ",\n" : "\n");
  j << "  },\n  \"combined\": " << stats_json(combined).substr(0, stats_json(combined).size() - 1)
    << ", \"cpu_us\": " << num(all_cpu / all_frames) << ", \"memcpy_us\": " << num(all_copy / all_frames)
    << ", \"x_memcpy\": " << num(all_cpu / all_copy) << "},\n  \"reference\": {\n";
  for (std::size_t i = 0; i < refs.size(); ++i)
    j << "    \"" << refs[i].name << "\": " << fam_json(refs[i]) << (i + 1 < refs.size() ? ",\n" : "\n");
  j << "  }";
  if (!o.realdata.empty()) {
    const std::filesystem::path dir = std::filesystem::path(o.realdata) / "ros2_surface_scanner";
    const cv::Mat laser = cv::imread((dir / "filtered_charuco_board_laser.png").string(), cv::IMREAD_GRAYSCALE);
    const cv::Mat none = cv::imread((dir / "filtered_charuco_board.png").string(), cv::IMREAD_GRAYSCALE);
    if (laser.empty() || none.empty()) {
      std::fprintf(stderr, "bench_stripe_stray: %s: filtered_charuco_board_laser.png or filtered_charuco_board.png missing\n",
                   dir.string().c_str());
      return 1;
    }
    for (const int hw : {3, 4}) {
      ExtractionParams p = base;
      p.roll_path.reset();
      p.peak_half_window_px = hw;
      const ExtractionResult r = extract_stripe(laser, p);
      const RealSpan s = real_photo_span(r);
      const ExtractionResult rn = extract_stripe(none, p);
      int stray = 0;
      for (const auto& pt : rn.points) stray += pt.state != PointState::kNone ? 1 : 0;
      j << ",\n  \"real_photo_window_" << hw << "\": {\"span_columns\": " << s.span_columns
        << ", \"followed\": " << s.followed << ", \"fraction\": " << num(s.fraction())
        << ", \"off_arm_points\": " << s.off_arm << ", \"no_laser_points\": " << stray << "}";
      std::fprintf(stderr, "bench_stripe_stray: real photo (window 2*%d+1): %d of %d span columns = %.3f, %d off the arms, %d points without laser\n",
                   hw, s.followed, s.span_columns, s.fraction(), s.off_arm, stray);
    }
  }
  j << "\n}\n";
  if (dump) std::fclose(dump);
  if (o.json.empty()) {
    std::fputs(j.str().c_str(), stdout);
  } else {
    std::ofstream out(o.json);
    out << j.str();
    if (!out) {
      std::fprintf(stderr, "bench_stripe_stray: %s: cannot write\n", o.json.c_str());
      return 1;
    }
  }
  return 0;
}
