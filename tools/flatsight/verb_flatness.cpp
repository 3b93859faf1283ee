// flatsight flatness: flatness profiles (eq. 9, 1, 2) from per-fibre heights measured by anything.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "flatsight/flatness/integration.hpp"
#include "flatsight/geometry/camera_model.hpp"
#include "flatsight/flatness/map.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {

void write_summary_header(std::FILE* f, const flatness::FlatnessProfile& p) {
  std::fprintf(f, "interval,start_m,end_m,defect,defect_score,max_iunits,range_iunits");
  for (std::size_t k = 0; k < p.shape_coefficients.size(); ++k) std::fprintf(f, ",c%zu", k + 1);
  for (std::size_t z = 0; z < p.zone_iunits.size(); ++z) std::fprintf(f, ",zone_%zu", z);
  std::fprintf(f, ",frames,coverage,fibres_invalid,quality_flags,usable\n");
}

void write_summary_row(std::FILE* f, const flatness::FlatnessProfile& p) {
  std::fprintf(f, "%u,%.9g,%.9g,%s,%.4f,%.9g,%.9g", p.interval, p.start_m, p.end_m, flatness::to_string(p.defect),
               p.defect_score, p.max_iunits, p.range_iunits);
  for (double c : p.shape_coefficients) std::fprintf(f, ",%.9g", c);
  for (double z : p.zone_iunits) std::fprintf(f, ",%.9g", z);
  std::fprintf(f, ",%u,%.6f,%u,%u,%d\n", p.quality.frames, p.quality.coverage, p.quality.fibres_invalid,
               p.quality.flags, p.quality.usable ? 1 : 0);
}

}  // namespace

void add_flatness_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand(
      "flatness",
      "Flatness profiles offline from per-fibre heights: fibre lengths by eq. (9) over integration\n"
      "intervals, I-units by eq. (1), steepness by eq. (2); the same integrator as the service.\n"
      "Input CSV header: stamp_ns,speed_mps,h_0,h_1,... (one row per frame; heights in mm; an empty\n"
      "field or nan is a missing value). Output CSV header: interval,start_m,end_m,fibre,iunits,\n"
      "steepness_pct (one row per fibre per interval; empty values for an invalid fibre).");
  struct Options {
    std::string heights, out, summary, strip_id, reference = "mean";
    double interval_m = 2.0;
    double overlap = 0.0;
    double max_gap_m = 0.15;
    double laser_angle_deg = 0.0;
  };
  auto o = std::make_shared<Options>();
  const flatness::IntegrationParams defaults;
  o->interval_m = defaults.interval_m;
  o->overlap = defaults.overlap;
  o->max_gap_m = defaults.max_gap_m;
  verb->add_option("--heights", o->heights, "input CSV of fibre heights per frame")->required();
  verb->add_option("--out", o->out, "output CSV of the profiles")->required();
  verb->add_option("--interval-m", o->interval_m, "integration interval length along the strip, m")
      ->capture_default_str();
  verb->add_option("--overlap", o->overlap,
                   "overlap of consecutive intervals as a fraction of the interval, [0, 0.95]\n"
                   "(0.5: a profile every half interval, the paper's Fig. 4)")
      ->capture_default_str();
  verb->add_option("--reference", o->reference,
                   "reference fibre of eq. (1): mean (zero-mean profile), shortest (all >= 0) or centre")
      ->check(CLI::IsMember({"shortest", "centre", "center", "mean"}))
      ->capture_default_str();
  verb->add_option("--max-gap-m", o->max_gap_m,
                   "longest stretch along the strip bridged by interpolation, m (must exceed speed/fps)")
      ->capture_default_str();
  verb->add_option("--laser-angle-deg", o->laser_angle_deg,
                   "laser plane's angle from the vertical, degrees, when the heights were measured by a\n"
                   "laser line (laser_plane.angle_deg of the extraction's calibration.yaml): a point at\n"
                   "height z lies z tan(angle) behind the line on the strip. 0: heights already at their\n"
                   "positions along the strip")
      ->check(CLI::Range(0.0, 80.0))
      ->capture_default_str();
  verb->add_option("--strip-id", o->strip_id, "strip id put in the profiles (default: the input file's stem)");
  verb->add_option("--summary", o->summary,
                   "also write one CSV row per interval: defect class, shape coefficients c1.. (Legendre:\n"
                   "c1 tilt, c2 bending, c3 cubic, c4 quarter), zone values and quality");
  verb->callback([o, &exit_code] {
    exit_code = 1;
    flatness::IntegrationParams params;
    params.interval_m = o->interval_m;
    params.overlap = o->overlap;
    params.max_gap_m = o->max_gap_m;
    params.laser_tan = geometry::LaserPlane{o->laser_angle_deg, 0.0}.tan_angle();
    flatness::parse_reference(o->reference, &params.reference);

    flatness::HeightsTable table;
    std::string error;
    std::fprintf(stderr, "flatsight flatness: reading %s\n", o->heights.c_str());
    if (!flatness::read_heights_csv(o->heights, table, &error)) {
      std::fprintf(stderr, "flatsight flatness: %s\n", error.c_str());
      return;
    }
    params.fibre_count = table.fibre_count;
    if (!params.validate(&error)) {
      std::fprintf(stderr, "flatsight flatness: %s (from --interval-m/--overlap/--max-gap-m or the %d fibres of %s)\n",
                   error.c_str(), table.fibre_count, o->heights.c_str());
      exit_code = 2;
      return;
    }
    std::ofstream out(o->out);
    if (!out) {
      std::fprintf(stderr, "flatsight flatness: %s: cannot open for writing\n", o->out.c_str());
      return;
    }
    std::FILE* summary = nullptr;
    if (!o->summary.empty()) {
      summary = std::fopen(o->summary.c_str(), "w");
      if (summary == nullptr) {
        std::fprintf(stderr, "flatsight flatness: %s: cannot open for writing\n", o->summary.c_str());
        return;
      }
    }
    flatness::write_profiles_csv_header(out);
    const std::string strip_id =
        o->strip_id.empty() ? std::filesystem::path(o->heights).stem().string() : o->strip_id;
    flatness::FlatnessIntegrator integ(params);
    integ.begin_strip(strip_id);
    std::size_t profiles = 0, unusable = 0;
    flatness::FlatnessProfile p;
    std::printf("%8s %9s %9s %-18s %9s %9s %6s %s\n", "INTERVAL", "START_M", "END_M", "DEFECT", "MAX_I", "RANGE_I",
                "FLAGS", "USABLE");
    auto drain = [&] {
      while (integ.pop_profile(p)) {
        if (summary != nullptr && profiles == 0) write_summary_header(summary, p);
        flatness::write_profiles_csv_rows(out, p);
        if (summary != nullptr) write_summary_row(summary, p);
        std::printf("%8u %9.3f %9.3f %-18s %9.2f %9.2f %6u %s\n", p.interval, p.start_m, p.end_m,
                    flatness::to_string(p.defect), p.max_iunits, p.range_iunits, p.quality.flags,
                    p.quality.usable ? "yes" : "no");
        ++profiles;
        if (!p.quality.usable) ++unusable;
      }
    };
    const std::size_t rows = table.rows.size();
    for (std::size_t i = 0; i < rows; ++i) {
      const auto& row = table.rows[i];
      integ.add_speed(row.stamp_ns, row.speed_mps);
      integ.add_frame(i, row.stamp_ns, row.heights_mm, row.valid);
      drain();
      if (rows >= 20000 && i % 10000 == 9999)
        std::fprintf(stderr, "flatsight flatness: %zu / %zu frames, %.1f m\n", i + 1, rows, integ.position_m());
    }
    integ.end_strip();
    drain();
    if (summary != nullptr) std::fclose(summary);
    out.flush();
    if (!out) {
      std::fprintf(stderr, "flatsight flatness: %s: write error\n", o->out.c_str());
      return;
    }
    std::fprintf(stderr,
                 "flatsight flatness: %zu frames (%llu rejected, %llu speed samples rejected), %.3f m, %zu profiles "
                 "(%zu not usable) -> %s\n",
                 rows, static_cast<unsigned long long>(integ.frames_rejected()),
                 static_cast<unsigned long long>(integ.speed_rejected()), integ.position_m(), profiles, unusable,
                 o->out.c_str());
    if (profiles == 0)
      std::fprintf(stderr, "flatsight flatness: warning: the strip (%.3f m) is shorter than one interval (%.3f m)\n",
                   integ.position_m(), params.interval_m);
    exit_code = 0;
  });
}

}  // namespace flatsight::tools
