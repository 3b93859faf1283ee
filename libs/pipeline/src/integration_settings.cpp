#include "flatsight/pipeline/integration_settings.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "flatsight/common/config.hpp"
#include "flatsight/flatness/map.hpp"
#include "flatsight/geometry/calibration_file.hpp"

namespace flatsight::pipeline {

bool load_integration_settings(const std::string& path, IntegrationSettings& s, std::vector<std::string>* errors) {
  auto config = path.empty() ? common::Config::empty("(defaults)") : common::Config::load_file(path);
  if (!config.error()) {
    auto& p = s.params;
    const int fibres = static_cast<int>(config.integer("fibres", p.layout.fibre_count, 1, 1024));
    p.layout.fibre_count = fibres;
    p.integration.fibre_count = fibres;
    p.layout.edge_margin_mm = config.number("edge_margin_mm", p.layout.edge_margin_mm, 0, 500);
    p.integration.interval_m = config.number("interval_m", p.integration.interval_m, 0.05, 1000);
    p.integration.overlap = config.number("overlap", p.integration.overlap, 0, 0.95);
    const std::string reference = config.choice("reference", "mean", {"shortest", "centre", "mean"});
    flatness::parse_reference(reference, &p.integration.reference);
    p.integration.max_gap_m = config.number("max_gap_m", p.integration.max_gap_m, 0.001, 100);
    p.head_frames = static_cast<int>(config.integer("head_frames", p.head_frames, 1, 1000));
    p.head_width_tolerance_mm = config.number("head_width_tolerance_mm", p.head_width_tolerance_mm, 0.1, 500);
    p.tail_frames = static_cast<int>(config.integer("tail_frames", p.tail_frames, 1, 1000));
    p.strip_id_prefix = config.string("strip_id_prefix", p.strip_id_prefix);
    p.despike_mm = config.number("despike_mm", p.despike_mm, 0, 1000);
    p.integration.shape.zone_count =
        static_cast<int>(config.integer("zones", p.integration.shape.zone_count, 1, 64));
    s.calibration = config.string("calibration", s.calibration);
    s.out_dir = config.string("out_dir", s.out_dir);
    s.map_width_mm = config.number("map_width_mm", s.map_width_mm, 0, 5000);
    config.reject_unknown_keys();
    std::string error;
    if (config.errors().empty() && !p.validate(&error)) config.fail("(integration)", "valid parameters", error);
  }
  if (errors != nullptr) *errors = config.errors();
  return config.errors().empty();
}

// The material under the laser line lies z tan(a) behind the line's foot: eq. (9) needs the angle
// a of the laser plane, from the same calibration file as the extraction's.
bool apply_laser_plane(IntegrationSettings& s, std::string* message) {
  if (s.calibration.empty()) {
    s.params.integration.laser_tan = 0.0;
    if (message != nullptr) {
      *message = "WARNING: no calibration given: the laser plane is taken as vertical (no correction of the "
                 "material position)";
    }
    return true;
  }
  try {
    const auto file = geometry::read_calibration(s.calibration);
    if (!file.has_laser_plane) {
      if (message != nullptr) *message = s.calibration + ": has no laser plane (an intrinsic-only calibration)";
      return false;
    }
    s.params.integration.laser_tan = file.model.laser_plane().tan_angle();
    if (message != nullptr) {
      char line[64];
      std::snprintf(line, sizeof line, "%.3f", file.model.laser_plane().angle_deg);
      *message = std::string("laser plane at ") + line + " degrees from the vertical (" + s.calibration + ")";
    }
    return true;
  } catch (const std::exception& e) {
    if (message != nullptr) *message = e.what();
    return false;
  }
}

std::string describe_profile(const flatness::FlatnessProfile& p) {
  char line[512];
  std::snprintf(line, sizeof line, "profile strip=%s interval=%u %.1f-%.1f m defect=%s max=%.1f I quality=%s",
                p.strip_id.c_str(), p.interval, p.start_m, p.end_m, flatness::to_string(p.defect), p.max_iunits,
                p.quality.usable ? "ok" : "unusable");
  std::string out = line;
  if (p.quality.flags != 0) out += " flags=" + std::to_string(p.quality.flags);
  return out;
}

std::string describe_tail(const StripEventData& e) {
  char line[512];
  std::snprintf(line, sizeof line, "strip %s tail out: %.1f m, %u intervals, mean |I| %.2f, max %.1f I",
                e.strip_id.c_str(), e.length_m, e.intervals, e.mean_abs_iunits, e.max_iunits);
  std::string out = line;
  if (e.head_missed) out += " (joined under way: its head was not measured, lengths from where it joined)";
  return out;
}

std::uint64_t highest_strip_number(const std::string& dir, const std::string& prefix) {
  std::uint64_t highest = 0;
  std::error_code ec;
  if (dir.empty() || !std::filesystem::is_directory(dir, ec)) return 0;
  const std::string head = prefix + "-";
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= head.size() || name.compare(0, head.size(), head) != 0) continue;
    const std::string digits = name.substr(head.size());
    if (digits.size() > 18 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    highest = std::max<std::uint64_t>(highest, std::stoull(digits));
  }
  return highest;
}

bool StripFiles::profile(const flatness::FlatnessProfile& p, std::string* error) {
  if (dir_.empty()) return true;
  if (p.strip_id != strip_ || !csv_.is_open()) {
    strip_ = p.strip_id;
    const auto d = std::filesystem::path(dir_) / strip_;
    std::error_code ec;
    std::filesystem::create_directories(d, ec);
    csv_.close();
    csv_.clear();
    const bool append = (p.quality.flags & flatness::quality_flags::kHeadMissed) != 0 &&
                        std::filesystem::exists(d / "profiles.csv", ec);
    csv_.open(d / "profiles.csv", append ? std::ios::app : std::ios::trunc);
    if (!csv_) {
      if (error != nullptr) *error = (d / "profiles.csv").string() + ": cannot be written";
      return false;
    }
    if (!append) flatness::write_profiles_csv_header(csv_);
  }
  flatness::write_profiles_csv_rows(csv_, p);
  csv_.flush();
  if (!csv_) {
    if (error != nullptr) *error = (std::filesystem::path(dir_) / strip_ / "profiles.csv").string() + ": write failed";
    return false;
  }
  return true;
}

bool StripFiles::tail(const StripEventData& e, double width_mm, std::string* path, std::string* error) {
  if (dir_.empty() || e.map.rows() == 0) return true;
  const auto d = std::filesystem::path(dir_) / e.strip_id;
  std::error_code ec;
  std::filesystem::create_directories(d, ec);
  flatness::MapRenderParams render;
  render.width_mm = width_mm > 0 ? width_mm : (e.width_mm > 0 ? e.width_mm : 1500.0);
  const std::string png = (d / "map.png").string();
  if (path != nullptr) *path = png;
  return flatness::render_map_png(e.map, render, png, error);
}

}  // namespace flatsight::pipeline
