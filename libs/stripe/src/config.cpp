#include "flatsight/stripe/config.hpp"

#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include <yaml-cpp/yaml.h>

namespace flatsight::stripe {

namespace {

struct Bad {
  std::string what;
};

double as_double(const YAML::Node& n, const std::string& key) {
  try {
    if (!n.IsScalar()) throw Bad{key + ": expected a number"};
    return n.as<double>();
  } catch (const YAML::Exception&) {
    throw Bad{key + ": expected a number, got '" + n.Scalar() + "'"};
  }
}

int as_int(const YAML::Node& n, const std::string& key) {
  try {
    if (!n.IsScalar()) throw Bad{key + ": expected an integer"};
    return n.as<int>();
  } catch (const YAML::Exception&) {
    throw Bad{key + ": expected an integer, got '" + n.Scalar() + "'"};
  }
}

bool as_bool(const YAML::Node& n, const std::string& key) {
  try {
    if (!n.IsScalar()) throw Bad{key + ": expected true or false"};
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    throw Bad{key + ": expected true or false, got '" + n.Scalar() + "'"};
  }
}

void apply(const YAML::Node& root, const std::string& prefix, ExtractionParams& p) {
  using Setter = std::function<void(const YAML::Node&, const std::string&)>;
  auto dbl = [](double& f) -> Setter { return [&f](const YAML::Node& n, const std::string& k) { f = as_double(n, k); }; };
  auto integer = [](int& f) -> Setter { return [&f](const YAML::Node& n, const std::string& k) { f = as_int(n, k); }; };
  std::map<std::string, Setter> fields = {
      {"white_level", dbl(p.white_level)},
      {"peak_half_window_px", integer(p.peak_half_window_px)},
      {"refine_iterations", integer(p.refine_iterations)},
      {"background_outer_px", integer(p.background_outer_px)},
      {"min_contrast", dbl(p.min_contrast)},
      {"min_contrast_sigma", dbl(p.min_contrast_sigma)},
      {"side_contrast_fraction", dbl(p.side_contrast_fraction)},
      {"thin_line_sigma_px", dbl(p.thin_line_sigma_px)},
      {"wide_peak_ratio", dbl(p.wide_peak_ratio)},
      {"roll_search_half_px", integer(p.roll_search_half_px)},
      {"roll_search_growth", dbl(p.roll_search_growth)},
      {"roll_search_max_half_px", integer(p.roll_search_max_half_px)},
      {"roll_tolerance_px", dbl(p.roll_tolerance_px)},
      {"roll_max_gap_columns", integer(p.roll_max_gap_columns)},
      {"strip_max_height_px", integer(p.strip_max_height_px)},
      {"strip_below_px", integer(p.strip_below_px)},
      {"strip_limit_margin_px", integer(p.strip_limit_margin_px)},
      {"link_epsilon_px", dbl(p.link_epsilon_px)},
      {"link_knot_spacing", integer(p.link_knot_spacing)},
      {"min_spline_points", integer(p.min_spline_points)},
      {"remove_islands", [&p](const YAML::Node& n, const std::string& k) { p.remove_islands = as_bool(n, k); }},
      {"max_gap_columns", integer(p.max_gap_columns)},
      {"max_gap_mismatch_px", dbl(p.max_gap_mismatch_px)},
      {"gap_mismatch_per_column_px", dbl(p.gap_mismatch_per_column_px)},
      {"smooth_half_columns", integer(p.smooth_half_columns)},
      {"roll_path",
       [&p](const YAML::Node& n, const std::string& k) {
         if (n.IsNull()) {
           p.roll_path.reset();
           return;
         }
         if (!n.IsMap()) throw Bad{k + ": expected a mapping {a: .., b: .., c: ..}"};
         RollPath rp;
         for (const auto& kv : n) {
           const std::string sub = kv.first.Scalar();
           if (sub == "a") rp.a = as_double(kv.second, k + ".a");
           else if (sub == "b") rp.b = as_double(kv.second, k + ".b");
           else if (sub == "c") rp.c = as_double(kv.second, k + ".c");
           else throw Bad{k + "." + sub + ": unknown key (expected a, b, c)"};
         }
         if (!n["a"] || !n["b"] || !n["c"]) throw Bad{k + ": expected all of a, b, c"};
         p.roll_path = rp;
       }},
      {"laser_focus_px",
       [&p](const YAML::Node& n, const std::string& k) {
         if (n.IsNull()) {
           p.laser_focus_px.reset();
           return;
         }
         if (n.IsSequence() && n.size() == 2) {
           p.laser_focus_px = ImagePoint{as_double(n[0], k + "[0]"), as_double(n[1], k + "[1]")};
         } else if (n.IsMap() && n["x"] && n["y"] && n.size() == 2) {
           p.laser_focus_px = ImagePoint{as_double(n["x"], k + ".x"), as_double(n["y"], k + ".y")};
         } else {
           throw Bad{k + ": expected [x, y] in image pixels"};
         }
       }},
  };
  if (!root.IsMap()) throw Bad{(prefix.empty() ? std::string("top level") : prefix) + ": expected a mapping of extraction parameters"};
  for (const auto& kv : root) {
    const std::string key = kv.first.Scalar();
    const std::string full = prefix.empty() ? key : prefix + "." + key;
    const auto it = fields.find(key);
    if (it == fields.end()) throw Bad{full + ": unknown key"};
    it->second(kv.second, full);
  }
}

}  // namespace

bool parse_extraction_params(const std::string& yaml_text, const std::string& origin,
                             ExtractionParams& params, std::string* error) {
  try {
    const YAML::Node doc = YAML::Load(yaml_text);
    ExtractionParams p = params;
    if (doc.IsNull()) {
      // An empty file keeps the defaults.
    } else if (doc.IsMap() && doc["extraction"]) {
      apply(doc["extraction"], "extraction", p);
    } else {
      apply(doc, "", p);
    }
    std::string why;
    if (!p.validate(&why)) {
      if (error) *error = origin + ": " + (doc.IsMap() && doc["extraction"] ? "extraction." : "") + why;
      return false;
    }
    params = p;
    return true;
  } catch (const Bad& b) {
    if (error) *error = origin + ": " + b.what;
  } catch (const YAML::Exception& e) {
    if (error) *error = origin + ": not valid YAML: " + e.what();
  } catch (const std::exception& e) {
    if (error) *error = origin + ": " + e.what();
  }
  return false;
}

bool load_extraction_params(const std::string& path, ExtractionParams& params, std::string* error) {
  std::ifstream in(path);
  if (!in) {
    if (error) *error = path + ": cannot open the file";
    return false;
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_extraction_params(ss.str(), path, params, error);
}

std::string roll_path_to_yaml(const RollPath& rp) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "roll_path: {a: %.17g, b: %.17g, c: %.17g}\n", rp.a, rp.b, rp.c);
  return buf;
}

}  // namespace flatsight::stripe
