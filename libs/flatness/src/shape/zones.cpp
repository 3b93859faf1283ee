// Passes of analyse_shape: the valid fibres, the zones and range, the smoothed range.

#include "passes.hpp"

#include <algorithm>
#include <cmath>

namespace flatsight::flatness::shape {

void valid_fibres(ShapeState& st, std::span<const std::uint8_t> valid) {
  st.mask.resize(st.n);
  for (std::size_t j = 0; j < st.n; ++j)
    st.mask[j] = (valid[j] != 0 && std::isfinite(st.iunits[j])) ? 1 : 0;
}

bool zones_and_range(ShapeState& st) {
  const std::size_t n = st.n;
  const auto zones = static_cast<std::size_t>(st.zones);
  double lo = 0.0, hi = 0.0;
  int used = 0;
  std::array<double, 64> zsum{};
  std::array<int, 64> zcount{};
  for (std::size_t j = 0; j < n; ++j) {
    if (st.mask[j] == 0) continue;
    const double v = st.iunits[j];
    lo = used == 0 ? v : std::min(lo, v);
    hi = used == 0 ? v : std::max(hi, v);
    ++used;
    const std::size_t z = std::min<std::size_t>(j * zones / n, zones - 1);
    zsum[z] += v;
    ++zcount[z];
  }
  st.used = used;
  st.out.fibres_used = used;
  for (std::size_t z = 0; z < zones; ++z)
    st.out.zone_iunits[z] = zcount[z] > 0 ? zsum[z] / zcount[z] : 0.0;
  if (used == 0 || static_cast<double>(used) < st.params.min_valid_fraction * static_cast<double>(n))
    return false;
  st.out.range_iu = hi - lo;
  return true;
}

double smoothed_range(const ShapeState& st) {
  const std::size_t n = st.n;
  const std::uint8_t* mask = st.mask.data();
  const std::span<const double> iunits = st.iunits;
  const std::size_t rad = n / 80;
  double slo = 0.0, shi = 0.0;
  bool sfirst = true;
  double wsum = 0.0;  // sum and count of the valid fibres in the window [j - rad, j + rad]
  int wcount = 0;
  for (std::size_t k = 0; k < std::min(n, rad); ++k)
    if (mask[k] != 0) {
      wsum += iunits[k];
      ++wcount;
    }
  for (std::size_t j = 0; j < n; ++j) {
    if (j + rad < n && mask[j + rad] != 0) {
      wsum += iunits[j + rad];
      ++wcount;
    }
    if (j > rad && mask[j - rad - 1] != 0) {
      wsum -= iunits[j - rad - 1];
      --wcount;
    }
    if (mask[j] == 0) continue;
    const double sm = wsum / wcount;
    slo = sfirst ? sm : std::min(slo, sm);
    shi = sfirst ? sm : std::max(shi, sm);
    sfirst = false;
  }
  return shi - slo;
}

}  // namespace flatsight::flatness::shape
