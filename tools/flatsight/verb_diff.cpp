// flatsight diff A B: two runs' flatness profiles compared fibre by fibre (retune, replay, diff).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flatsight/flatness/map.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {

namespace fsys = std::filesystem;

struct DiffOptions {
  std::string a, b, png;
  bool json = false;
};

// The profiles of one side: strip name -> profiles.csv.
bool collect(const std::string& side, std::map<std::string, std::string>& out, std::string& error) {
  std::error_code ec;
  if (fsys::is_regular_file(side, ec)) {
    out[fsys::path(side).parent_path().filename().string()] = side;
    return true;
  }
  if (!fsys::is_directory(side, ec)) {
    error = side + ": neither a profiles.csv nor a directory of <strip>/profiles.csv";
    return false;
  }
  for (const auto& entry : fsys::directory_iterator(side, ec)) {
    const fsys::path csv = entry.path() / "profiles.csv";
    if (entry.is_directory() && fsys::is_regular_file(csv)) out[entry.path().filename().string()] = csv.string();
  }
  if (out.empty()) {
    error = side + ": no <strip>/profiles.csv in the directory";
    return false;
  }
  return true;
}

struct IntervalDiff {
  std::uint32_t interval = 0;
  double start_m = 0.0, end_m = 0.0;
  double max_abs = 0.0, mean_abs = 0.0;
  int compared = 0, one_side = 0;  ///< fibres valid in both; valid in one side only
  bool bounds_differ = false;      ///< start or end differ
};

struct StripDiff {
  std::string strip;
  std::vector<IntervalDiff> intervals;
  std::vector<std::uint32_t> only_a, only_b;
  double max_abs = 0.0;
  bool identical = true;
  flatness::FlatnessMap delta;  ///< B - A over the common intervals
};

bool diff_strip(const std::string& strip, const std::string& fa, const std::string& fb, StripDiff& d,
                std::string& error) {
  flatness::FlatnessMap a, b;
  if (!flatness::read_profiles_csv(fa, a, &error) || !flatness::read_profiles_csv(fb, b, &error)) return false;
  d.strip = strip;
  if (a.rows() > 0 && b.rows() > 0 && a.fibre_count != b.fibre_count) {
    error = fa + " has " + std::to_string(a.fibre_count) + " fibres, " + fb + " " + std::to_string(b.fibre_count) +
            ": not comparable fibre by fibre";
    return false;
  }
  std::map<std::uint32_t, std::size_t> rows_b;
  for (std::size_t r = 0; r < b.rows(); ++r) rows_b[b.interval[r]] = r;
  std::map<std::uint32_t, bool> seen_b;
  const int n = a.rows() > 0 ? a.fibre_count : b.fibre_count;
  d.delta.strip_id = strip + ": B - A";
  d.delta.fibre_count = n;
  for (std::size_t ra = 0; ra < a.rows(); ++ra) {
    const auto it = rows_b.find(a.interval[ra]);
    if (it == rows_b.end()) {
      d.only_a.push_back(a.interval[ra]);
      d.identical = false;
      continue;
    }
    seen_b[it->first] = true;
    const std::size_t rb = it->second;
    IntervalDiff iv;
    iv.interval = a.interval[ra];
    iv.start_m = a.start_m[ra];
    iv.end_m = a.end_m[ra];
    iv.bounds_differ = a.start_m[ra] != b.start_m[rb] || a.end_m[ra] != b.end_m[rb];
    double sum = 0.0;
    d.delta.interval.push_back(iv.interval);
    d.delta.start_m.push_back(a.start_m[ra]);
    d.delta.end_m.push_back(a.end_m[ra]);
    for (int j = 0; j < n; ++j) {
      const std::size_t ia = ra * static_cast<std::size_t>(n) + static_cast<std::size_t>(j);
      const std::size_t ib = rb * static_cast<std::size_t>(n) + static_cast<std::size_t>(j);
      const bool va = a.valid[ia] != 0, vb = b.valid[ib] != 0;
      if (va != vb) ++iv.one_side;
      if (!va || !vb) {
        d.delta.iunits.push_back(0.0);
        d.delta.valid.push_back(0);
        continue;
      }
      const double delta = b.iunits[ib] - a.iunits[ia];
      if (b.iunits[ib] != a.iunits[ia]) d.identical = false;
      iv.max_abs = std::max(iv.max_abs, std::abs(delta));
      sum += std::abs(delta);
      ++iv.compared;
      d.delta.iunits.push_back(delta);
      d.delta.valid.push_back(1);
    }
    iv.mean_abs = iv.compared > 0 ? sum / iv.compared : 0.0;
    if (iv.one_side > 0 || iv.bounds_differ) d.identical = false;
    d.max_abs = std::max(d.max_abs, iv.max_abs);
    d.intervals.push_back(iv);
  }
  for (std::size_t rb = 0; rb < b.rows(); ++rb) {
    if (!seen_b.count(b.interval[rb])) {
      d.only_b.push_back(b.interval[rb]);
      d.identical = false;
    }
  }
  return true;
}

std::string png_path(const std::string& png, const std::string& strip, std::size_t count) {
  if (count <= 1) return png;
  const fsys::path p(png);
  return (p.parent_path() / (p.stem().string() + "_" + strip + (p.has_extension() ? p.extension().string() : ".png")))
      .string();
}

int run_diff(const DiffOptions& o) {
  std::map<std::string, std::string> sa, sb;
  std::string error;
  if (!collect(o.a, sa, error) || !collect(o.b, sb, error)) {
    std::fprintf(stderr, "flatsight diff: %s\n", error.c_str());
    return 2;
  }
  // Two files are compared whatever their strips are named.
  if (sa.size() == 1 && sb.size() == 1 && fsys::is_regular_file(o.a) && fsys::is_regular_file(o.b)) {
    const std::string name = sa.begin()->first;
    const std::string file = sb.begin()->second;
    sb.clear();
    sb[name] = file;
  }
  std::vector<StripDiff> diffs;
  std::vector<std::string> only_a, only_b;
  for (const auto& [strip, file] : sa) {
    const auto other = sb.find(strip);
    if (other == sb.end()) {
      only_a.push_back(strip);
      continue;
    }
    StripDiff d;
    if (!diff_strip(strip, file, other->second, d, error)) {
      std::fprintf(stderr, "flatsight diff: %s\n", error.c_str());
      return 2;
    }
    diffs.push_back(std::move(d));
  }
  for (const auto& [strip, file] : sb) {
    if (!sa.count(strip)) only_b.push_back(strip);
  }
  bool identical = only_a.empty() && only_b.empty();
  double overall = 0.0;
  for (const auto& d : diffs) {
    identical = identical && d.identical;
    overall = std::max(overall, d.max_abs);
  }

  int failures = 0;
  std::vector<std::string> pngs;
  if (!o.png.empty()) {
    for (const auto& d : diffs) {
      if (d.delta.rows() == 0) continue;
      flatness::MapRenderParams render;
      // A symmetric scale around 0 however small the differences (identical runs: +-0.01 I).
      render.limit_iu = std::max(d.max_abs, 0.01);
      const std::string path = png_path(o.png, d.strip, diffs.size());
      std::string perr;
      if (!flatness::render_map_png(d.delta, render, path, &perr)) {
        std::fprintf(stderr, "flatsight diff: %s: %s\n", path.c_str(), perr.c_str());
        ++failures;
      } else {
        pngs.push_back(path);
      }
    }
  }

  if (o.json) {
    nlohmann::json strips = nlohmann::json::array();
    for (const auto& d : diffs) {
      nlohmann::json ivs = nlohmann::json::array();
      for (const auto& iv : d.intervals) {
        ivs.push_back({{"interval", iv.interval}, {"start_m", iv.start_m}, {"end_m", iv.end_m},
                       {"max_abs_iunits", iv.max_abs}, {"mean_abs_iunits", iv.mean_abs},
                       {"fibres_compared", iv.compared}, {"fibres_valid_in_one_side", iv.one_side},
                       {"bounds_differ", iv.bounds_differ}});
      }
      strips.push_back({{"strip", d.strip}, {"identical", d.identical}, {"max_abs_iunits", d.max_abs},
                        {"intervals", ivs}, {"intervals_only_in_a", d.only_a}, {"intervals_only_in_b", d.only_b}});
    }
    const nlohmann::json j = {{"a", o.a},
                              {"b", o.b},
                              {"identical", identical},
                              {"max_abs_iunits", overall},
                              {"strips", strips},
                              {"strips_only_in_a", only_a},
                              {"strips_only_in_b", only_b},
                              {"png", pngs}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    for (const auto& d : diffs) {
      std::printf("strip %s: %s, max |delta| %.6g I over %zu common intervals\n", d.strip.c_str(),
                  d.identical ? "identical" : "different", d.max_abs, d.intervals.size());
      for (const auto& iv : d.intervals) {
        std::printf("  interval %u (%.3f-%.3f m): max |delta| %.6g I, mean |delta| %.6g I, %d fibres compared",
                    iv.interval, iv.start_m, iv.end_m, iv.max_abs, iv.mean_abs, iv.compared);
        if (iv.one_side > 0) std::printf(", %d valid in one side only", iv.one_side);
        if (iv.bounds_differ) std::printf(", start/end differ");
        std::printf("\n");
      }
      for (const auto i : d.only_a) std::printf("  interval %u only in A\n", i);
      for (const auto i : d.only_b) std::printf("  interval %u only in B\n", i);
    }
    for (const auto& s : only_a) std::printf("strip %s only in A\n", s.c_str());
    for (const auto& s : only_b) std::printf("strip %s only in B\n", s.c_str());
    for (const auto& p : pngs) std::printf("difference map in %s\n", p.c_str());
    std::printf("%s: max |delta| %.6g I\n", identical ? "identical" : "different", overall);
  }
  if (failures > 0) return 2;
  return identical ? 0 : 1;
}

}  // namespace

void add_diff_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand(
      "diff",
      "Compare two runs' flatness profiles fibre by fibre: two output directories of flatsight replay\n"
      "(or of the integration service: <strip>/profiles.csv), or two profiles.csv. Per strip and interval\n"
      "the max and mean |delta| (I-units) over the fibres valid in both, fibres valid in one side only,\n"
      "intervals and strips only in one side, the overall max; --png draws the difference map (B - A).\n"
      "Exit 0 identical (bit for bit), 1 different, 2 bad input.");
  auto o = std::make_shared<DiffOptions>();
  verb->add_option("A", o->a, "the first run (directory or profiles.csv)")->required();
  verb->add_option("B", o->b, "the second run (directory or profiles.csv)")->required();
  verb->add_option("--png", o->png,
                   "write the difference map B - A (I-units, colour scale symmetric around 0); with several "
                   "strips, FILE_<strip>.png");
  verb->add_flag("--json", o->json, "print one JSON object");
  verb->callback([o, &exit_code] {
    try {
      exit_code = run_diff(*o);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "flatsight diff: %s\n", e.what());
      exit_code = 2;
    }
  });
}

}  // namespace flatsight::tools
