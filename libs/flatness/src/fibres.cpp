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

  // One sweep over the columns accumulates each band's valid heights; columns are sorted by x.
  // A second pass over the fibres bridges empty bands from the nearest valid columns.
  thread_local std::vector<double> sum;
  thread_local std::vector<int> count;
  thread_local std::vector<double> lx, lz, rx, rz;  // nearest valid column left/right of the centre
  sum.assign(n, 0.0);
  count.assign(n, 0);
  for (std::size_t c = 0; c < cols; ++c) {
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
  if (any_empty) {
    // Nearest valid column on each side of every empty band's centre: two sweeps.
    lx.assign(n, NAN);
    lz.assign(n, NAN);
    rx.assign(n, NAN);
    rz.assign(n, NAN);
    std::size_t j = 0;
    double last_x = NAN, last_z = NAN;
    for (std::size_t c = 0; c < cols && j < n; ++c) {
      if (profile.valid[c] == 0 || !std::isfinite(profile.x_mm[c]) || !std::isfinite(profile.z_mm[c])) continue;
      const double x = profile.x_mm[c];
      while (j < n && x0 + (static_cast<double>(j) + 0.5) * band < x) {
        lx[j] = last_x;
        lz[j] = last_z;
        ++j;
      }
      last_x = x;
      last_z = profile.z_mm[c];
    }
    for (; j < n; ++j) {
      lx[j] = last_x;
      lz[j] = last_z;
    }
    std::size_t jj = n;
    last_x = NAN;
    last_z = NAN;
    for (std::size_t c = cols; c-- > 0 && jj > 0;) {
      if (profile.valid[c] == 0 || !std::isfinite(profile.x_mm[c]) || !std::isfinite(profile.z_mm[c])) continue;
      const double x = profile.x_mm[c];
      while (jj > 0 && x0 + (static_cast<double>(jj - 1) + 0.5) * band >= x) {
        rx[jj - 1] = last_x;
        rz[jj - 1] = last_z;
        --jj;
      }
      last_x = x;
      last_z = profile.z_mm[c];
    }
    for (; jj > 0; --jj) {
      rx[jj - 1] = last_x;
      rz[jj - 1] = last_z;
    }
    for (std::size_t k = 0; k < n; ++k) {
      if (valid[k] != 0) continue;
      const double xc = x0 + (static_cast<double>(k) + 0.5) * band;
      const bool has_l = std::isfinite(lx[k]);
      const bool has_r = std::isfinite(rx[k]);
      if (has_l && has_r && rx[k] - lx[k] <= params.max_gap_mm) {
        const double w = rx[k] > lx[k] ? (xc - lx[k]) / (rx[k] - lx[k]) : 0.5;
        heights_mm[k] = lz[k] + w * (rz[k] - lz[k]);
        valid[k] = 1;
        ++r.fibres_interpolated;
      } else if (has_l && !has_r && xc - lx[k] <= 0.5 * params.max_gap_mm) {
        heights_mm[k] = lz[k];  // past the last valid column, near the right edge: hold
        valid[k] = 1;
        ++r.fibres_interpolated;
      } else if (has_r && !has_l && rx[k] - xc <= 0.5 * params.max_gap_mm) {
        heights_mm[k] = rz[k];
        valid[k] = 1;
        ++r.fibres_interpolated;
      }
    }
  }
  r.fibres_valid = 0;
  for (std::size_t k = 0; k < n; ++k) r.fibres_valid += valid[k] != 0 ? 1 : 0;
  r.fibres_invalid = static_cast<int>(n) - r.fibres_valid;
  return r;
}

}  // namespace flatsight::flatness
