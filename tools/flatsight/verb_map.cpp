// flatsight map: the heat map of a strip from its profiles CSV.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "flatsight/flatness/map.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

void add_map_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand(
      "map",
      "Draw a strip's flatness map (PNG heat map: width in mm across, length in m down, colour bar in\n"
      "I-units, strip id in the title) from a profiles CSV written by `flatsight flatness`.");
  struct Options {
    std::string profiles, png, strip_id;
    flatness::MapRenderParams render;
  };
  auto o = std::make_shared<Options>();
  verb->add_option("PROFILES.csv", o->profiles, "profiles CSV: interval,start_m,end_m,fibre,iunits,steepness_pct")
      ->required();
  verb->add_option("--png", o->png, "output PNG")->required();
  verb->add_option("--width-mm", o->render.width_mm, "strip width for the width axis, mm")->capture_default_str();
  verb->add_option("--limit-iu", o->render.limit_iu,
                   "colour scale limit, I-units (0: from the data, rounded up)")
      ->capture_default_str();
  verb->add_option("--strip-id", o->strip_id, "strip id in the title (default: the CSV file's stem)");
  verb->callback([o, &exit_code] {
    exit_code = 1;
    std::string error;
    if (!o->render.validate(&error)) {
      std::fprintf(stderr, "flatsight map: %s\n", error.c_str());
      exit_code = 2;
      return;
    }
    flatness::FlatnessMap map;
    if (!flatness::read_profiles_csv(o->profiles, map, &error)) {
      std::fprintf(stderr, "flatsight map: %s\n", error.c_str());
      return;
    }
    map.strip_id = o->strip_id.empty() ? std::filesystem::path(o->profiles).stem().string() : o->strip_id;
    if (!flatness::render_map_png(map, o->render, o->png, &error)) {
      std::fprintf(stderr, "flatsight map: %s\n", error.c_str());
      return;
    }
    std::fprintf(stderr, "flatsight map: %zu profiles of %d fibres -> %s\n", map.rows(), map.fibre_count,
                 o->png.c_str());
    exit_code = 0;
  });
}

}  // namespace flatsight::tools
