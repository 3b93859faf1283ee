#include "flatsight/flatness/fibres.hpp"

#include <cmath>
#include <cstddef>
#include <vector>

namespace flatsight::flatness {

namespace {
bool fail(std::string* error, const char* what) {
  if (error != nullptr) *error = what;
  return false;
}
}  // namespace

bool FibreLayoutParams::validate(std::string* error) const {
  if (fibre_count < 1 || fibre_count > 1024)
    return fail(error, "fibre_count: expected 1..1024");
  if (!(edge_margin_mm >= 0.0) || !std::isfinite(edge_margin_mm))
    return fail(error, "edge_margin_mm: expected a finite value >= 0");
  if (!(max_gap_mm > 0.0) || !std::isfinite(max_gap_mm))
    return fail(error, "max_gap_mm: expected a finite value > 0");
  if (!(min_width_mm > 0.0) || !(max_width_mm > min_width_mm) || !std::isfinite(max_width_mm))
    return fail(error, "min_width_mm/max_width_mm: expected 0 < min_width_mm < max_width_mm");
  if (min_width_mm <= 2.0 * edge_margin_mm)
    return fail(error, "edge_margin_mm: expected less than half of min_width_mm");
  return true;
}

namespace {

bool usable_column(const ColumnProfileView& profile, std::size_t c) {
  return profile.valid[c] != 0 && std::isfinite(profile.x_mm[c]) && std::isfinite(profile.z_mm[c]);
}

/// The bands laid out from x0, `band` mm wide: the mean of each band's valid columns (one sweep;
/// columns are sorted by x). True if some band has none.
bool band_means(const ColumnProfileView& profile, double x0, double band, std::span<double> heights_mm,
                std::span<std::uint8_t> valid) {
  const std::size_t n = heights_mm.size();
  thread_local std::vector<double> sum;
  thread_local std::vector<int> count;
  sum.assign(n, 0.0);
  count.assign(n, 0);
  for (std::size_t c = 0; c < profile.x_mm.size(); ++c) {
    if (profile.valid[c] == 0) continue;
    const double x = profile.x_mm[c];
    const double z = profile.z_mm[c];
    if (!std::isfinite(x) || !std::isfinite(z)) continue;
    const double f = (x - x0) / band;
    if (!(f >= 0.0) || f >= static_cast<double>(n)) continue;
    const std::size_t j = static_cast<std::size_t>(f);
    sum[j] += z;
    ++count[j];
  }
  bool any_empty = false;
  for (std::size_t j = 0; j < n; ++j) {
    if (count[j] > 0) {
      heights_mm[j] = sum[j] / count[j];
      valid[j] = 1;
    } else {
      any_empty = true;
    }
  }
  return any_empty;
}

/// For every band centre, the nearest usable column on its left (lx, lz: x <= centre) and on its
/// right (rx, rz: x > centre); NaN where there is none.
struct Neighbours {
  std::vector<double> lx, lz, rx, rz;
};

void nearest_columns(const ColumnProfileView& profile, double x0, double band, std::size_t n,
                     Neighbours& nb) {
  const std::size_t cols = profile.x_mm.size();
  auto centre = [&](std::size_t j) { return x0 + (static_cast<double>(j) + 0.5) * band; };
  nb.lx.assign(n, NAN);
  nb.lz.assign(n, NAN);
  nb.rx.assign(n, NAN);
  nb.rz.assign(n, NAN);
  std::size_t j = 0;
  double last_x = NAN, last_z = NAN;
  for (std::size_t c = 0; c < cols && j < n; ++c) {
    if (!usable_column(profile, c)) continue;
    const double x = profile.x_mm[c];
    for (; j < n && centre(j) < x; ++j) {
      nb.lx[j] = last_x;
      nb.lz[j] = last_z;
    }
    last_x = x;
    last_z = profile.z_mm[c];
  }
  for (; j < n; ++j) {
    nb.lx[j] = last_x;
    nb.lz[j] = last_z;
  }
  std::size_t jj = n;
  last_x = NAN;
  last_z = NAN;
  for (std::size_t c = cols; c-- > 0 && jj > 0;) {
    if (!usable_column(profile, c)) continue;
    const double x = profile.x_mm[c];
    for (; jj > 0 && centre(jj - 1) >= x; --jj) {
      nb.rx[jj - 1] = last_x;
      nb.rz[jj - 1] = last_z;
    }
    last_x = x;
    last_z = profile.z_mm[c];
  }
  for (; jj > 0; --jj) {
    nb.rx[jj - 1] = last_x;
    nb.rz[jj - 1] = last_z;
  }
}

/// Empty bands bridged from the nearest valid columns on both sides when they are at most
/// max_gap_mm apart, or held from one side within half of that near an edge.
void bridge_empty_bands(const ColumnProfileView& profile, const FibreLayoutParams& params, double x0,
                        double band, std::span<double> heights_mm, std::span<std::uint8_t> valid,
                        FibreSamplingResult& r) {
  const std::size_t n = heights_mm.size();
  thread_local Neighbours nb;
  nearest_columns(profile, x0, band, n, nb);
  for (std::size_t k = 0; k < n; ++k) {
    if (valid[k] != 0) continue;
    const double xc = x0 + (static_cast<double>(k) + 0.5) * band;
    const bool has_l = std::isfinite(nb.lx[k]);
    const bool has_r = std::isfinite(nb.rx[k]);
    if (has_l && has_r && nb.rx[k] - nb.lx[k] <= params.max_gap_mm) {
      const double w = nb.rx[k] > nb.lx[k] ? (xc - nb.lx[k]) / (nb.rx[k] - nb.lx[k]) : 0.5;
      heights_mm[k] = nb.lz[k] + w * (nb.rz[k] - nb.lz[k]);
    } else if (has_l && !has_r && xc - nb.lx[k] <= 0.5 * params.max_gap_mm) {
      heights_mm[k] = nb.lz[k];  // past the last valid column, near the right edge: hold
    } else if (has_r && !has_l && nb.rx[k] - xc <= 0.5 * params.max_gap_mm) {
      heights_mm[k] = nb.rz[k];
    } else {
      continue;
    }
    valid[k] = 1;
    ++r.fibres_interpolated;
  }
}

}  // namespace

FibreSamplingResult sample_fibres(const ColumnProfileView& profile, const FibreLayoutParams& params,
                                  std::span<double> heights_mm, std::span<std::uint8_t> valid,
                                  std::span<float> fibre_x_mm) {
  FibreSamplingResult r;
  const std::size_t n = static_cast<std::size_t>(params.fibre_count > 0 ? params.fibre_count : 0);
  const std::size_t cols = profile.x_mm.size();
  if (heights_mm.size() != n || valid.size() != n || (!fibre_x_mm.empty() && fibre_x_mm.size() != n)) {
    r.error = "output spans do not have fibre_count elements";
    return r;
  }
  for (std::size_t j = 0; j < n; ++j) {
    heights_mm[j] = 0.0;
    valid[j] = 0;
  }
  r.fibres_invalid = static_cast<int>(n);
  const double left = profile.left_edge_mm;
  const double right = profile.right_edge_mm;
  const double band = (right - left - 2.0 * params.edge_margin_mm) / static_cast<double>(n);
  if (!fibre_x_mm.empty() && std::isfinite(band)) {
    for (std::size_t j = 0; j < n; ++j)
      fibre_x_mm[j] = static_cast<float>(left + params.edge_margin_mm + (static_cast<double>(j) + 0.5) * band);
  }
  if (profile.z_mm.size() != cols || profile.valid.size() != cols || n == 0) {
    r.error = "x_mm, z_mm and valid differ in size";
    return r;
  }
  if (!std::isfinite(left) || !std::isfinite(right) || right - left < params.min_width_mm ||
      right - left > params.max_width_mm) {
    r.error = "strip edges missing or width implausible";
    return r;
  }
  r.ok = true;
  const double x0 = left + params.edge_margin_mm;
  if (band_means(profile, x0, band, heights_mm, valid))
    bridge_empty_bands(profile, params, x0, band, heights_mm, valid, r);
  r.fibres_valid = 0;
  for (std::size_t k = 0; k < n; ++k) r.fibres_valid += valid[k] != 0 ? 1 : 0;
  r.fibres_invalid = static_cast<int>(n) - r.fibres_valid;
  return r;
}

}  // namespace flatsight::flatness
