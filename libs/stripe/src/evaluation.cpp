#include "flatsight/stripe/evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace flatsight::stripe {

void AccuracyStats::add(const std::vector<float>& rows, const std::vector<double>& truth,
                        const std::vector<bool>& visible) {
  const std::size_t n = std::min(rows.size(), truth.size());
  ++frames;
  for (std::size_t c = 0; c < n; ++c) {
    const bool has_truth = std::isfinite(truth[c]);
    const bool vis = has_truth && (visible.empty() || (c < visible.size() && visible[c]));
    const bool has = std::isfinite(rows[c]);
    truth_columns += has_truth ? 1 : 0;
    visible_columns += vis ? 1 : 0;
    reported += has ? 1 : 0;
    if (vis && !has) ++missing;
    if (!has) continue;
    if (!has_truth) {
      ++false_points;
      continue;
    }
    ++compared;
    const double e = std::abs(rows[c] - truth[c]);
    if (e > 1.0) ++over_1px;
    if (e > outlier_px) {
      ++false_points;
      continue;
    }
    sum_sq_inliers += e * e;
    ++inliers;
    max_abs_inlier = std::max(max_abs_inlier, e);
  }
}

void AccuracyStats::add(const ExtractionResult& result, const std::vector<double>& truth,
                        const std::vector<bool>& visible) {
  add(rows_of(result), truth, visible);
  const std::size_t n = std::min(result.points.size(), truth.size());
  for (std::size_t c = 0; c < n; ++c) {
    if (result.points[c].state != PointState::kFilled || !std::isfinite(truth[c])) continue;
    ++bridged;
    if (std::abs(result.points[c].row - truth[c]) > 2.0) ++bridged_over_2px;
  }
}

void AccuracyStats::merge(const AccuracyStats& o) {
  truth_columns += o.truth_columns;
  visible_columns += o.visible_columns;
  reported += o.reported;
  compared += o.compared;
  over_1px += o.over_1px;
  false_points += o.false_points;
  missing += o.missing;
  bridged += o.bridged;
  bridged_over_2px += o.bridged_over_2px;
  frames += o.frames;
  sum_sq_inliers += o.sum_sq_inliers;
  inliers += o.inliers;
  max_abs_inlier = std::max(max_abs_inlier, o.max_abs_inlier);
}

double AccuracyStats::found_fraction() const {
  return visible_columns > 0 ? 1.0 - static_cast<double>(missing) / static_cast<double>(visible_columns) : 1.0;
}

double AccuracyStats::bridged_over_2px_percent() const {
  return bridged > 0 ? 100.0 * static_cast<double>(bridged_over_2px) / static_cast<double>(bridged) : 0.0;
}

double AccuracyStats::rms_px() const { return inliers > 0 ? std::sqrt(sum_sq_inliers / inliers) : 0.0; }

double AccuracyStats::over_1px_percent() const {
  return compared > 0 ? 100.0 * static_cast<double>(over_1px) / static_cast<double>(compared) : 0.0;
}

double AccuracyStats::missing_percent() const {
  return visible_columns > 0 ? 100.0 * static_cast<double>(missing) / static_cast<double>(visible_columns) : 0.0;
}

std::vector<float> rows_of(const ExtractionResult& result) {
  std::vector<float> rows(result.points.size(), std::numeric_limits<float>::quiet_NaN());
  for (std::size_t c = 0; c < rows.size(); ++c)
    if (result.points[c].state != PointState::kNone) rows[c] = result.points[c].row;
  return rows;
}

}  // namespace flatsight::stripe
