#include "mapping.hpp"

#include <cmath>

namespace flatsight::integration {

void from_idl(const idl::StripProfile& in, pipeline::StripProfileData& out) {
  out.frame_seq = in.frame_seq();
  out.stamp_ns = in.stamp_ns();
  out.x_mm = in.x_mm();
  out.z_mm = in.z_mm();
  out.valid = in.valid();
  out.strip_present = in.strip_present();
  out.left_edge_mm = in.left_edge_mm();
  out.right_edge_mm = in.right_edge_mm();
  out.quality = in.quality();
  out.columns_found = in.columns_found();
  out.gaps_filled = in.gaps_filled();
  out.splines_removed = in.splines_removed();
  out.residual_px = in.residual_px();
  out.processing_us = in.processing_us();
}

namespace {
float finite_or_zero(double v) { return std::isfinite(v) ? static_cast<float>(v) : 0.0f; }
}  // namespace

void to_idl(const flatness::FlatnessProfile& in, idl::FlatnessProfile& out) {
  out.strip_id(in.strip_id.substr(0, 64));
  out.interval(in.interval);
  out.start_m(std::isfinite(in.start_m) ? in.start_m : 0.0);
  out.end_m(std::isfinite(in.end_m) ? in.end_m : 0.0);
  out.start_stamp_ns(in.start_stamp_ns);
  out.end_stamp_ns(in.end_stamp_ns);
  out.frames(in.quality.frames);
  const std::size_t n = std::min<std::size_t>(in.iunits.size(), idl::MAX_FIBRES);
  out.fibre_x_mm().assign(in.fibre_x_mm.begin(),
                          in.fibre_x_mm.begin() + static_cast<std::ptrdiff_t>(std::min(n, in.fibre_x_mm.size())));
  out.iunits().resize(n);
  out.steepness_pct().resize(n);
  out.fibre_valid().resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    const bool ok = j < in.fibre_valid.size() && in.fibre_valid[j] != 0 && std::isfinite(in.iunits[j]);
    out.iunits()[j] = ok ? static_cast<float>(in.iunits[j]) : 0.0f;
    out.steepness_pct()[j] = ok && j < in.steepness_pct.size() ? finite_or_zero(in.steepness_pct[j]) : 0.0f;
    out.fibre_valid()[j] = ok ? 1 : 0;
  }
  out.zone_iunits().clear();
  for (std::size_t z = 0; z < in.zone_iunits.size() && z < idl::MAX_ZONES; ++z) {
    out.zone_iunits().push_back(finite_or_zero(in.zone_iunits[z]));
  }
  out.shape_coefficients().clear();
  for (std::size_t k = 0; k < in.shape_coefficients.size() && k < idl::MAX_COEFFICIENTS; ++k) {
    out.shape_coefficients().push_back(finite_or_zero(in.shape_coefficients[k]));
  }
  out.defect(static_cast<idl::DefectClass>(static_cast<std::uint8_t>(in.defect)));
  out.max_iunits(finite_or_zero(in.max_iunits));
  out.quality_flags(in.quality.flags);
  out.quality(finite_or_zero(in.quality.fibre_valid_fraction));
  out.coverage(finite_or_zero(in.quality.coverage));
  out.points_interpolated(in.quality.points_interpolated);
  out.points_despiked(in.quality.points_despiked);
  out.fibres_invalid(in.quality.fibres_invalid);
  out.rigid_motion_mm(finite_or_zero(in.rigid_motion_mm));
  out.rigid_reference_fibres(in.rigid_reference_fibres);
  out.defect_score(finite_or_zero(in.defect_score));
}

void to_idl(const pipeline::StripEventData& in, idl::StripEvent& out) {
  out.kind(in.kind == pipeline::StripEventData::Kind::kHeadIn ? idl::StripEventKind::HEAD_IN
                                                              : idl::StripEventKind::TAIL_OUT);
  out.strip_id(in.strip_id.substr(0, 64));
  out.stamp_ns(in.stamp_ns);
  out.length_m(std::isfinite(in.length_m) ? in.length_m : 0.0);
  out.width_mm(std::isfinite(in.width_mm) ? in.width_mm : 0.0);
  out.intervals(in.intervals);
  out.mean_abs_iunits(finite_or_zero(in.mean_abs_iunits));
  out.max_iunits(finite_or_zero(in.max_iunits));
  const std::size_t cells = in.map.iunits.size();
  if (cells > 0 && cells <= idl::MAP_MAX_CELLS && in.map.fibre_count > 0) {
    out.map_rows(static_cast<std::uint32_t>(in.map.rows()));
    out.map_cols(static_cast<std::uint32_t>(in.map.fibre_count));
    out.map_iunits().resize(cells);
    for (std::size_t i = 0; i < cells; ++i) {
      const bool ok = i < in.map.valid.size() && in.map.valid[i] != 0;
      out.map_iunits()[i] = ok ? finite_or_zero(in.map.iunits[i]) : 0.0f;
    }
  } else {
    out.map_rows(0);
    out.map_cols(0);
    out.map_iunits().clear();
  }
}

}  // namespace flatsight::integration
