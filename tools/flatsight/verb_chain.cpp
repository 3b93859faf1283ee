// flatsight chain: an emulated strip through the whole measurement chain in one process (the same
// library code as the services), compared with the emulator's truth.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "flatsight/common/latency_stats.hpp"

#include "flatsight/flatness/map.hpp"
#include "flatsight/pipeline/emulated_run.hpp"
#include "flatsight/sim/scenario.hpp"
#include "flatsight/stripe/config.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {
// 90 % dispersion: the 90th percentile of |error|.
double p90_abs(std::vector<double> v) {
  for (auto& x : v) x = std::abs(x);
  return flatsight::common::percentile(std::move(v), 90.0);
}
}  // namespace

void add_chain_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand(
      "chain",
      "Run an emulated strip through the whole chain (extraction, calibration, integration) in one "
      "process and compare the flatness profiles with the emulator's truth");
  struct Options {
    std::string scenario, out, stripe_params;
    std::uint64_t seed = 0;
    bool seed_given = false;
    int frames = 0;
    int fibres = 200;
    double interval_m = 2.0;
    double overlap = 0.0;
    double frames_per_m = 20.0;
    double skip_head_m = 0.0;
    bool json = false;
  };
  auto o = std::make_shared<Options>();
  verb->add_option("--scenario", o->scenario, "scenario file (deploy/scenarios/*.yaml)")->required();
  verb->add_option("--seed", o->seed, "noise seed (default: the scenario's)");
  verb->add_option("--frames", o->frames, "frames to run (default: until the strip's tail has passed)")
      ->check(CLI::NonNegativeNumber);
  verb->add_option("--out", o->out, "directory for profiles.csv, errors.csv, map.png, summary.json");
  verb->add_option("--stripe-params", o->stripe_params, "extraction parameters (YAML, docs/extraction.md)");
  verb->add_option("--fibres", o->fibres, "fibres across the strip")->check(CLI::Range(1, 1024))->capture_default_str();
  verb->add_option("--interval-m", o->interval_m, "integration interval, m")->check(CLI::Range(0.05, 1000.0))->capture_default_str();
  verb->add_option("--overlap", o->overlap, "overlap of intervals, fraction")->check(CLI::Range(0.0, 0.95))->capture_default_str();
  verb->add_option("--frames-per-m", o->frames_per_m, "frame rate per metre of strip")->check(CLI::Range(0.5, 500.0))->capture_default_str();
  verb->add_option("--skip-head-m", o->skip_head_m, "leave profiles starting this close to the head out of the comparison")
      ->check(CLI::NonNegativeNumber);
  verb->add_flag("--json", o->json, "print the summary as one JSON object");
  verb->callback([o, verb, &exit_code] {
    const auto load = sim::load_scenario_file(o->scenario);
    if (!load.ok()) {
      for (const auto& e : load.errors) std::fprintf(stderr, "flatsight chain: %s\n", e.c_str());
      exit_code = 2;
      return;
    }
    pipeline::EmulatedRunParams params;
    std::string error;
    if (!o->stripe_params.empty() &&
        !stripe::load_extraction_params(o->stripe_params, params.processing.extraction, &error)) {
      std::fprintf(stderr, "flatsight chain: %s\n", error.c_str());
      exit_code = 2;
      return;
    }
    params.frames = o->frames;
    params.frames_per_m = o->frames_per_m;
    params.skip_head_m = o->skip_head_m;
    params.integration.layout.fibre_count = o->fibres;
    params.integration.integration.fibre_count = o->fibres;
    params.integration.integration.interval_m = o->interval_m;
    params.integration.integration.overlap = o->overlap;
    const std::uint64_t seed = verb->count("--seed") > 0 ? o->seed : load.scenario.seed;
    const bool tty = isatty(2) != 0;
    const auto result = pipeline::run_emulated(load.scenario, seed, params, [tty](int f, int total) {
      // On a terminal one updating line; in a log a line every 1000 frames.
      if (!tty && f % 1000 != 0) return;
      if (total > 0) std::fprintf(stderr, tty ? "\rflatsight chain: frame %d of %d" : "flatsight chain: frame %d of %d\n", f, total);
      else std::fprintf(stderr, tty ? "\rflatsight chain: frame %d" : "flatsight chain: frame %d\n", f);
    });
    if (tty) std::fprintf(stderr, "\n");
    if (!result.ok) {
      std::fprintf(stderr, "flatsight chain: %s\n", result.message.c_str());
      exit_code = 1;
      return;
    }
    std::vector<double> errs;
    double sum = 0.0, max_abs = 0.0;
    for (const auto& e : result.errors) {
      errs.push_back(e.error_iu);
      sum += e.error_iu;
      max_abs = std::max(max_abs, std::abs(e.error_iu));
    }
    int usable = 0;
    for (const auto& p : result.profiles) usable += p.quality.usable ? 1 : 0;
    nlohmann::json summary = {
        {"scenario", load.scenario.name},
        {"seed", seed},
        {"frames", result.frames},
        {"profiles", result.profiles.size()},
        {"profiles_usable", usable},
        {"fibres_compared", result.errors.size()},
        {"mean_error_iu", errs.empty() ? 0.0 : sum / static_cast<double>(errs.size())},
        {"p90_abs_error_iu", p90_abs(errs)},
        {"max_abs_error_iu", max_abs},
        {"mean_extraction_us", result.mean_extraction_us},
        {"max_extraction_us", result.max_extraction_us},
        {"mean_integration_us", result.mean_integration_us}};
    nlohmann::json defects = nlohmann::json::object();
    for (const auto& p : result.profiles) defects[flatness::to_string(p.defect)] = defects.value(flatness::to_string(p.defect), 0) + 1;
    summary["defects"] = defects;
    nlohmann::json per_profile = nlohmann::json::array();
    for (const auto& p : result.profiles) {
      per_profile.push_back({{"interval", p.interval}, {"start_m", p.start_m}, {"usable", p.quality.usable},
                             {"quality_flags", p.quality.flags}, {"coverage", p.quality.coverage},
                             {"fibre_valid_fraction", p.quality.fibre_valid_fraction},
                             {"defect", flatness::to_string(p.defect)}, {"max_iunits", p.max_iunits}});
    }
    summary["profile_quality"] = per_profile;

    if (!o->out.empty()) {
      std::filesystem::create_directories(o->out);
      if (result.roll_path) {
        // The extraction parameters used, roll-path characterisation included: the service's
        // stripe_params file for this installation.
        std::ofstream(std::filesystem::path(o->out) / "stripe.yaml")
            << "# Roll-path characterisation of scenario " << load.scenario.name
            << " (flatsight chain)\n" << stripe::roll_path_to_yaml(*result.roll_path);
      }
      const auto dir = std::filesystem::path(o->out);
      std::ofstream csv(dir / "profiles.csv");
      flatness::write_profiles_csv_header(csv);
      flatness::FlatnessMap map;
      for (const auto& p : result.profiles) {
        flatness::write_profiles_csv_rows(csv, p);
        flatness::append_to_map(p, map);
      }
      std::ofstream ecsv(dir / "errors.csv");
      ecsv << "interval,fibre,x_rel_mm,measured_iu,truth_iu,error_iu\n";
      for (const auto& e : result.errors) {
        ecsv << e.interval << ',' << e.fibre << ',' << e.x_rel_mm << ',' << e.measured_iu << ','
             << e.truth_iu << ',' << e.error_iu << '\n';
      }
      std::ofstream(dir / "summary.json") << summary.dump(2) << '\n';
      if (map.rows() > 0) {
        flatness::MapRenderParams render;
        render.width_mm = load.scenario.strip.width_mm;
        if (!flatness::render_map_png(map, render, (dir / "map.png").string(), &error)) {
          std::fprintf(stderr, "flatsight chain: map: %s\n", error.c_str());
        }
      }
    }
    if (o->json) {
      std::printf("%s\n", summary.dump().c_str());
    } else {
      std::printf("%s (seed %llu): %d frames, %zu profiles (%d usable), %zu fibres compared\n",
                  load.scenario.name.c_str(), static_cast<unsigned long long>(seed), result.frames,
                  result.profiles.size(), usable, result.errors.size());
      std::printf("error vs truth: mean %.3f I, 90%% within +-%.3f I, max %.3f I\n",
                  summary["mean_error_iu"].get<double>(), summary["p90_abs_error_iu"].get<double>(), max_abs);
      std::printf("time per frame: extraction %.0f us (max %.0f), integration %.1f us\n",
                  result.mean_extraction_us, result.max_extraction_us, result.mean_integration_us);
    }
    exit_code = 0;
  });
}

}  // namespace flatsight::tools
