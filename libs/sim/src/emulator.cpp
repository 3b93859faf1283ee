#include "flatsight/sim/emulator.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <stdexcept>

#include <opencv2/core.hpp>

#include "random.hpp"
#include "render_kernels.hpp"

namespace flatsight::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kVisibleFactor = 0.1;
constexpr int kBlurColumnStep = 8;
// Half-width of a drawn Gaussian in standard deviations: the light beyond 3.5 sigma (2.3e-4 of
// the total) is below a tenth of a grey level at any peak.
constexpr double kProfileHalfWidth = 3.5;

double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

// A periodic 1-D random function: independent normal nodes, smooth (cubic Hermite-like)
// interpolation between them.
class Noise1D {
 public:
  Noise1D() = default;
  Noise1D(std::uint64_t seed, int nodes) : v_(nodes) {
    detail::Rng rng(seed);
    for (double& x : v_) x = rng.normal();
  }
  double operator()(double f) const {
    if (v_.empty()) return 0.0;
    const double fl = std::floor(f);
    const double t = f - fl;
    const long long n = static_cast<long long>(v_.size());
    long long i = static_cast<long long>(fl) % n;
    if (i < 0) i += n;
    const double a = v_[static_cast<std::size_t>(i)];
    const double b = v_[static_cast<std::size_t>((i + 1) % n)];
    return a + (b - a) * (t * t * (3.0 - 2.0 * t));
  }

 private:
  std::vector<double> v_;
};

// A periodic 2-D random function on a grid (bilinear), for the reflectance of the strip.
class Noise2D {
 public:
  Noise2D() = default;
  Noise2D(std::uint64_t seed, int nu, int ns) : nu_(nu), ns_(ns), v_(static_cast<std::size_t>(nu) * ns) {
    detail::Rng rng(seed);
    for (float& x : v_) x = static_cast<float>(rng.normal());
  }
  double operator()(double fu, double fs) const {
    if (v_.empty()) return 0.0;
    const double iu_f = std::floor(fu);
    const double is_f = std::floor(fs);
    const double tu = fu - iu_f;
    const double ts = fs - is_f;
    long long iu = static_cast<long long>(iu_f) % nu_;
    if (iu < 0) iu += nu_;
    long long is = static_cast<long long>(is_f) % ns_;
    if (is < 0) is += ns_;
    const long long iu1 = (iu + 1) % nu_;
    const long long is1 = (is + 1) % ns_;
    auto at = [&](long long a, long long b) { return static_cast<double>(v_[static_cast<std::size_t>(b * nu_ + a)]); };
    const double r0 = at(iu, is) + tu * (at(iu1, is) - at(iu, is));
    const double r1 = at(iu, is1) + tu * (at(iu1, is1) - at(iu, is1));
    return r0 + ts * (r1 - r0);
  }

 private:
  int nu_ = 0, ns_ = 0;
  std::vector<float> v_;
};

// Where the strip is at one instant.
struct StripState {
  double t = 0.0;
  double s_m = 0.0;       // strip coordinate at world y = 0
  double centre_x = 0.0;
  double flutter = 0.0;
  double x_left = 0.0;
};

// The stripe of one instant, per column.
struct StripeGeometry {
  std::vector<double> row, x, z;
  std::vector<std::uint8_t> on_strip;
  void resize(int w) {
    row.assign(w, kNaN);
    x.assign(w, kNaN);
    z.assign(w, kNaN);
    on_strip.assign(w, 0);
  }
};

struct Spec {
  double centre = 0.5, span = 0.3, offset_px = 40.0, intensity = 0.4, wobble = 0.0;
};

}  // namespace

bool FrameTruth::visible(int c) const {
  return c >= 0 && c < static_cast<int>(row.size()) && std::isfinite(row[c]) &&
         laser_factor[c] >= kVisibleFactor;
}

struct StripEmulator::Impl {
  Scenario sc;
  std::uint64_t seed;
  geometry::CameraModel cam;
  SurfaceModel surface;
  SpeedProfile speed;
  StripMotion motion;
  Velocimeter velo;

  int W = 0, H = 0;
  int max_dn = 255;
  int cv_type = CV_8UC1;
  double tan_a = 1.0;
  double y0 = 0.0;  // laser plane's line on the roll path, mm
  double cam_h = 2000.0, cam_x = 0.0;
  // Roll-path stripe (z = 0): static.
  std::vector<double> x_roll, row_roll, dxdcol;
  // Background.
  bool ambient_on = false, noise_on = false;
  int black_dn = 0;
  std::vector<std::uint8_t> amb8, sig8;
  std::vector<std::uint16_t> amb16, sig16;
  std::vector<std::int8_t> noise;  // standard normal * 16, W*H + extra
  std::size_t noise_extra = 0;
  // Stripe profile: Phi table.
  std::vector<double> phi;
  static constexpr double kPhiRange = 8.0;
  static constexpr double kPhiStep = 1.0 / 256.0;
  // Reflectance, degradation, haze.
  Noise2D refl;
  Noise1D roll_refl;
  std::vector<float> degradation;  // over x at 1 mm from degr_x0
  double degr_x0 = 0.0;
  Noise1D haze1, haze2;
  std::vector<Spec> specs;
  std::vector<float> glow_kernel;

  Impl(const Scenario& s, std::uint64_t sd)
      : sc(s),
        seed(sd),
        cam(geometry::make_installation(s.installation)),
        surface(s, sd),
        speed(s.speed),
        motion(s.strip, sd),
        velo(s.velocimeter, speed, sd) {
    W = s.installation.image_width_px;
    H = s.installation.image_height_px;
    max_dn = s.camera.bit_depth == 8 ? 255 : (s.camera.bit_depth == 12 ? 4095 : 65535);
    cv_type = s.camera.bit_depth == 8 ? CV_8UC1 : CV_16UC1;
    tan_a = std::tan(s.installation.laser_plane.angle_deg * kPi / 180.0);
    y0 = s.installation.laser_plane.y0_mm;
    const Eigen::Vector3d centre = cam.camera_centre_world();
    cam_h = centre.z();
    cam_x = centre.x();
    precompute_roll_path();
    precompute_background();
    phi.resize(static_cast<std::size_t>(2.0 * kPhiRange / kPhiStep) + 2);
    for (std::size_t i = 0; i < phi.size(); ++i) {
      const double x = -kPhiRange + static_cast<double>(i) * kPhiStep;
      phi[i] = 0.5 * std::erfc(-x / std::sqrt(2.0));
    }
    const double step = s.laser.reflectance_length_mm;
    refl = Noise2D(detail::hash_keys(sd, 0x5245464cULL),
                   static_cast<int>(std::ceil(s.strip.width_mm / step)) + 2, 4096);
    roll_refl = Noise1D(detail::hash_keys(sd, 0x524f4c4cULL), 4096);
    precompute_degradation();
    const auto& hz = s.adverse.haze;
    haze1 = Noise1D(detail::hash_keys(sd, 0x48415a31ULL), 512);
    haze2 = Noise1D(detail::hash_keys(sd, 0x48415a32ULL), 512);
    const int gr = static_cast<int>(std::ceil(3.0 * hz.glow_sigma_px));
    glow_kernel.resize(2 * gr + 1);
    for (int i = -gr; i <= gr; ++i) {
      glow_kernel[i + gr] = static_cast<float>(std::exp(-0.5 * i * i / (hz.glow_sigma_px * hz.glow_sigma_px)));
    }
    detail::Rng rng(detail::hash_keys(sd, 0x53504543ULL));
    const auto& sp = s.adverse.specular;
    for (int k = 0; k < sp.count; ++k) {
      Spec e;
      e.centre = rng.uniform(0.15, 0.85);
      e.span = sp.span * rng.uniform(0.6, 1.4);
      e.offset_px = sp.offset_px * rng.uniform(0.6, 1.4) * (rng.uniform() < 0.5 ? -1.0 : 1.0);
      e.intensity = sp.intensity * rng.uniform(0.6, 1.2);
      e.wobble = rng.uniform(0.0, kTwoPi);
      specs.push_back(e);
    }
  }

  // ---- geometry ------------------------------------------------------------------------------
  void precompute_roll_path() {
    x_roll.assign(W, kNaN);
    row_roll.assign(W, kNaN);
    dxdcol.assign(W, 1.0);
    auto col_at = [&](double x) -> double {
      auto p = cam.laser_plane_to_image(x, 0.0);
      return p ? p->col : kNaN;
    };
    const double half = sc.installation.roll_path_width_mm / 2.0 + sc.installation.margin_mm;
    double x = -half;
    for (int c = 0; c < W; ++c) {
      for (int it = 0; it < 50; ++it) {
        const double c0 = col_at(x);
        const double d = (col_at(x + 0.5) - col_at(x - 0.5));
        if (!std::isfinite(c0) || !std::isfinite(d) || d == 0.0) break;
        const double err = c - c0;
        x += err / d;
        if (std::abs(err) < 1e-9) break;
      }
      auto p = cam.laser_plane_to_image(x, 0.0);
      if (p && std::abs(p->col - c) < 1e-6) {
        x_roll[c] = x;
        row_roll[c] = p->row;
        dxdcol[c] = 1.0 / (col_at(x + 0.5) - col_at(x - 0.5));
      }
    }
  }

  StripState state_at(double t) const {
    StripState st;
    st.t = t;
    st.s_m = speed.distance_m(t) - sc.strip.head_gap_m;
    st.centre_x = motion.centre_x_mm(t);
    st.flutter = motion.flutter_mm(t);
    st.x_left = st.centre_x - sc.strip.width_mm / 2.0;
    return st;
  }

  // Height z on the laser plane at world x on the strip's top surface (Newton); sigma: strip
  // coordinate of that point.
  double solve_z(const StripState& st, double x, double z, double* sigma) const {
    const double u = x - st.x_left;
    const double base = sc.strip.thickness_mm + st.flutter;
    for (int it = 0; it < 6; ++it) {
      const double y = y0 + z * tan_a;
      const double sg = st.s_m - y / 1000.0;
      double dh = 0.0;
      const double h = surface.height_mm(u, sg, &dh);
      const double g = z - (base + h);
      const double dz = g / (1.0 + dh * tan_a);
      z -= dz;
      if (std::abs(dz) < 1e-10) break;
    }
    *sigma = st.s_m - (y0 + z * tan_a) / 1000.0;
    return z;
  }

  bool on_strip(const StripState& st, double x, double sigma) const {
    const double u = x - st.x_left;
    return u >= 0.0 && u <= sc.strip.width_mm && sigma >= 0.0 && sigma <= sc.strip.length_m;
  }

  bool strip_under_line(const StripState& st) const {
    return st.s_m >= 0.0 && st.s_m <= sc.strip.length_m;
  }

  // The camera model's projection of the laser-plane point (x, z); the plane's y is computed
  // here with the cached tan(angle) (LaserPlane::to_world recomputes it on every call).
  std::optional<geometry::Pixel> project_plane(double x, double z) const {
    return cam.project(Eigen::Vector3d(x, y0 + z * tan_a, z));
  }

  // Solves every column: the point of the laser plane on the strip's surface that projects onto
  // the column. Joint iteration on (x, z): one Newton step of the surface equation in z and one
  // of the column equation in x per iteration, so that each iteration costs one surface
  // evaluation and one projection. Converges to 1e-5 px in the column and 1e-7 mm in height.
  // `step` > 1 solves every step-th column only (the others are left NaN): for the ends of a
  // blurred exposure, where interpolation is good enough.
  void solve_stripe(const StripState& st, StripeGeometry& g, int step = 1) const {
    g.resize(W);
    const bool maybe = st.s_m >= -0.5 && st.s_m <= sc.strip.length_m + 0.5;
    const double base = sc.strip.thickness_mm + st.flutter;
    // Start values extrapolated linearly from the two previous columns on the strip (the
    // surface is smooth across columns): 2-3 iterations per column instead of 4.
    double z = base, z_prev = base;
    double ratio = 1.0, ratio_prev = 1.0;  // x / (roll-path x), about (H - z) / H
    int good = 0;                         // consecutive solved columns before this one
    for (int c = 0; c < W; c += (c + step < W || c == W - 1) ? step : (W - 1 - c)) {
      if (!std::isfinite(x_roll[c])) {
        good = 0;
        if (c == W - 1) break;
        continue;
      }
      bool hit = false;
      if (maybe) {
        const double z_last = z, ratio_last = ratio;
        if (good >= 2 && step == 1) {
          z = 2.0 * z - z_prev;
          ratio = 2.0 * ratio - ratio_prev;
        } else if (good == 0) {
          ratio = (cam_h - z) / cam_h;
        }
        z_prev = z_last;
        ratio_prev = ratio_last;
        double x = cam_x + (x_roll[c] - cam_x) * ratio;
        double sigma = 0.0;
        double row = kNaN;
        bool ok = false;
        for (int it = 0; it < 30; ++it) {
          // Newton step in z for the surface at this x.
          const double y = y0 + z * tan_a;
          sigma = st.s_m - y / 1000.0;
          double dh = 0.0;
          const double h = surface.height_mm(x - st.x_left, sigma, &dh);
          const double dz = (z - (base + h)) / (1.0 + dh * tan_a);
          z -= dz;
          auto p = project_plane(x, z);
          if (!p) break;
          row = p->row;
          const double err = c - p->col;
          if (std::abs(err) < 1e-5 && std::abs(dz) < 1e-7) {
            ok = true;
            break;
          }
          x += err * dxdcol[c] * (cam_h - z) / cam_h;
        }
        sigma = st.s_m - (y0 + z * tan_a) / 1000.0;
        if (ok && on_strip(st, x, sigma)) {
          hit = true;
          g.x[c] = x;
          g.z[c] = z;
          g.row[c] = row;
          g.on_strip[c] = 1;
          // Below the camera the ratio is ill-conditioned: use the pinhole value there.
          ratio = std::abs(x_roll[c] - cam_x) > 5.0 ? (x - cam_x) / (x_roll[c] - cam_x)
                                                    : (cam_h - z) / cam_h;
          ++good;
        } else {
          z = base;
          ratio = (cam_h - z) / cam_h;
          good = 0;
        }
      }
      if (!hit) {
        g.x[c] = x_roll[c];
        g.z[c] = 0.0;
        g.row[c] = row_roll[c];
      }
      if (c == W - 1) break;
    }
  }

  // Rows of a coarse solution (solved on every few columns) interpolated to all columns,
  // as offsets from the fine solution `ref` so that the stripe's shape is kept.
  void interpolate_rows(const StripeGeometry& ref, StripeGeometry& coarse) const {
    std::vector<double> off(W, kNaN);
    std::vector<int> known;
    for (int c = 0; c < W; ++c) {
      if (std::isfinite(coarse.row[c]) && std::isfinite(ref.row[c])) {
        off[c] = coarse.row[c] - ref.row[c];
        known.push_back(c);
      }
    }
    std::size_t k = 0;
    for (int c = 0; c < W; ++c) {
      if (known.empty() || !std::isfinite(ref.row[c])) continue;
      while (k + 1 < known.size() && known[k + 1] <= c) ++k;
      double o;
      if (c <= known.front()) {
        o = off[known.front()];
      } else if (k + 1 >= known.size()) {
        o = off[known.back()];
      } else {
        const int a = known[k], b = known[k + 1];
        o = off[a] + (off[b] - off[a]) * (c - a) / static_cast<double>(b - a);
      }
      coarse.row[c] = ref.row[c] + o;
      // Columns between coarse samples inherit the fine solution's strip/roll-path state.
      coarse.on_strip[c] = ref.on_strip[c];
    }
  }

  void fill_truth(double t, const StripState& st, const StripeGeometry& g, FrameTruth& tr) const {
    tr.stamp_ns = static_cast<std::int64_t>(std::llround(t * 1e9));
    tr.time_s = t;
    tr.s_m = st.s_m;
    tr.speed_mps = speed.speed_mps(t);
    tr.centre_x_mm = st.centre_x;
    tr.flutter_mm = st.flutter;
    tr.strip_present = strip_under_line(st);
    tr.row.resize(W);
    tr.x_mm = g.x;
    tr.z_mm = g.z;
    tr.on_strip = g.on_strip;
    for (int c = 0; c < W; ++c) {
      const double r = g.row[c];
      tr.row[c] = (std::isfinite(r) && r >= -0.5 && r <= H - 0.5) ? r : kNaN;
    }
    const int n = sc.strip.fibres;
    tr.fibre_x_mm.assign(n, kNaN);
    tr.fibre_z_mm.assign(n, kNaN);
    tr.edge_left_x_mm = tr.edge_right_x_mm = tr.edge_left_col = tr.edge_right_col = kNaN;
    if (!tr.strip_present) return;
    double z = sc.strip.thickness_mm + st.flutter;
    for (int j = 0; j < n; ++j) {
      const double x = st.x_left + surface.fibre_u_mm(j);
      double sigma = 0.0;
      z = solve_z(st, x, z, &sigma);
      if (sigma < 0.0 || sigma > sc.strip.length_m) continue;
      tr.fibre_x_mm[j] = x;
      tr.fibre_z_mm[j] = z;
    }
    const double base = sc.strip.thickness_mm + st.flutter;
    for (int side = 0; side < 2; ++side) {
      const double x = side == 0 ? st.x_left : st.x_left + sc.strip.width_mm;
      double sigma = 0.0;
      const double ze = solve_z(st, x, base, &sigma);
      auto p = cam.laser_plane_to_image(x, ze);
      (side == 0 ? tr.edge_left_x_mm : tr.edge_right_x_mm) = x;
      (side == 0 ? tr.edge_left_col : tr.edge_right_col) = p ? p->col : kNaN;
    }
  }

  // ---- light ---------------------------------------------------------------------------------
  void precompute_background() {
    const auto& am = sc.adverse.ambient;
    const auto& nz = sc.adverse.noise;
    ambient_on = am.enabled && am.level > 0.0;
    noise_on = nz.enabled && (nz.read > 0.0 || nz.shot > 0.0);
    black_dn = static_cast<int>(std::lround(sc.camera.black_level * max_dn));
    const std::size_t n = static_cast<std::size_t>(W) * H;
    std::vector<double> amb(n, 0.0);
    if (ambient_on) {
      // Stronger at the centre, falling to edge_ratio at the corners; slightly elongated along
      // the rows like the filter's angular pass band (the field of view is wider than high).
      const double cx = (W - 1) / 2.0, cy = (H - 1) / 2.0;
      for (int r = 0; r < H; ++r) {
        for (int c = 0; c < W; ++c) {
          const double dx = (c - cx) / cx, dy = (r - cy) / cy;
          const double r2 = (dx * dx + dy * dy) / 2.0;  // 1 at the corners
          const double prof = am.edge_ratio + (1.0 - am.edge_ratio) * std::exp(-3.0 * r2) ;
          amb[static_cast<std::size_t>(r) * W + c] = am.level * prof;
        }
      }
    }
    if (sc.camera.bit_depth == 8) {
      amb8.resize(n);
      sig8.resize(n);
    } else {
      amb16.resize(n);
      sig16.resize(n);
    }
    for (std::size_t i = 0; i < n; ++i) {
      const double a = amb[i] * max_dn;
      double sig = 0.0;
      if (noise_on) {
        const double signal = sc.camera.black_level + amb[i];  // full scale
        sig = std::sqrt(nz.read * nz.read + nz.shot * signal) * max_dn;
      }
      if (sc.camera.bit_depth == 8) {
        amb8[i] = static_cast<std::uint8_t>(std::clamp(std::lround(a), 0L, 255L));
        sig8[i] = static_cast<std::uint8_t>(std::clamp(std::lround(sig * 8.0), 0L, 255L));
      } else {
        amb16[i] = static_cast<std::uint16_t>(std::clamp(std::lround(a), 0L, 65535L));
        sig16[i] = static_cast<std::uint16_t>(std::clamp(std::lround(sig * 8.0), 0L, 65535L));
      }
    }
    // The noise table: one frame plus half a frame, read at a random offset per frame. Any
    // window is a set of independent normals; frames overlap in the table only shifted, so the
    // noise of a pixel is uncorrelated from frame to frame.
    noise_extra = n / 2;
    noise.resize(n + noise_extra + 4096);
    detail::Rng rng(detail::hash_keys(seed, 0x4e4f495345ULL));
    for (auto& v : noise) {
      v = static_cast<std::int8_t>(std::clamp(std::lround(16.0 * rng.normal()), -127L, 127L));
    }
  }

  double ambient_gain(double t) const {
    const auto& am = sc.adverse.ambient;
    const double w = kTwoPi / am.period_s;
    const double g = 1.0 + am.variation * (0.7 * std::sin(w * t) + 0.3 * std::sin(3.1 * w * t + 1.3));
    return std::clamp(g, 0.0, 255.0 / 128.0);
  }

  void precompute_degradation() {
    const auto& dg = sc.adverse.laser_degradation;
    const double half = sc.installation.roll_path_width_mm / 2.0 + sc.installation.margin_mm + 300.0;
    degr_x0 = -half;
    degradation.assign(static_cast<std::size_t>(2.0 * half) + 2, 1.0f);
    if (!dg.enabled) return;
    detail::Rng rng(detail::hash_keys(seed, 0x44454752ULL));
    const double span = sc.installation.roll_path_width_mm / 2.0;
    std::vector<double> factor(degradation.size(), 1.0);
    auto apply = [&](double centre, double width, double floor_v, double soft) {
      for (std::size_t i = 0; i < factor.size(); ++i) {
        const double x = degr_x0 + static_cast<double>(i);
        const double d = std::abs(x - centre) - width / 2.0;
        const double inside = 1.0 - smoothstep(-soft, soft, d);  // 1 inside, 0 outside
        factor[i] *= 1.0 - inside * (1.0 - floor_v);
      }
    };
    for (int k = 0; k < dg.weak; ++k) {
      apply(rng.uniform(-span, span), dg.weak_width_mm * rng.uniform(0.6, 1.4), dg.weak_factor,
            0.2 * dg.weak_width_mm);
    }
    for (int k = 0; k < dg.gaps; ++k) {
      apply(rng.uniform(-span * 0.9, span * 0.9), dg.gap_width_mm * rng.uniform(0.6, 1.4), 0.0,
            std::min(3.0, 0.1 * dg.gap_width_mm));
    }
    for (std::size_t i = 0; i < factor.size(); ++i) degradation[i] = static_cast<float>(factor[i]);
  }

  double degradation_at(double x) const {
    const double f = x - degr_x0;
    const auto i = static_cast<long long>(std::floor(f));
    if (i < 0 || i + 1 >= static_cast<long long>(degradation.size())) return 1.0;
    const double t = f - static_cast<double>(i);
    return degradation[i] + t * (degradation[i + 1] - degradation[i]);
  }

  // Cloud density in [0, 1] at world x and time t.
  double cloud(double x, double t) const {
    const auto& hz = sc.adverse.haze;
    const double shift = hz.drift_mps * t * 1000.0;
    const double step = hz.cloud_size_mm / 2.0;
    const double n = 0.65 * haze1((x - shift) / step) + 0.35 * haze2((x + 0.6 * shift) / (0.6 * step) + 0.2 * t);
    return smoothstep(0.0, 1.2, n);
  }

  double phi_at(double x) const {
    const double f = (x + kPhiRange) / kPhiStep;
    if (f <= 0.0) return 0.0;
    const auto i = static_cast<std::size_t>(f);
    if (i + 1 >= phi.size()) return 1.0;
    const double t = f - static_cast<double>(i);
    return phi[i] + t * (phi[i + 1] - phi[i]);
  }

  template <class T>
  static void add(T* p, double v, int maxv) {
    // Round half away from zero without a libm call (this runs for every stripe pixel).
    const int iv = static_cast<int>(v >= 0.0 ? v + 0.5 : v - 0.5);
    int r = static_cast<int>(*p) + iv;
    r = r < 0 ? 0 : (r > maxv ? maxv : r);
    *p = static_cast<T>(r);
  }

  // Adds `count` Gaussian line profiles (peak `amp_dn` each, of the continuous profile) centred
  // on mus[0..count), integrated over each pixel, into column c; shot noise is drawn once on
  // their sum when `shot` > 0. Used with count > 1 for the sub-exposures of motion blur.
  template <class T>
  void draw_profiles(cv::Mat& img, int c, const double* mus, int count, double sigma, double amp_dn,
                     double shot, const std::int8_t*& nz) const {
    if (!(amp_dn > 0.0)) return;
    double lo_mu = 1e300, hi_mu = -1e300;
    for (int k = 0; k < count; ++k) {
      if (!std::isfinite(mus[k])) return;
      lo_mu = std::min(lo_mu, mus[k]);
      hi_mu = std::max(hi_mu, mus[k]);
    }
    const int r0 = std::max(0, static_cast<int>(std::floor(lo_mu - kProfileHalfWidth * sigma)));
    const int r1 = std::min(H - 1, static_cast<int>(std::ceil(hi_mu + kProfileHalfWidth * sigma)));
    if (r0 > r1) return;
    constexpr int kMaxSpan = 512;
    if (r1 - r0 + 1 > kMaxSpan) {  // a stripe smeared over hundreds of rows: draw one by one
      for (int k = 0; k < count; ++k) draw_profiles<T>(img, c, mus + k, 1, sigma, amp_dn, shot, nz);
      return;
    }
    double buf[kMaxSpan];
    const int n = r1 - r0 + 1;
    std::fill(buf, buf + n, 0.0);
    const double scale = amp_dn * sigma * std::sqrt(kTwoPi);
    const double inv = 1.0 / sigma;
    for (int k = 0; k < count; ++k) {
      const int a = std::max(r0, static_cast<int>(std::floor(mus[k] - kProfileHalfWidth * sigma)));
      const int b = std::min(r1, static_cast<int>(std::ceil(mus[k] + kProfileHalfWidth * sigma)));
      double lo = phi_at((a - 0.5 - mus[k]) * inv);
      for (int r = a; r <= b; ++r) {
        const double hi = phi_at((r + 0.5 - mus[k]) * inv);
        buf[r - r0] += scale * (hi - lo);
        lo = hi;
      }
    }
    for (int i = 0; i < n; ++i) {
      double v = buf[i];
      if (!(v > 0.05)) continue;
      if (shot > 0.0) {
        if (nz >= noise.data() + noise.size()) nz = noise.data();  // wrap: never read past the table
        v += std::sqrt(shot * v * max_dn) * (*nz++) * (1.0 / 16.0);
      }
      add(img.ptr<T>(r0 + i) + c, v, max_dn);
    }
  }

  template <class T>
  void render(double t, cv::Mat& img, FrameTruth& tr) const {
    const std::int64_t stamp = static_cast<std::int64_t>(std::llround(t * 1e9));
    detail::Rng rng(detail::hash_keys(seed, static_cast<std::uint64_t>(stamp), 0x4652414dULL));
    const auto& adv = sc.adverse;

    // Geometry: mid-exposure (truth), and the ends of the exposure for motion blur.
    const StripState st = state_at(t);
    StripeGeometry g;
    solve_stripe(st, g);
    fill_truth(t, st, g, tr);
    const bool blur = adv.motion_blur.enabled;
    const int samples = blur ? adv.motion_blur.samples : 1;
    StripeGeometry g0, g1;
    if (blur) {
      const double half = adv.motion_blur.exposure_us * 0.5e-6;
      // The ends of the exposure on every 8th column: the stripe moves by a few pixels at most
      // during an exposure, and its change is smooth across columns.
      solve_stripe(state_at(t - half), g0, kBlurColumnStep);
      solve_stripe(state_at(t + half), g1, kBlurColumnStep);
      interpolate_rows(g, g0);
      interpolate_rows(g, g1);
    }

    // Background: stray light and sensor noise from the precomputed tables.
    const int n = W * H;
    const int gain_q = ambient_on ? static_cast<int>(std::lround(ambient_gain(t) * 128.0)) : 0;
    const std::size_t off = noise_on ? static_cast<std::size_t>(rng.next() % noise_extra) : 0;
    T* out = img.ptr<T>(0);
    if constexpr (sizeof(T) == 1) {
      if (noise_on) {
        detail::background_u8(out, amb8.data(), sig8.data(), noise.data() + off, n, black_dn, gain_q);
      } else if (ambient_on) {
        detail::ambient_u8(out, amb8.data(), n, black_dn, gain_q);
      } else {
        std::memset(out, black_dn, static_cast<std::size_t>(n));
      }
    } else {
      if (noise_on) {
        detail::background_u16(out, amb16.data(), sig16.data(), noise.data() + off, n, black_dn,
                               gain_q, max_dn);
      } else if (ambient_on) {
        detail::ambient_u16(out, amb16.data(), n, black_dn, gain_q, max_dn);
      } else {
        std::fill(out, out + n, static_cast<T>(black_dn));
      }
    }

    // Light of the stripe per column.
    const double peak = sc.laser.peak * (adv.saturation.enabled ? adv.saturation.gain : 1.0) * max_dn;
    const double shot = noise_on ? adv.noise.shot : 0.0;
    const std::int8_t* nz = noise.data() + static_cast<std::size_t>(rng.next() % noise_extra);
    const double sigma = sc.laser.stripe_sigma_px;
    const auto& hz = adv.haze;
    tr.laser_factor.assign(W, 0.0f);  // no stripe: no light (columns without a solution)
    std::vector<double> amp(W, 0.0);
    std::vector<double> amp_clear(W, 0.0);  // before the haze's attenuation
    std::vector<double> cl(W, 0.0);
    const double refl_step = sc.laser.reflectance_length_mm;
    for (int c = 0; c < W; ++c) {
      if (!std::isfinite(g.row[c])) continue;
      const double x = g.x[c];
      double reflectance;
      if (g.on_strip[c]) {
        double sigma_s = st.s_m - (sc.installation.laser_plane.y0_mm + g.z[c] * tan_a) / 1000.0;
        reflectance = sc.laser.strip_reflectance *
               std::max(0.0, 1.0 + sc.laser.reflectance_variation *
                                       refl((x - st.x_left) / refl_step, sigma_s * 1000.0 / refl_step));
      } else {
        reflectance = sc.laser.roll_path_reflectance * std::max(0.0, 1.0 + 0.12 * roll_refl((x + 5000.0) / 40.0));
      }
      double factor = adv.laser_degradation.enabled ? degradation_at(x) : 1.0;
      amp_clear[c] = peak * reflectance * factor;
      if (hz.enabled) {
        cl[c] = cloud(x, t);
        factor *= 1.0 - hz.attenuation * cl[c];
      }
      tr.laser_factor[c] = static_cast<float>(factor);
      amp[c] = peak * reflectance * factor;
    }

    // The stripe (sub-exposures when blurred: quadratic through start, middle and end rows).
    for (int c = 0; c < W; ++c) {
      if (!(amp[c] > 0.0)) continue;
      if (samples == 1) {
        draw_profiles<T>(img, c, &g.row[c], 1, sigma, amp[c], shot, nz);
        continue;
      }
      const double ra = g0.row[c], rm = g.row[c], rb = g1.row[c];
      const bool smooth = std::isfinite(ra) && std::isfinite(rb) && g0.on_strip[c] == g.on_strip[c] &&
                          g1.on_strip[c] == g.on_strip[c];
      double mus[64];
      for (int k = 0; k < samples; ++k) {
        const double tau = -1.0 + (2.0 * k + 1.0) / samples;  // in (-1, 1)
        mus[k] = smooth ? rm + 0.5 * tau * (rb - ra) + 0.5 * tau * tau * (ra - 2.0 * rm + rb) : rm;
      }
      draw_profiles<T>(img, c, mus, samples, sigma, amp[c] / samples, shot, nz);
    }

    // Specular secondary stripes: fainter displaced copies on the strip.
    if (adv.specular.enabled) {
      for (std::size_t k = 0; k < specs.size(); ++k) {
        const Spec& e = specs[k];
        const double centre = (e.centre + 0.05 * std::sin(kTwoPi * t / (4.0 + k) + e.wobble)) * W;
        const double half = 0.5 * e.span * W;
        const int c0 = std::max(0, static_cast<int>(centre - half));
        const int c1 = std::min(W - 1, static_cast<int>(centre + half));
        for (int c = c0; c <= c1; ++c) {
          if (!g.on_strip[c] || !(amp[c] > 0.0)) continue;
          const double w = std::sin(kPi * (c - (centre - half)) / (2.0 * half));
          const double mu = g.row[c] + e.offset_px * (1.0 + 0.25 * std::sin(kTwoPi * c / W * 1.7 + e.wobble));
          draw_profiles<T>(img, c, &mu, 1, sigma * 1.6, amp[c] * e.intensity * w * w, shot, nz);
        }
      }
    }

    // Haze glow: light scattered around the stripe inside the clouds.
    if (hz.enabled && hz.glow > 0.0) {
      const int gr = static_cast<int>(glow_kernel.size() / 2);
      for (int c = 0; c < W; ++c) {
        const double a = hz.glow * cl[c] * amp_clear[c];
        if (!(a >= 0.5) || !std::isfinite(g.row[c])) continue;
        const int rc = static_cast<int>(std::lround(g.row[c]));
        const int r0 = std::max(0, rc - gr), r1 = std::min(H - 1, rc + gr);
        for (int r = r0; r <= r1; ++r) add(img.ptr<T>(r) + c, a * glow_kernel[r - rc + gr], max_dn);
      }
    }

    // Bright spots (scale) and streaks (sparks).
    if (adv.spots.enabled) {
      const auto& sp = adv.spots;
      const int count = rng.poisson(sp.spots_per_frame);
      for (int k = 0; k < count; ++k) {
        const double cx = rng.uniform(0.0, W - 1.0), cy = rng.uniform(0.0, H - 1.0);
        const double rad = sp.spot_radius_px * rng.uniform(0.5, 1.5);
        const double a = sp.intensity * rng.uniform(0.3, 1.0) * max_dn;
        const int ext = static_cast<int>(std::ceil(3.0 * rad));
        for (int r = std::max(0, static_cast<int>(cy) - ext); r <= std::min(H - 1, static_cast<int>(cy) + ext); ++r) {
          T* row = img.ptr<T>(r);
          for (int c = std::max(0, static_cast<int>(cx) - ext); c <= std::min(W - 1, static_cast<int>(cx) + ext); ++c) {
            const double d2 = ((c - cx) * (c - cx) + (r - cy) * (r - cy)) / (rad * rad);
            if (d2 < 9.0) add(row + c, a * std::exp(-0.5 * d2), max_dn);
          }
        }
      }
      const int streaks = rng.poisson(sp.streaks_per_frame);
      for (int k = 0; k < streaks; ++k) {
        const double x0 = rng.uniform(0.0, W - 1.0), y0 = rng.uniform(0.0, H - 1.0);
        const double ang = rng.uniform(0.0, kTwoPi);
        const double len = sp.streak_length_px * rng.uniform(0.5, 1.5);
        const double a = sp.intensity * rng.uniform(0.4, 1.0) * max_dn;
        const double dx = std::cos(ang), dy = std::sin(ang);
        // A spark trail: bright head fading along the trail, about 1.5 px wide.
        for (double l = 0.0; l <= len; l += 0.5) {
          const double px = x0 + dx * l, py = y0 + dy * l;
          const double fade = 0.25 + 0.75 * (l / len);
          // Bilinear splat of the trail point (about 1.4 px wide after the 0.5 px steps).
          const int ic = static_cast<int>(std::floor(px)), ir = static_cast<int>(std::floor(py));
          const double fx = px - ic, fy = py - ir;
          const double v = 0.6 * a * fade;
          const double w[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
          for (int q = 0; q < 4; ++q) {
            const int r = ir + q / 2, c = ic + q % 2;
            if (r < 0 || r >= H || c < 0 || c >= W) continue;
            add(img.ptr<T>(r) + c, v * w[q], max_dn);
          }
        }
      }
    }

    if (adv.stray.enabled) draw_stray<T>(stamp, img, g, amp, peak, nz, shot);
  }

  // Stray light shaped like the stripe (adverse.stray), from a random stream of its own.
  template <class T>
  void draw_stray(std::int64_t stamp, cv::Mat& img, const StripeGeometry& g,
                  const std::vector<double>& amp, double peak, const std::int8_t*& nz, double shot) const {
    const auto& y = sc.adverse.stray;
    detail::Rng rng(detail::hash_keys(seed, static_cast<std::uint64_t>(stamp), 0x5354524159ULL));
    int first = -1, last = -1;
    for (int c = 0; c < W; ++c) {
      if (!g.on_strip[c] || !std::isfinite(g.row[c])) continue;
      if (first < 0) first = c;
      last = c;
    }
    if (first < 0) return;
    // "As bright as the stripe": the nominal stripe peak on the strip, at most a little above
    // full scale (a thin line saturates over a pixel or two, not over the stripe's width).
    const double ref = std::min(peak * sc.laser.strip_reflectance, 1.1 * max_dn);
    auto column_in = [&](int c) { return c >= first && c <= last && g.on_strip[c] && std::isfinite(g.row[c]); };
    const int lines = rng.poisson(y.lines_per_frame);
    for (int k = 0; k < lines; ++k) {
      const double len = y.line_length_px * rng.uniform(0.4, 1.6);
      const int c0 = static_cast<int>(rng.uniform(first - 0.5 * len, last));
      const double offset = rng.uniform(y.line_offset_min_px, y.line_offset_max_px);
      const double sign = rng.uniform() < y.line_above_fraction ? -1.0 : 1.0;
      const double slope = std::tan(rng.uniform(-y.line_slant_deg, y.line_slant_deg) * kPi / 180.0);
      const double a = y.line_brightness * rng.uniform(0.8, 1.2) * ref;
      const double sigma = y.line_sigma_px * rng.uniform(0.8, 1.25);
      const bool dashed = rng.uniform() < y.line_dash_fraction;
      const int dash = static_cast<int>(rng.uniform(4.0, 14.0));
      const int c1 = c0 + static_cast<int>(len);
      // Parallel to the stripe where the segment starts: its row follows the stripe's rows
      // shifted by the offset (and tilted by the slant).
      for (int c = std::max(c0, 0); c <= std::min(c1, W - 1); ++c) {
        if (!column_in(c)) continue;
        if (dashed && ((c - c0) / dash) % 2 == 1) continue;
        const double mu = g.row[c] + sign * offset + slope * (c - c0);
        const double taper = std::min(1.0, 0.25 + 0.75 * std::min(c - c0, c1 - c) / 6.0);
        draw_profiles<T>(img, c, &mu, 1, sigma, a * taper, shot, nz);
      }
    }
    const int specs_n = rng.poisson(y.specular_per_frame);
    for (int k = 0; k < specs_n; ++k) {
      const double len = std::max(8.0, y.specular_span * W * rng.uniform(0.4, 1.6));
      const double cc = rng.uniform(first, last);
      const double offset = rng.uniform(y.specular_offset_min_px, y.specular_offset_max_px);
      const double sign = rng.uniform() < 0.3 ? -1.0 : 1.0;  // mostly below the stripe
      const double rel = y.specular_brightness * rng.uniform(0.7, 1.25);
      const double sigma = sc.laser.stripe_sigma_px * rng.uniform(1.0, 2.0);
      const double wobble = rng.uniform(0.0, kTwoPi);
      const int c0 = static_cast<int>(cc - 0.5 * len), c1 = static_cast<int>(cc + 0.5 * len);
      for (int c = std::max(c0, 0); c <= std::min(c1, W - 1); ++c) {
        if (!column_in(c) || !(amp[c] > 0.0)) continue;
        const double u = static_cast<double>(c - c0) / std::max(1, c1 - c0);
        const double env = std::min(1.0, std::min(u, 1.0 - u) / 0.1);  // fade in and out over 10 %
        const double mu = g.row[c] + sign * offset * (1.0 + 0.15 * std::sin(kTwoPi * u + wobble));
        draw_profiles<T>(img, c, &mu, 1, sigma, amp[c] * rel * env, shot, nz);
      }
    }
    const int blobs = rng.poisson(y.blobs_per_frame);
    for (int k = 0; k < blobs; ++k) {
      const int cx = static_cast<int>(rng.uniform(first, last));
      const double rad = y.blob_radius_px * rng.uniform(0.5, 1.5);
      const double dy = rng.uniform(-y.blob_reach_px, y.blob_reach_px);
      const double a = y.blob_brightness * rng.uniform(0.6, 1.2) * ref;
      if (!column_in(cx)) continue;
      const double cy = g.row[cx] + dy;
      const int ext = static_cast<int>(std::ceil(3.0 * rad));
      for (int r = std::max(0, static_cast<int>(cy) - ext); r <= std::min(H - 1, static_cast<int>(cy) + ext); ++r) {
        T* row = img.ptr<T>(r);
        for (int c = std::max(0, cx - ext); c <= std::min(W - 1, cx + ext); ++c) {
          const double d2 = ((c - cx) * (c - cx) + (r - cy) * (r - cy)) / (rad * rad);
          if (d2 < 9.0) add(row + c, a * std::exp(-0.5 * d2), max_dn);
        }
      }
    }
  }

  IntervalTruth interval(double s0, double s1, int index) const {
    IntervalTruth it;
    it.index = index;
    it.s0_m = s0;
    it.s1_m = s1;
    const int n = sc.strip.fibres;
    it.fibre_x_mm.resize(n);
    it.length_m.resize(n);
    it.iunits.resize(n);
    it.target_iunits.resize(n);
    const double flat = s1 - s0;
    for (int j = 0; j < n; ++j) {
      const double u = surface.fibre_u_mm(j);
      it.fibre_x_mm[j] = u - sc.strip.width_mm / 2.0;
      it.length_m[j] = surface.fibre_length_m(u, s0, s1, sc.integration.sample_mm);
      it.iunits[j] = (it.length_m[j] - flat) / flat * 1e5;
      it.target_iunits[j] = surface.target_iunits(u);
    }
    return it;
  }
};

StripEmulator::StripEmulator(const Scenario& scenario, std::uint64_t seed) {
  if (auto why = scenario.validate()) throw std::invalid_argument("scenario: " + *why);
  impl_ = std::make_unique<Impl>(scenario, seed);
}
StripEmulator::~StripEmulator() = default;
StripEmulator::StripEmulator(StripEmulator&&) noexcept = default;
StripEmulator& StripEmulator::operator=(StripEmulator&&) noexcept = default;

const Scenario& StripEmulator::scenario() const { return impl_->sc; }
std::uint64_t StripEmulator::seed() const { return impl_->seed; }
const geometry::CameraModel& StripEmulator::camera() const { return impl_->cam; }
const SurfaceModel& StripEmulator::surface() const { return impl_->surface; }
int StripEmulator::image_type() const { return impl_->cv_type; }
int StripEmulator::max_value() const { return impl_->max_dn; }

EmulatedFrame StripEmulator::render_at(double time_s) const {
  EmulatedFrame f;
  render_into(time_s, f.image, f.truth);
  return f;
}

void StripEmulator::render_into(double time_s, cv::Mat& image, FrameTruth& truth) const {
  const Impl& m = *impl_;
  if (image.rows != m.H || image.cols != m.W || image.type() != m.cv_type || !image.isContinuous()) {
    image.create(m.H, m.W, m.cv_type);
  }
  if (m.cv_type == CV_8UC1) {
    m.render<std::uint8_t>(time_s, image, truth);
  } else {
    m.render<std::uint16_t>(time_s, image, truth);
  }
}

FrameTruth StripEmulator::truth_at(double time_s) const {
  FrameTruth tr;
  const StripState st = impl_->state_at(time_s);
  StripeGeometry g;
  impl_->solve_stripe(st, g);
  impl_->fill_truth(time_s, st, g, tr);
  tr.laser_factor.assign(impl_->W, 0.0f);
  for (int c = 0; c < impl_->W; ++c) {
    if (!std::isfinite(g.x[c])) continue;
    double f = impl_->sc.adverse.laser_degradation.enabled ? impl_->degradation_at(g.x[c]) : 1.0;
    if (impl_->sc.adverse.haze.enabled) f *= 1.0 - impl_->sc.adverse.haze.attenuation * impl_->cloud(g.x[c], time_s);
    tr.laser_factor[c] = static_cast<float>(f);
  }
  return tr;
}

SpeedReading StripEmulator::velocimeter_at(double time_s) const { return impl_->velo.at(time_s); }
double StripEmulator::true_speed_mps(double time_s) const { return impl_->speed.speed_mps(time_s); }
double StripEmulator::s_m(double time_s) const {
  return impl_->speed.distance_m(time_s) - impl_->sc.strip.head_gap_m;
}
bool StripEmulator::strip_present_at(double time_s) const {
  const double s = s_m(time_s);
  return s >= 0.0 && s <= impl_->sc.strip.length_m;
}

int StripEmulator::interval_count() const {
  const auto& g = impl_->sc.integration;
  const double l = impl_->sc.strip.length_m;
  if (g.length_m > l) return 0;
  return static_cast<int>(std::floor((l - g.length_m) / g.step_m + 1e-9)) + 1;
}

std::pair<double, double> StripEmulator::interval_bounds(int k) const {
  const auto& g = impl_->sc.integration;
  return {k * g.step_m, k * g.step_m + g.length_m};
}

int StripEmulator::intervals_completed_by(double time_s) const {
  const auto& g = impl_->sc.integration;
  const double s = s_m(time_s);
  if (s < g.length_m) return 0;
  const int k = static_cast<int>(std::floor((s - g.length_m) / g.step_m + 1e-12)) + 1;
  return std::min(k, interval_count());
}

IntervalTruth StripEmulator::interval_truth(int k) const {
  const auto [s0, s1] = interval_bounds(k);
  return impl_->interval(s0, s1, k);
}

IntervalTruth StripEmulator::interval_truth(double s0_m, double s1_m) const {
  return impl_->interval(s0_m, s1_m, -1);
}

double StripEmulator::next_frame_time_s(double time_s) const {
  const auto& c = impl_->sc.camera;
  double rate = c.frame_rate_hz;
  if (c.frames_per_m > 0.0) {
    rate = std::clamp(true_speed_mps(time_s) * c.frames_per_m, c.min_fps, c.max_fps);
  }
  return time_s + 1.0 / rate;
}

}  // namespace flatsight::sim
