#include "flatsight/sim/scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <utility>

namespace flatsight::sim {

namespace {

// Shortest text that reads back to the same double, so that a scenario written back and read
// again is bit-identical (and renders bit-identical frames).
std::string format_double(double v) {
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof(buf), v);
  std::string s(buf, res.ptr);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string format_plain(double v) {
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

std::string format_range(double lo, double hi, bool lo_open) {
  return std::string(lo_open ? "(" : "[") + format_plain(lo) + ", " + format_plain(hi) + "]";
}

std::string describe(const YAML::Node& node) {
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list";
  if (node.IsMap()) return "a mapping";
  return "nothing";
}

template <class E>
using Table = std::vector<std::pair<const char*, E>>;

const Table<DefectType>& defect_table() {
  static const Table<DefectType> t = {{"flat", DefectType::kFlat},
                                      {"tilt", DefectType::kTilt},
                                      {"wavy_edge", DefectType::kWavyEdge},
                                      {"centre_buckle", DefectType::kCentreBuckle},
                                      {"quarter_buckle", DefectType::kQuarterBuckle},
                                      {"herringbone", DefectType::kHerringbone}};
  return t;
}
const Table<Side>& side_table() {
  static const Table<Side> t = {{"left", Side::kLeft}, {"right", Side::kRight}, {"both", Side::kBoth}};
  return t;
}
const Table<int>& bit_depth_table() {
  static const Table<int> t = {{"8", 8}, {"12", 12}, {"16", 16}};
  return t;
}

// ---------------------------------------------------------------------------------------------
// Reader: one section of the YAML tree; remembers the keys asked for to reject unknown ones.
class Reader {
 public:
  Reader(std::string file, std::vector<std::string>* errors, YAML::Node node, std::string prefix)
      : file_(std::move(file)), errors_(errors), node_(std::move(node)), prefix_(std::move(prefix)) {}

  void fail(const std::string& key, const std::string& expected, const std::string& got) {
    errors_->push_back(file_ + ": key '" + full(key) + "': expected " + expected + ", got " + got);
  }

  void number(const char* key, double& value, double lo, double hi, bool lo_open = false) {
    auto n = get(key);
    if (!n) return;
    double v = 0.0;
    const std::string expected = "a number in " + format_range(lo, hi, lo_open);
    if (!n->IsScalar() || !YAML::convert<double>::decode(*n, v) || !std::isfinite(v) ||
        v < lo || v > hi || (lo_open && v == lo)) {
      fail(key, expected, describe(*n));
      return;
    }
    value = v;
  }
  void integer(const char* key, int& value, int lo, int hi) {
    auto n = get(key);
    if (!n) return;
    long long v = 0;
    const std::string expected =
        "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
    if (!n->IsScalar() || !YAML::convert<long long>::decode(*n, v) || v < lo || v > hi) {
      fail(key, expected, describe(*n));
      return;
    }
    value = static_cast<int>(v);
  }
  void unsigned64(const char* key, std::uint64_t& value) {
    auto n = get(key);
    if (!n) return;
    unsigned long long v = 0;
    if (!n->IsScalar() || !YAML::convert<unsigned long long>::decode(*n, v)) {
      fail(key, "a non-negative integer", describe(*n));
      return;
    }
    value = v;
  }
  void boolean(const char* key, bool& value) {
    auto n = get(key);
    if (!n) return;
    bool v = false;
    if (!n->IsScalar() || !YAML::convert<bool>::decode(*n, v)) {
      fail(key, "true or false", describe(*n));
      return;
    }
    value = v;
  }
  void text(const char* key, std::string& value) {
    auto n = get(key);
    if (!n) return;
    if (!n->IsScalar()) {
      fail(key, "a string", describe(*n));
      return;
    }
    value = n->Scalar();
  }
  template <class E>
  void choice(const char* key, E& value, const Table<E>& table) {
    auto n = get(key);
    if (!n) return;
    std::string words;
    for (const auto& [name, e] : table) words += (words.empty() ? "" : ", ") + std::string(name);
    if (n->IsScalar()) {
      for (const auto& [name, e] : table) {
        if (n->Scalar() == name) {
          value = e;
          return;
        }
      }
    }
    fail(key, "one of " + words, describe(*n));
  }

  /// A sub-section; `visit` reads it, then its unknown keys are reported.
  template <class F>
  void section(const char* key, F&& visit) {
    auto n = get(key);
    YAML::Node child(YAML::NodeType::Map);
    if (n) {
      if (!n->IsMap()) {
        fail(key, "a mapping of keys", describe(*n));
        return;
      }
      child = *n;
    }
    Reader sub(file_, errors_, child, full(key));
    visit(sub);
    sub.reject_unknown();
  }

  /// A list of mappings; `visit(reader, index)` reads each.
  template <class F>
  void list(const char* key, std::size_t& count, F&& visit) {
    auto n = get(key);
    count = 0;
    if (!n) return;
    if (!n->IsSequence()) {
      fail(key, "a list of mappings", describe(*n));
      return;
    }
    count = n->size();
    for (std::size_t i = 0; i < n->size(); ++i) {
      const std::string item_key = full(key) + "[" + std::to_string(i) + "]";
      if (!(*n)[i].IsMap()) {
        errors_->push_back(file_ + ": key '" + item_key + "': expected a mapping of keys, got " +
                           describe((*n)[i]));
        continue;
      }
      Reader sub(file_, errors_, (*n)[i], item_key);
      visit(sub, i);
      sub.reject_unknown();
    }
  }

  void reject_unknown() {
    for (const auto& entry : node_) {
      const std::string key = entry.first.as<std::string>("?");
      if (known_.count(key) != 0) continue;
      std::string words;
      for (const auto& k : order_) words += (words.empty() ? "" : ", ") + k;
      errors_->push_back(file_ + ": key '" + full(key) + "': not a known key; expected one of " +
                         words);
    }
  }

 private:
  std::string full(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  std::optional<YAML::Node> get(const char* key) {
    if (known_.insert(key).second) order_.push_back(key);
    YAML::Node child = node_[key];
    if (!child.IsDefined() || child.IsNull()) return std::nullopt;
    return child;
  }

  std::string file_;
  std::vector<std::string>* errors_;
  YAML::Node node_;
  std::string prefix_;
  std::set<std::string> known_;
  std::vector<std::string> order_;
};

// ---------------------------------------------------------------------------------------------
// Writer: the same visit, emitting every key.
class Writer {
 public:
  explicit Writer(YAML::Emitter* out) : out_(out) {}
  void number(const char* key, double& value, double, double, bool = false) {
    *out_ << YAML::Key << key << YAML::Value << format_double(value);
  }
  void integer(const char* key, int& value, int, int) {
    *out_ << YAML::Key << key << YAML::Value << value;
  }
  void unsigned64(const char* key, std::uint64_t& value) {
    *out_ << YAML::Key << key << YAML::Value << static_cast<unsigned long long>(value);
  }
  void boolean(const char* key, bool& value) {
    *out_ << YAML::Key << key << YAML::Value << (value ? "true" : "false");
  }
  void text(const char* key, std::string& value) {
    *out_ << YAML::Key << key << YAML::Value << YAML::DoubleQuoted << value;
  }
  template <class E>
  void choice(const char* key, E& value, const Table<E>& table) {
    for (const auto& [name, e] : table) {
      if (e == value) *out_ << YAML::Key << key << YAML::Value << name;
    }
  }
  template <class F>
  void section(const char* key, F&& visit) {
    *out_ << YAML::Key << key << YAML::Value << YAML::BeginMap;
    visit(*this);
    *out_ << YAML::EndMap;
  }
  template <class F>
  void list(const char* key, std::size_t& count, F&& visit) {
    *out_ << YAML::Key << key << YAML::Value << YAML::BeginSeq;
    for (std::size_t i = 0; i < count; ++i) {
      *out_ << YAML::BeginMap;
      visit(*this, i);
      *out_ << YAML::EndMap;
    }
    *out_ << YAML::EndSeq;
  }

 private:
  YAML::Emitter* out_;
};

constexpr double kBig = 1e9;
constexpr double kMaxSpeedMps = 200.0 / 60.0 + 1e-4;  // 200 m/min

// The one list of keys, their types and ranges: read and write go through it.
template <class V>
void visit_scenario(V& v, Scenario& s) {
  v.text("name", s.name);
  v.text("description", s.description);
  v.unsigned64("seed", s.seed);
  v.section("installation", [&](auto& w) {
    auto& p = s.installation;
    w.integer("image_width_px", p.image_width_px, 64, 8192);
    w.integer("image_height_px", p.image_height_px, 64, 8192);
    w.number("camera_height_mm", p.camera_height_mm, 200.0, 20000.0);
    w.number("camera_x_mm", p.camera_x_mm, -2000.0, 2000.0);
    w.number("camera_y_mm", p.camera_y_mm, -2000.0, 2000.0);
    w.number("roll_path_width_mm", p.roll_path_width_mm, 100.0, 5000.0);
    w.number("margin_mm", p.margin_mm, 0.0, 2000.0);
    w.number("pixel_aspect", p.pixel_aspect, 0.5, 2.0);
    w.number("principal_offset_col_px", p.principal_offset_col_px, -500.0, 500.0);
    w.number("principal_offset_row_px", p.principal_offset_row_px, -500.0, 500.0);
    w.number("k1", p.distortion.k1, -1.0, 1.0);
    w.number("k2", p.distortion.k2, -1.0, 1.0);
    w.number("k3", p.distortion.k3, -1.0, 1.0);
    w.number("p1", p.distortion.p1, -0.1, 0.1);
    w.number("p2", p.distortion.p2, -0.1, 0.1);
    w.number("tilt_about_x_deg", p.tilt_about_x_deg, -20.0, 20.0);
    w.number("tilt_about_y_deg", p.tilt_about_y_deg, -20.0, 20.0);
    w.number("rotation_about_z_deg", p.rotation_about_z_deg, -180.0, 180.0);
    w.number("laser_angle_deg", p.laser_plane.angle_deg, 1.0, 80.0);
    w.number("laser_y0_mm", p.laser_plane.y0_mm, -1000.0, 1000.0);
  });
  v.section("camera", [&](auto& w) {
    auto& c = s.camera;
    w.choice("bit_depth", c.bit_depth, bit_depth_table());
    w.number("exposure_us", c.exposure_us, 1.0, 100000.0);
    w.number("black_level", c.black_level, 0.0, 0.5);
    w.number("frame_rate_hz", c.frame_rate_hz, 0.1, 10000.0, true);
    w.number("frames_per_m", c.frames_per_m, 0.0, 10000.0);
    w.number("min_fps", c.min_fps, 0.1, 10000.0);
    w.number("max_fps", c.max_fps, 0.1, 10000.0);
    w.integer("frames", c.frames, 1, 10000000);
  });
  v.section("laser", [&](auto& w) {
    auto& l = s.laser;
    w.number("stripe_sigma_px", l.stripe_sigma_px, 0.3, 20.0);
    w.number("peak", l.peak, 0.0, 10.0);
    w.number("strip_reflectance", l.strip_reflectance, 0.0, 2.0);
    w.number("roll_path_reflectance", l.roll_path_reflectance, 0.0, 2.0);
    w.number("reflectance_variation", l.reflectance_variation, 0.0, 1.0);
    w.number("reflectance_length_mm", l.reflectance_length_mm, 1.0, 10000.0);
  });
  v.section("strip", [&](auto& w) {
    auto& t = s.strip;
    w.number("width_mm", t.width_mm, 0.0, 1800.0, true);
    w.number("thickness_mm", t.thickness_mm, 0.0, 100.0);
    w.number("length_m", t.length_m, 0.0, 100000.0, true);
    w.number("head_gap_m", t.head_gap_m, -100000.0, 100000.0);
    w.integer("fibres", t.fibres, 2, 2000);
    w.number("lateral_offset_mm", t.lateral_offset_mm, -1000.0, 1000.0);
    w.number("lateral_drift_mm", t.lateral_drift_mm, 0.0, 500.0);
    w.number("lateral_drift_period_s", t.lateral_drift_period_s, 0.01, kBig);
    w.number("flutter_mm", t.flutter_mm, 0.0, 200.0);
    w.number("flutter_hz", t.flutter_hz, 0.0, 100.0);
    w.number("cross_tilt_mm", t.cross_tilt_mm, -200.0, 200.0);
    w.number("roughness_mm", t.roughness_mm, 0.0, 5.0);
    w.number("roughness_length_mm", t.roughness_length_mm, 1.0, 1000.0);
  });
  v.section("speed", [&](auto& w) {
    auto& p = s.speed;
    w.number("initial_mps", p.initial_mps, 0.0, kMaxSpeedMps);
    w.number("max_mps", p.max_mps, 0.0, kMaxSpeedMps);
    w.number("accel_mps2", p.accel_mps2, 0.0, 100.0, true);
    w.number("hold_s", p.hold_s, 0.0, kBig);
    w.number("decel_mps2", p.decel_mps2, 0.0, 100.0, true);
    w.number("final_mps", p.final_mps, 0.0, kMaxSpeedMps);
    w.number("ripple", p.ripple, 0.0, 0.2);
    w.number("ripple_hz", p.ripple_hz, 0.0, 1000.0);
  });
  v.section("velocimeter", [&](auto& w) {
    auto& m = s.velocimeter;
    w.number("rate_hz", m.rate_hz, 0.1, 100000.0);
    w.number("noise_mps", m.noise_mps, 0.0, 1.0);
    w.number("noise_rel", m.noise_rel, 0.0, 0.2);
    w.number("dropout_probability", m.dropout_probability, 0.0, 1.0);
    w.number("dropout_s", m.dropout_s, 0.001, 1000.0);
  });
  std::size_t count = s.defects.size();
  v.list("defects", count, [&](auto& w, std::size_t i) {
    if (s.defects.size() <= i) s.defects.resize(i + 1);
    auto& d = s.defects[i];
    w.choice("type", d.type, defect_table());
    w.number("iunits", d.iunits, 0.0, 1000.0);
    w.number("wavelength_mm", d.wavelength_mm, 100.0, 20000.0);
    w.number("phase_deg", d.phase_deg, -36000.0, 36000.0);
    w.number("extent", d.extent, 0.0, 1.0, true);
    w.choice("side", d.side, side_table());
    w.number("phase_gradient_deg", d.phase_gradient_deg, -36000.0, 36000.0);
    w.number("chevron_angle_deg", d.chevron_angle_deg, 0.0, 80.0);
  });
  if (s.defects.size() > count) s.defects.resize(count);
  v.section("integration", [&](auto& w) {
    auto& g = s.integration;
    w.number("length_m", g.length_m, 0.01, 10000.0);
    w.number("step_m", g.step_m, 0.01, 10000.0);
    w.number("sample_mm", g.sample_mm, 0.05, 50.0);
  });
  v.section("adverse", [&](auto& w) {
    auto& a = s.adverse;
    w.section("ambient", [&](auto& x) {
      x.boolean("enabled", a.ambient.enabled);
      x.number("level", a.ambient.level, 0.0, 1.0);
      x.number("edge_ratio", a.ambient.edge_ratio, 0.0, 1.0);
      x.number("variation", a.ambient.variation, 0.0, 1.0);
      x.number("period_s", a.ambient.period_s, 0.01, kBig);
    });
    w.section("noise", [&](auto& x) {
      x.boolean("enabled", a.noise.enabled);
      x.number("read", a.noise.read, 0.0, 0.2);
      x.number("shot", a.noise.shot, 0.0, 0.05);
    });
    w.section("saturation", [&](auto& x) {
      x.boolean("enabled", a.saturation.enabled);
      x.number("gain", a.saturation.gain, 1.0, 100.0);
    });
    w.section("specular", [&](auto& x) {
      x.boolean("enabled", a.specular.enabled);
      x.integer("count", a.specular.count, 0, 16);
      x.number("intensity", a.specular.intensity, 0.0, 2.0);
      x.number("offset_px", a.specular.offset_px, 1.0, 1000.0);
      x.number("span", a.specular.span, 0.01, 1.0);
    });
    w.section("spots", [&](auto& x) {
      x.boolean("enabled", a.spots.enabled);
      x.number("spots_per_frame", a.spots.spots_per_frame, 0.0, 10000.0);
      x.number("spot_radius_px", a.spots.spot_radius_px, 0.3, 50.0);
      x.number("streaks_per_frame", a.spots.streaks_per_frame, 0.0, 1000.0);
      x.number("streak_length_px", a.spots.streak_length_px, 1.0, 2000.0);
      x.number("intensity", a.spots.intensity, 0.0, 4.0);
    });
    w.section("haze", [&](auto& x) {
      x.boolean("enabled", a.haze.enabled);
      x.number("attenuation", a.haze.attenuation, 0.0, 1.0);
      x.number("glow", a.haze.glow, 0.0, 1.0);
      x.number("glow_sigma_px", a.haze.glow_sigma_px, 1.0, 100.0);
      x.number("cloud_size_mm", a.haze.cloud_size_mm, 10.0, 10000.0);
      x.number("drift_mps", a.haze.drift_mps, -100.0, 100.0);
    });
    w.section("laser_degradation", [&](auto& x) {
      x.boolean("enabled", a.laser_degradation.enabled);
      x.integer("gaps", a.laser_degradation.gaps, 0, 100);
      x.number("gap_width_mm", a.laser_degradation.gap_width_mm, 0.1, 2000.0);
      x.integer("weak", a.laser_degradation.weak, 0, 100);
      x.number("weak_width_mm", a.laser_degradation.weak_width_mm, 0.1, 2000.0);
      x.number("weak_factor", a.laser_degradation.weak_factor, 0.0, 1.0);
    });
    w.section("motion_blur", [&](auto& x) {
      x.boolean("enabled", a.motion_blur.enabled);
      x.number("exposure_us", a.motion_blur.exposure_us, 1.0, 100000.0);
      x.integer("samples", a.motion_blur.samples, 2, 64);
    });
    w.section("stray", [&](auto& x) {
      auto& y = a.stray;
      x.boolean("enabled", y.enabled);
      x.number("lines_per_frame", y.lines_per_frame, 0.0, 1000.0);
      x.number("line_length_px", y.line_length_px, 1.0, 5000.0);
      x.number("line_offset_min_px", y.line_offset_min_px, 0.0, 1000.0);
      x.number("line_offset_max_px", y.line_offset_max_px, 0.0, 1000.0);
      x.number("line_sigma_px", y.line_sigma_px, 0.2, 20.0);
      x.number("line_above_fraction", y.line_above_fraction, 0.0, 1.0);
      x.number("line_brightness", y.line_brightness, 0.0, 4.0);
      x.number("line_slant_deg", y.line_slant_deg, 0.0, 45.0);
      x.number("line_dash_fraction", y.line_dash_fraction, 0.0, 1.0);
      x.number("specular_per_frame", y.specular_per_frame, 0.0, 100.0);
      x.number("specular_offset_min_px", y.specular_offset_min_px, 0.0, 1000.0);
      x.number("specular_offset_max_px", y.specular_offset_max_px, 0.0, 1000.0);
      x.number("specular_brightness", y.specular_brightness, 0.0, 4.0);
      x.number("specular_span", y.specular_span, 0.01, 1.0);
      x.number("blobs_per_frame", y.blobs_per_frame, 0.0, 1000.0);
      x.number("blob_radius_px", y.blob_radius_px, 0.3, 100.0);
      x.number("blob_reach_px", y.blob_reach_px, 0.0, 1000.0);
      x.number("blob_brightness", y.blob_brightness, 0.0, 4.0);
    });
  });
}

}  // namespace

const char* to_string(DefectType type) {
  for (const auto& [name, e] : defect_table()) {
    if (e == type) return name;
  }
  return "?";
}

const char* to_string(Side side) {
  for (const auto& [name, e] : side_table()) {
    if (e == side) return name;
  }
  return "?";
}

std::optional<std::string> Scenario::validate() const {
  auto expect = [](const std::string& key, const std::string& expected, double got) {
    return "key '" + key + "': expected " + expected + ", got '" + format_double(got) + "'";
  };
  std::string why;
  if (!installation.validate(&why)) return "key 'installation': " + why;
  const double roll_half = installation.roll_path_width_mm / 2.0;
  const double need = std::abs(strip.lateral_offset_mm) + strip.lateral_drift_mm + strip.width_mm / 2.0;
  if (need > roll_half) {
    return expect("strip.width_mm", "a strip (with offset and drift) inside the roll path of " +
                                        format_double(installation.roll_path_width_mm) + " mm",
                  strip.width_mm);
  }
  if (camera.min_fps > camera.max_fps) {
    return expect("camera.min_fps", "at most camera.max_fps = " + format_double(camera.max_fps),
                  camera.min_fps);
  }
  if (speed.initial_mps > speed.max_mps) {
    return expect("speed.initial_mps", "at most speed.max_mps = " + format_double(speed.max_mps),
                  speed.initial_mps);
  }
  if (speed.final_mps > speed.max_mps) {
    return expect("speed.final_mps", "at most speed.max_mps = " + format_double(speed.max_mps),
                  speed.final_mps);
  }
  if (adverse.stray.line_offset_min_px > adverse.stray.line_offset_max_px) {
    return expect("adverse.stray.line_offset_min_px",
                  "at most adverse.stray.line_offset_max_px = " + format_double(adverse.stray.line_offset_max_px),
                  adverse.stray.line_offset_min_px);
  }
  if (adverse.stray.specular_offset_min_px > adverse.stray.specular_offset_max_px) {
    return expect("adverse.stray.specular_offset_min_px",
                  "at most adverse.stray.specular_offset_max_px = " +
                      format_double(adverse.stray.specular_offset_max_px),
                  adverse.stray.specular_offset_min_px);
  }
  if (integration.step_m > integration.length_m) {
    return expect("integration.step_m",
                  "at most integration.length_m = " + format_double(integration.length_m),
                  integration.step_m);
  }
  if (integration.length_m > strip.length_m) {
    return expect("integration.length_m", "at most strip.length_m = " + format_double(strip.length_m),
                  integration.length_m);
  }
  return std::nullopt;
}

ScenarioLoad load_scenario_string(const std::string& text, const std::string& name) {
  ScenarioLoad load;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    load.errors.push_back(name + ": line " + std::to_string(e.mark.line + 1) + ", column " +
                          std::to_string(e.mark.column + 1) + ": not valid YAML (" + e.msg + ")");
    return load;
  }
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) {
    load.errors.push_back(name + ": expected a mapping of keys at the top level, got " +
                          describe(root));
    return load;
  }
  try {
    Reader reader(name, &load.errors, root, "");
    visit_scenario(reader, load.scenario);
    reader.reject_unknown();
  } catch (const YAML::Exception& e) {
    load.errors.push_back(name + ": " + e.msg);
  }
  if (load.errors.empty()) {
    if (auto why = load.scenario.validate()) load.errors.push_back(name + ": " + *why);
  }
  return load;
}

ScenarioLoad load_scenario_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    ScenarioLoad load;
    load.errors.push_back(path + ": cannot open the scenario file");
    return load;
  }
  std::stringstream text;
  text << in.rdbuf();
  return load_scenario_string(text.str(), path);
}

std::string scenario_to_yaml(const Scenario& scenario) {
  Scenario copy = scenario;
  YAML::Emitter out;
  out << YAML::BeginMap;
  Writer writer(&out);
  visit_scenario(writer, copy);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace flatsight::sim
