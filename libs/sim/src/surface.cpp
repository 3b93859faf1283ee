#include "flatsight/sim/surface.hpp"

#include <algorithm>
#include <cmath>

#include "random.hpp"

namespace flatsight::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTableStepMm = 0.5;

// Target I-units of one defect at normalised position x in [0, 1] (0 = left edge).
double defect_shape(const DefectSpec& d, double x) {
  const double m = d.iunits;
  const double e = d.extent;
  auto bump = [&](double centre, double half) {
    const double t = 1.0 - std::abs(x - centre) / half;
    return t > 0.0 ? t * t : 0.0;
  };
  auto edge = [&](double dist) {
    const double t = 1.0 - dist / e;
    return t > 0.0 ? t * t : 0.0;
  };
  switch (d.type) {
    case DefectType::kFlat:
      return 0.0;
    case DefectType::kTilt:
      return d.side == Side::kLeft ? m * (1.0 - x) : m * x;
    case DefectType::kWavyEdge:
      if (d.side == Side::kLeft) return m * edge(x);
      if (d.side == Side::kRight) return m * edge(1.0 - x);
      return m * std::min(1.0, edge(x) + edge(1.0 - x));
    case DefectType::kCentreBuckle:
      return m * bump(0.5, e / 2.0);
    case DefectType::kQuarterBuckle:
      return m * std::min(1.0, bump(0.25, e / 2.0) + bump(0.75, e / 2.0));
    case DefectType::kHerringbone:
      return m;
  }
  return 0.0;
}

}  // namespace

SurfaceModel::SurfaceModel(const Scenario& scenario, std::uint64_t seed)
    : width_mm_(scenario.strip.width_mm),
      fibres_(scenario.strip.fibres),
      cross_tilt_mm_(scenario.strip.cross_tilt_mm) {
  const int n = static_cast<int>(std::ceil(width_mm_ / kTableStepMm)) + 2;
  target_iunits_.assign(n, 0.0);
  for (const DefectSpec& d : scenario.defects) {
    if (d.type == DefectType::kFlat || d.iunits <= 0.0) continue;
    Wave w;
    const double lambda_m = d.wavelength_mm / 1000.0;
    w.k_rad_per_m = 2.0 * kPi / lambda_m;
    w.amplitude_mm.resize(n);
    w.phase_rad.resize(n);
    for (int i = 0; i < n; ++i) {
      const double u = std::min(i * kTableStepMm, width_mm_);
      const double x = u / width_mm_;
      const double iu = defect_shape(d, x);
      target_iunits_[i] += iu;
      w.amplitude_mm[i] = d.wavelength_mm / kPi * std::sqrt(iu / 1e5);
      double phase = (d.phase_deg + d.phase_gradient_deg * x) * kPi / 180.0;
      if (d.type == DefectType::kHerringbone) {
        // Crests at s = const + |u - w/2| tan(angle): a chevron pointing along the strip.
        phase += w.k_rad_per_m * std::abs(u - width_mm_ / 2.0) / 1000.0 *
                 std::tan(d.chevron_angle_deg * kPi / 180.0);
      }
      w.phase_rad[i] = phase;  // not wrapped: interpolation across a wrap would be wrong
    }
    waves_.push_back(std::move(w));
  }

  // A strip rests on the rolls: its deepest trough (every wave at its trough, the rigid cross tilt
  // at its low edge) touches the nominal top surface, and everything else lies above it, as on a
  // real roll path. Without the lift the waves would dip below the rolls.
  double deepest = 0.0;
  for (int i = 0; i < n; ++i) {
    double sum = 0.0;
    for (const Wave& w : waves_) sum += w.amplitude_mm[static_cast<std::size_t>(i)];
    deepest = std::max(deepest, sum);
  }
  lift_mm_ = deepest + std::abs(cross_tilt_mm_) / 2.0;

  if (scenario.strip.roughness_mm > 0.0) {
    rough_step_mm_ = scenario.strip.roughness_length_mm;
    rough_nu_ = static_cast<int>(std::ceil(width_mm_ / rough_step_mm_)) + 2;
    rough_ns_ = 2048;  // periodic along the strip: 2048 correlation lengths
    rough_.resize(static_cast<std::size_t>(rough_nu_) * rough_ns_);
    detail::Rng rng(detail::hash_keys(seed, 0x524f554748ULL));
    // Bilinear interpolation of independent nodes has about 0.75 of the nodes' RMS on average;
    // scale so that the surface RMS is about roughness_mm.
    const double node_sigma = scenario.strip.roughness_mm / 0.75;
    for (float& v : rough_) v = static_cast<float>(node_sigma * rng.normal());
  }
}

double SurfaceModel::roughness_mm(double u_mm, double s_m) const {
  if (rough_.empty()) return 0.0;
  const double fu = u_mm / rough_step_mm_;
  const double fs = s_m * 1000.0 / rough_step_mm_;
  const double iu_f = std::floor(fu);
  const double is_f = std::floor(fs);
  const double tu = fu - iu_f;
  const double ts = fs - is_f;
  const int iu = std::clamp(static_cast<int>(iu_f), 0, rough_nu_ - 2);
  // rough_ns_ is a power of two: wrap with a mask (this runs in every surface evaluation).
  const long long mask = rough_ns_ - 1;
  const long long is = static_cast<long long>(is_f) & mask;
  const long long is1 = (is + 1) & mask;
  const float* row0 = &rough_[static_cast<std::size_t>(is) * rough_nu_];
  const float* row1 = &rough_[static_cast<std::size_t>(is1) * rough_nu_];
  const double a = row0[iu] + tu * (row0[iu + 1] - row0[iu]);
  const double b = row1[iu] + tu * (row1[iu + 1] - row1[iu]);
  return a + ts * (b - a);
}

double SurfaceModel::height_mm(double u_mm, double s_m, double* dh_ds) const {
  const double u = std::clamp(u_mm, 0.0, width_mm_);
  double h = lift_mm_ + cross_tilt_mm_ * (u / width_mm_ - 0.5);
  double d = 0.0;
  if (!waves_.empty()) {
    const double f = u / kTableStepMm;
    const int i = std::min(static_cast<int>(f), static_cast<int>(target_iunits_.size()) - 2);
    const double t = f - i;
    for (const Wave& w : waves_) {
      const double a = w.amplitude_mm[i] + t * (w.amplitude_mm[i + 1] - w.amplitude_mm[i]);
      const double p = w.phase_rad[i] + t * (w.phase_rad[i + 1] - w.phase_rad[i]);
      const double arg = w.k_rad_per_m * s_m + p;
      h += a * std::sin(arg);
      if (dh_ds) d += a * w.k_rad_per_m * std::cos(arg) / 1000.0;
    }
  }
  h += roughness_mm(u, s_m);
  if (dh_ds) *dh_ds = d;
  return h;
}

double SurfaceModel::height_mm(double u_mm, double s_m) const { return height_mm(u_mm, s_m, nullptr); }

double SurfaceModel::target_iunits(double u_mm) const {
  const double u = std::clamp(u_mm, 0.0, width_mm_);
  const double f = u / kTableStepMm;
  const int i = std::min(static_cast<int>(f), static_cast<int>(target_iunits_.size()) - 2);
  const double t = f - i;
  return target_iunits_[i] + t * (target_iunits_[i + 1] - target_iunits_[i]);
}

double SurfaceModel::fibre_length_m(double u_mm, double s0_m, double s1_m, double step_mm) const {
  const double span_mm = (s1_m - s0_m) * 1000.0;
  if (!(span_mm > 0.0)) return 0.0;
  const long long n = std::max<long long>(1, static_cast<long long>(std::ceil(span_mm / step_mm)));
  const double ds_mm = span_mm / static_cast<double>(n);
  double excess_mm = 0.0;
  double prev = height_mm(u_mm, s0_m);
  for (long long k = 1; k <= n; ++k) {
    const double s = s0_m + (s1_m - s0_m) * static_cast<double>(k) / static_cast<double>(n);
    const double h = height_mm(u_mm, s);
    const double dh = h - prev;
    // sqrt(ds^2 + dh^2) - ds without cancellation.
    excess_mm += dh * dh / (std::sqrt(ds_mm * ds_mm + dh * dh) + ds_mm);
    prev = h;
  }
  return (s1_m - s0_m) + excess_mm / 1000.0;
}

}  // namespace flatsight::sim
