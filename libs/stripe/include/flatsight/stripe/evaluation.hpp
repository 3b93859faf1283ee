// Accuracy of extracted rows against ground truth (benchmark, tests, tuning).
#pragma once

#include <vector>

#include "flatsight/stripe/result.hpp"

namespace flatsight::stripe {

/// Accumulated comparison of reported rows with true rows, over any number of frames.
/// A column is *compared* where both a reported and a true row exist; its error is
/// reported - true (px). Columns farther than `outlier_px` from the truth, or reported where
/// there is no truth, are *false points* (a point on something that is not the stripe) and are
/// left out of the RMS, which therefore measures precision on the stripe; they are counted apart.
struct AccuracyStats {
  double outlier_px = 3.0;
  long long truth_columns = 0;     ///< columns with a true row (visible or not)
  long long visible_columns = 0;   ///< columns where the stripe is visible (see add())
  long long reported = 0;          ///< columns with a reported row
  long long compared = 0;          ///< reported columns with a true row
  long long over_1px = 0;          ///< compared columns with |error| > 1 px (false points included)
  long long false_points = 0;      ///< reported with no truth, or |error| > outlier_px
  long long missing = 0;           ///< visible columns without a reported row
  long long bridged = 0;           ///< filled (bridged) columns with a true row (add(result, ...))
  long long bridged_over_2px = 0;  ///< of those, |error| > 2 px
  long long frames = 0;            ///< frames added
  double sum_sq_inliers = 0.0;
  long long inliers = 0;
  double max_abs_inlier = 0.0;

  /// Adds one frame. `rows[c]` is the reported row or NaN; `truth[c]` the true row or NaN;
  /// `visible[c]` (may be empty = wherever truth exists) says whether a stripe can be seen there
  /// (columns in a laser gap have a true row but need not be reported).
  void add(const std::vector<float>& rows, const std::vector<double>& truth,
           const std::vector<bool>& visible = {});
  /// The same from an extraction result: also counts the filled (bridged) columns and how many
  /// of them are more than 2 px off.
  void add(const ExtractionResult& result, const std::vector<double>& truth,
           const std::vector<bool>& visible = {});
  /// Adds another set of counts (combined figures over several conditions).
  void merge(const AccuracyStats& other);
  /// Fraction of the visible columns reported (1 - missing / visible; 1 without visible columns).
  [[nodiscard]] double found_fraction() const;
  /// Percentage of the bridged columns more than 2 px off.
  [[nodiscard]] double bridged_over_2px_percent() const;
  /// RMS error of the inliers (px).
  [[nodiscard]] double rms_px() const;
  /// Percentage of compared columns off by more than 1 px.
  [[nodiscard]] double over_1px_percent() const;
  /// Percentage of visible columns not reported.
  [[nodiscard]] double missing_percent() const;
};

/// Reported rows of a result, NaN where none (for AccuracyStats::add).
std::vector<float> rows_of(const ExtractionResult& result);

}  // namespace flatsight::stripe
