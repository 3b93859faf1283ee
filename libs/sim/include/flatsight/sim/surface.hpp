#pragma once
/// The strip surface of the emulator: flatness defects as longitudinal waves per fibre, plus
/// roughness, in strip coordinates.
///
/// Strip coordinates: u_mm across the strip from its left edge (0 .. width_mm), s_m along the
/// strip from its head (metres). The surface height h(u, s) in mm is relative to the strip's
/// nominal top surface (thickness and the rigid motions of the strip are added by the emulator).
/// The waves are lifted by their deepest possible trough (`lift_mm()`), so that the strip rests on
/// the rolls instead of dipping below them.
///
/// Each defect k has a target I-unit distribution I_k(u) across the width (see DefectType) and a
/// wave length lambda_k; its wave is
///   h_k(u, s) = A_k(u) sin(2 pi s / lambda_k + phi_k(u)),   A_k = (lambda_k / pi) sqrt(I_k / 1e5)
/// so that a single wave alone gives I = (pi H / (2 lambda))^2 1e5 with H = 2 A. A and phi are
/// tabulated across the width (0.5 mm steps, linear interpolation), so the surface is continuous
/// across the width and the fibre j (centre u_j = (j + 0.5) width / N) carries exactly the waves
/// sampled there.

#include <cstdint>
#include <vector>

#include "flatsight/sim/scenario.hpp"

namespace flatsight::sim {

/// The surface of one strip. Immutable after construction; methods are const and thread-safe.
class SurfaceModel {
 public:
  /// Builds the wave tables of `scenario.defects` and the roughness tile (random from `seed`).
  SurfaceModel(const Scenario& scenario, std::uint64_t seed);

  /// Height in mm above the nominal top surface at (u_mm, s_m); u is clamped to [0, width].
  double height_mm(double u_mm, double s_m) const;
  /// Height and its derivative along the strip dh/ds in mm per mm (roughness excluded from the
  /// derivative: it only serves the emulator's Newton steps).
  double height_mm(double u_mm, double s_m, double* dh_ds_mm_per_mm) const;

  /// The target I-units of all defects at u_mm (sum over defects; the closed-form value that a
  /// long interval of a single wave approaches).
  double target_iunits(double u_mm) const;

  /// Strip width (mm) and number of fibres.
  double width_mm() const { return width_mm_; }
  int fibres() const { return fibres_; }
  /// Lateral position of fibre j's centre line from the left edge, mm.
  double fibre_u_mm(int j) const { return (j + 0.5) * width_mm_ / fibres_; }

  /// The constant added to every height so that the deepest trough touches the rolls, mm.
  double lift_mm() const { return lift_mm_; }

  /// Length in metres of the fibre at u_mm between s0_m and s1_m (s1 > s0), integrated
  /// numerically along the surface (chord sum at `step_mm`, computed as the excess over the flat
  /// length to keep precision). Roughness and every wave are included.
  double fibre_length_m(double u_mm, double s0_m, double s1_m, double step_mm) const;

 private:
  struct Wave {
    double k_rad_per_m = 0.0;           // 2 pi / lambda
    std::vector<double> amplitude_mm;   // A(u) at u = i * kTableStepMm
    std::vector<double> phase_rad;      // phi(u)
  };
  double roughness_mm(double u_mm, double s_m) const;

  double width_mm_ = 0.0;
  int fibres_ = 0;
  double cross_tilt_mm_ = 0.0;
  double lift_mm_ = 0.0;
  std::vector<Wave> waves_;
  std::vector<double> target_iunits_;   // at u = i * kTableStepMm
  // Roughness: a periodic tile of smoothed random heights, bilinear interpolation.
  int rough_nu_ = 0;
  int rough_ns_ = 0;
  double rough_step_mm_ = 1.0;
  std::vector<float> rough_;
};

}  // namespace flatsight::sim
