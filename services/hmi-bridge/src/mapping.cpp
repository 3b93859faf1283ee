#include "mapping.hpp"

#include <algorithm>
#include <cmath>

namespace flatsight::bridge {

ProfileValues from_idl(const idl::FlatnessProfile& in, bool* usable, double* duration_s) {
  ProfileValues p;
  p.strip_id = in.strip_id().to_string();
  p.interval = in.interval();
  p.start_m = in.start_m();
  p.end_m = in.end_m();
  const double seconds = static_cast<double>(in.end_stamp_ns() - in.start_stamp_ns()) * 1e-9;
  p.speed_mps = seconds > 0.0 ? (in.end_m() - in.start_m()) / seconds : 0.0;
  p.zone_iunits.assign(in.zone_iunits().begin(), in.zone_iunits().end());
  p.max_iunits = in.max_iunits();
  const auto& steepness = in.steepness_pct();
  const auto& valid = in.fibre_valid();
  for (std::size_t i = 0; i < steepness.size() && i < valid.size(); ++i) {
    if (valid[i] != 0 && std::isfinite(steepness[i])) p.max_steepness_pct = std::max(p.max_steepness_pct, steepness[i]);
  }
  p.defect_class = static_cast<std::uint16_t>(in.defect());
  p.shape_coefficients.assign(in.shape_coefficients().begin(), in.shape_coefficients().end());
  p.quality = in.quality();
  p.quality_flags = static_cast<std::uint16_t>(in.quality_flags() & 0xFFFFu);
  *usable = (in.quality_flags() & idl::QUALITY_INTERVAL_INVALID) == 0;
  *duration_s = seconds > 0.0 ? seconds : 0.0;
  return p;
}

}  // namespace flatsight::bridge
