// How much of the board's span the extraction follows on the real photo
// ros2_surface_scanner/filtered_charuco_board_laser.png (1200 x 1920, the stripe across it).
// Shared by bench_stripe_stray and the real-photo test.
//
// The span: columns 30-1199, the board's face from the bend of the stripe at the board's left
// edge to the image's right edge (the stripe is visible over all of it, faint and thin across the
// crease near column 612). The reference stripe: per arm of the V (columns 30-612 and 613-1199) a
// quadratic row(column), fitted by least squares to the extraction of this photo checked by eye
// on its overlay, points farther than 2 px dropped and refitted (largest residual 2.1 px, where the
// stripe splits into two thin lines over black squares). A span column is *followed* if a row is
// reported there within 3 px of the reference; a row reported farther off is an off-arm point.
#pragma once

#include <cmath>

#include "flatsight/stripe/result.hpp"

namespace flatsight::stripe {

struct RealSpan {
  int span_columns = 0;
  int followed = 0;
  int off_arm = 0;  ///< reported span columns more than 3 px from the reference
  int outside = 0;  ///< reported columns outside the span (the frame behind the board)
  [[nodiscard]] double fraction() const { return span_columns > 0 ? static_cast<double>(followed) / span_columns : 0.0; }
};

inline double real_photo_reference_row(int c) {
  const double x = c;
  if (c <= 612) return 755.9183631193218 + 0.32450180637741183 * x + 2.523979997483764e-05 * x * x;
  return 1202.856438700895 - 0.41221735263727943 * x + 3.873468400697026e-05 * x * x;
}

inline RealSpan real_photo_span(const ExtractionResult& r) {
  RealSpan s;
  constexpr int kFirst = 30, kLast = 1199;
  for (int c = 0; c < static_cast<int>(r.points.size()); ++c) {
    const bool in = c >= kFirst && c <= kLast;
    s.span_columns += in ? 1 : 0;
    if (r.points[c].state == PointState::kNone) continue;
    if (!in) {
      ++s.outside;
      continue;
    }
    if (std::abs(r.points[c].row - real_photo_reference_row(c)) <= 3.0) {
      ++s.followed;
    } else {
      ++s.off_arm;
    }
  }
  return s;
}

}  // namespace flatsight::stripe
