#include "flatsight/flatness/integration.hpp"

#include "profile/coverage.hpp"
#include "profile/ends.hpp"
#include "profile/eq9.hpp"
#include "profile/false_points.hpp"
#include "profile/iunits.hpp"
#include "profile/rigid_motion.hpp"
#include "profile/rows.hpp"
#include "profile/state.hpp"
#include "profile/waves.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace flatsight::flatness {

namespace {

bool fail(std::string* error, const char* what) {
  if (error != nullptr) *error = what;
  return false;
}

bool finite_positive(double v) { return std::isfinite(v) && v > 0.0; }

constexpr double kMinAdvanceM = 1e-9;  // below this the strip has not moved (standstill)
// Positions are sums of many small steps: a frame this close to an interval end reaches it.
constexpr double kReachM = 1e-9;
// An end of a loss this close to the start of the next interval of the grid keeps the grid, m.
constexpr double kAnchorSnapM = 1e-6;

}  // namespace

bool IntegrationParams::validate(std::string* error) const {
  if (fibre_count < 1 || fibre_count > 1024) return fail(error, "fibre_count: expected 1..1024");
  if (!(interval_m > 0.0 && interval_m <= 1000.0)) return fail(error, "interval_m: expected (0, 1000] m");
  if (!(overlap >= 0.0 && overlap <= 0.95)) return fail(error, "overlap: expected a fraction in [0, 0.95]");
  if (reference != ReferenceFibre::kShortest && reference != ReferenceFibre::kCentre &&
      reference != ReferenceFibre::kMean)
    return fail(error, "reference: expected shortest, centre or mean");
  if (!finite_positive(max_gap_m)) return fail(error, "max_gap_m: expected a finite value > 0 m");
  if (!(min_coverage >= 0.0 && min_coverage <= 1.0)) return fail(error, "min_coverage: expected [0, 1]");
  if (!(min_valid_fibre_fraction >= 0.0 && min_valid_fibre_fraction <= 1.0))
    return fail(error, "min_valid_fibre_fraction: expected [0, 1]");
  if (speed_wait_ns < 0) return fail(error, "speed_wait_ns: expected >= 0");
  if (max_speed_age_ns <= 0) return fail(error, "max_speed_age_ns: expected > 0");
  if (!finite_positive(max_speed_mps)) return fail(error, "max_speed_mps: expected a finite value > 0");
  if (!(wave_floor_mm >= 0.0) || !std::isfinite(wave_floor_mm))
    return fail(error, "wave_floor_mm: expected a finite value >= 0");
  if (max_frames_per_interval < 4) return fail(error, "max_frames_per_interval: expected >= 4");
  if (!(std::fabs(laser_tan) <= 10.0)) return fail(error, "laser_tan: expected a finite value in [-10, 10]");
  if (!(trace_despike_mm >= 0.0) || !std::isfinite(trace_despike_mm))
    return fail(error, "trace_despike_mm: expected a finite value >= 0");
  if (rigid_min_fibres < 2) return fail(error, "rigid_min_fibres: expected an integer >= 2");
  if (!(rigid_match_mm > 0.0) || !std::isfinite(rigid_match_mm))
    return fail(error, "rigid_match_mm: expected a finite value > 0");
  if (!(rigid_max_mm > 0.0) || !std::isfinite(rigid_max_mm))
    return fail(error, "rigid_max_mm: expected a finite value > 0");
  if (!(rigid_gate > 0.0 && rigid_gate <= 1.0)) return fail(error, "rigid_gate: expected (0, 1]");
  return shape.validate(error);
}

// ---------------------------------------------------------------------------------------------
// compute_profile

namespace {

// The body of compute_profile, inlined into each of its builds below: the passes in order, over
// one explicit state (profile/state.hpp; docs/flatness.md has the table of the passes).
template <bool kWide>
[[gnu::always_inline]] inline void profile_body(const FrameWindow& window, std::uint32_t interval,
                                                double a, double b, const IntegrationParams& params,
                                                ProfileScratch& scratch, FlatnessProfile& out) {
  profile::ProfileState st{window,
                           static_cast<std::size_t>(std::max(window.fibre_count, 0)),
                           window.frames.size(),
                           a,
                           b,
                           b - a,
                           0.0,
                           0,
                           params,
                           scratch,
                           out};
  if (!profile::start_profile(st, interval)) return;          // rows.hpp
  profile::remove_rigid_motion<kWide>(st);                     // rigid_motion.hpp
  profile::leave_out_false_points<kWide>(st);                  // false_points.hpp
  if (!profile::common_material(st)) return;                   // ends.hpp
  profile::interval_coverage(st);                              // coverage.hpp
  profile::fibre_lengths<kWide>(st);                           // eq9.hpp
  profile::waves<kWide>(st);                                   // waves.hpp
  profile::iunits(st);                                         // iunits.hpp
  profile::fibre_positions(st);                                // iunits.hpp
  profile::shape_and_usability(st);                            // iunits.hpp
}

// Two builds of the same code: `flatten` inlines every helper above into each, and the second is
// compiled for x86-64-v3 (AVX2: four fibres per instruction in the per-row loops instead of two).
// They give the same bits: every loop computes each fibre alone, in the same order of operations,
// and there is no FMA contraction (-ffp-contract=off, libs/flatness/CMakeLists.txt).
[[gnu::flatten]] void compute_profile_baseline(const FrameWindow& window, std::uint32_t interval,
                                               double a, double b, const IntegrationParams& params,
                                               ProfileScratch& scratch, FlatnessProfile& out) {
  profile_body<false>(window, interval, a, b, params, scratch, out);
}

#if defined(__x86_64__)
[[gnu::flatten, gnu::target("arch=x86-64-v3")]] void compute_profile_x86_64_v3(
    const FrameWindow& window, std::uint32_t interval, double a, double b,
    const IntegrationParams& params, ProfileScratch& scratch, FlatnessProfile& out) {
  profile_body<true>(window, interval, a, b, params, scratch, out);
}
#endif

}  // namespace

bool x86_64_v3_supported() noexcept {
#if defined(__x86_64__)
  static const bool supported = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("x86-64-v3") != 0;
  }();
  return supported;
#else
  return false;
#endif
}

bool compute_profile_build(ProfileBuild build, const FrameWindow& window, std::uint32_t interval,
                           double start_m, double end_m, const IntegrationParams& params,
                           ProfileScratch& scratch, FlatnessProfile& out) {
  switch (build) {
    case ProfileBuild::kBaseline:
      compute_profile_baseline(window, interval, start_m, end_m, params, scratch, out);
      return true;
    case ProfileBuild::kX86_64_v3:
#if defined(__x86_64__)
      if (!x86_64_v3_supported()) return false;
      compute_profile_x86_64_v3(window, interval, start_m, end_m, params, scratch, out);
      return true;
#else
      return false;
#endif
  }
  return false;
}

void compute_profile(const FrameWindow& window, std::uint32_t interval, double start_m,
                     double end_m, const IntegrationParams& params, ProfileScratch& scratch,
                     FlatnessProfile& out) {
#if defined(__x86_64__)
  if (x86_64_v3_supported()) {
    compute_profile_x86_64_v3(window, interval, start_m, end_m, params, scratch, out);
    return;
  }
#endif
  compute_profile_baseline(window, interval, start_m, end_m, params, scratch, out);
}

// ---------------------------------------------------------------------------------------------
// FlatnessIntegrator

FlatnessIntegrator::FlatnessIntegrator(const IntegrationParams& params) : params_(params) {
  std::string error;
  if (!params_.validate(&error)) throw std::invalid_argument("flatness integration: " + error);
  n_ = params_.fibre_count;
  step_m_ = params_.interval_m * (1.0 - params_.overlap);
}

void FlatnessIntegrator::begin_strip(std::string strip_id) {
  strip_id_ = std::move(strip_id);
  started_ = true;
  pending_.clear();
  free_slots_.clear();
  pending_heights_.clear();
  pending_valid_.clear();
  pending_x_.clear();
  records_.clear();
  heights_.clear();
  valid_.clear();
  xs_.clear();
  has_x_ = false;
  trimmed_ = false;
  have_frame_ = false;
  have_prev_ = false;
  last_s_m_ = 0.0;
  carry_ = FrameRecord{};
  still_ = FrameRecord{};
  next_interval_ = 0;
  grid_origin_m_ = 0.0;
  grid_origin_interval_ = 0;
  anchor_pending_ = false;
  last_end_m_ = 0.0;
  in_hole_run_ = false;
  done_.clear();
  frames_accepted_ = 0;
  frames_rejected_total_ = 0;
  speed_rejected_total_ = 0;
}

void FlatnessIntegrator::add_speed(std::int64_t stamp_ns, double speed_mps) noexcept {
  if (have_speed_stamp_ && last_speed_stamp_ns_ - stamp_ns > kSpeedClockJumpNs) {
    // Far behind the last sample: the source runs on another clock now (restarted on another
    // machine, a recording played again). Its old samples are of no use; the new ones are taken.
    carry_.flags |= quality_flags::kTimeBackwards;
    speeds_.clear();
    have_speed_stamp_ = false;
    ++speed_clock_resets_;
  }
  if (have_speed_stamp_ && stamp_ns <= last_speed_stamp_ns_) {
    carry_.flags |= quality_flags::kTimeBackwards;
    ++carry_.speed_rejected;
    ++speed_rejected_total_;
    return;
  }
  if (!std::isfinite(speed_mps) || speed_mps > params_.max_speed_mps) {
    carry_.flags |= quality_flags::kSpeedMissing;
    ++carry_.speed_rejected;
    ++speed_rejected_total_;
    return;
  }
  if (speed_mps < 0.0) {
    carry_.flags |= quality_flags::kSpeedNonPositive;
    ++carry_.speed_rejected;
    ++speed_rejected_total_;
    return;
  }
  have_speed_stamp_ = true;
  last_speed_stamp_ns_ = stamp_ns;
  speeds_.push_back(Speed{stamp_ns, speed_mps});
  if (started_) resolve_pending(false);
  // Between strips (or with no frames waiting) keep only what a frame could still use: samples
  // within the hold age and the wait of the newest, and never more than a bounded number.
  const std::int64_t horizon = stamp_ns - 2 * params_.max_speed_age_ns - params_.speed_wait_ns;
  while (speeds_.size() > 1 && (speeds_.size() > 100000 ||
                                (pending_.empty() && speeds_[1].stamp_ns <= horizon)))
    speeds_.pop_front();
}

FrameStatus FlatnessIntegrator::add_frame(std::uint64_t seq, std::int64_t stamp_ns,
                                          std::span<const double> heights_mm,
                                          std::span<const std::uint8_t> valid,
                                          std::span<const float> fibre_x_mm) noexcept {
  if (!started_) return FrameStatus::kNotStarted;
  const std::size_t n = static_cast<std::size_t>(n_);
  if (heights_mm.size() != n || valid.size() != n || (!fibre_x_mm.empty() && fibre_x_mm.size() != n)) {
    ++carry_.frames_rejected;
    ++frames_rejected_total_;
    return FrameStatus::kRejectedSize;
  }
  if (have_frame_ && stamp_ns <= last_stamp_ns_) {
    carry_.flags |= quality_flags::kTimeBackwards;
    ++carry_.frames_rejected;
    ++frames_rejected_total_;
    return FrameStatus::kRejectedStamp;
  }
  if (have_frame_ && seq > last_seq_ + 1) {
    const std::uint64_t missing = seq - last_seq_ - 1;
    carry_.flags |= quality_flags::kFrameGap;
    carry_.frames_missing += static_cast<std::uint32_t>(std::min<std::uint64_t>(missing, 0xffffffffU));
    frames_missing_all_ += missing;
  } else if (have_frame_ && seq <= last_seq_) {
    // Numbered again from below with a later stamp: the source restarted. How many frames it did
    // not take meanwhile is unknown; the time between the two frames makes the hole.
    carry_.flags |= quality_flags::kFrameGap;
    ++source_restarts_;
  }
  have_frame_ = true;
  last_seq_ = seq;
  last_stamp_ns_ = stamp_ns;

  std::size_t slot;
  if (!free_slots_.empty()) {
    slot = free_slots_.back();
    free_slots_.pop_back();
  } else {
    slot = pending_heights_.size() / n;
    pending_heights_.resize(pending_heights_.size() + n);
    pending_valid_.resize(pending_valid_.size() + n);
    pending_x_.resize(pending_x_.size() + n);
  }
  std::copy(heights_mm.begin(), heights_mm.end(), pending_heights_.begin() + static_cast<std::ptrdiff_t>(slot * n));
  for (std::size_t j = 0; j < n; ++j) {
    const double h = heights_mm[j];
    pending_valid_[slot * n + j] = (valid[j] != 0 && std::isfinite(h)) ? 1 : 0;
  }
  if (!fibre_x_mm.empty()) {
    std::copy(fibre_x_mm.begin(), fibre_x_mm.end(), pending_x_.begin() + static_cast<std::ptrdiff_t>(slot * n));
  } else {
    std::fill_n(pending_x_.begin() + static_cast<std::ptrdiff_t>(slot * n), n, 0.0F);
  }
  Pending p;
  p.seq = seq;
  p.stamp_ns = stamp_ns;
  p.slot = slot;
  p.has_x = !fibre_x_mm.empty();
  p.rec = carry_;
  carry_ = FrameRecord{};
  pending_.push_back(p);
  // Bound the wait even if frame stamps crawl: never hold more than a second's worth of frames.
  resolve_pending(pending_.size() > 1000);
  return FrameStatus::kAccepted;
}

void FlatnessIntegrator::end_strip() noexcept {
  if (!started_) return;
  resolve_pending(true);
  complete_intervals(true);  // an interval whose end the strip's tail left in rows without data
  started_ = false;
}

bool FlatnessIntegrator::pop_profile(FlatnessProfile& out) noexcept {
  if (done_.empty()) return false;
  out = std::move(done_.front());
  done_.pop_front();
  return true;
}

bool FlatnessIntegrator::speed_at(std::int64_t t, bool force, double* v, bool* missing) const noexcept {
  *missing = false;
  *v = 0.0;
  // First sample at or after t, and the one before it.
  auto it = std::lower_bound(speeds_.begin(), speeds_.end(), t,
                             [](const Speed& sp, std::int64_t x) { return sp.stamp_ns < x; });
  const bool has_b = it != speeds_.end();
  const bool has_a = it != speeds_.begin();
  const std::int64_t age = params_.max_speed_age_ns;
  if (has_b) {
    const Speed& sb = *it;
    if (sb.stamp_ns == t) {
      *v = sb.speed_mps;
      return true;
    }
    if (has_a) {
      const Speed& sa = *(it - 1);
      const std::int64_t da = t - sa.stamp_ns;
      const std::int64_t db = sb.stamp_ns - t;
      if (da <= age && db <= age) {
        const double x = static_cast<double>(da) / static_cast<double>(sb.stamp_ns - sa.stamp_ns);
        *v = sa.speed_mps + x * (sb.speed_mps - sa.speed_mps);
        return true;
      }
      if (da <= age) {
        *v = sa.speed_mps;
        return true;
      }
      if (db <= age) {
        *v = sb.speed_mps;
        return true;
      }
      *missing = true;
      return true;
    }
    if (sb.stamp_ns - t <= age) {
      *v = sb.speed_mps;
      return true;
    }
    *missing = true;
    return true;
  }
  // No sample after t yet: wait (in frame time) for one, then hold the last.
  if (!force && last_stamp_ns_ - t < params_.speed_wait_ns) return false;
  if (has_a && t - (it - 1)->stamp_ns <= age) {
    *v = (it - 1)->speed_mps;
    return true;
  }
  *missing = true;
  return true;
}

void FlatnessIntegrator::resolve_pending(bool force) noexcept {
  while (!pending_.empty()) {
    const Pending& p = pending_.front();
    double v = 0.0;
    bool missing = false;
    if (!speed_at(p.stamp_ns, force, &v, &missing)) break;
    integrate_frame(p, v, missing);
    free_slots_.push_back(p.slot);
    pending_.pop_front();
  }
  // Speed samples older than the one bracketing the oldest frame still to integrate are done with.
  const std::int64_t keep_from = pending_.empty() ? last_stamp_ns_ : pending_.front().stamp_ns;
  while (speeds_.size() > 1 && speeds_[1].stamp_ns <= keep_from) speeds_.pop_front();
}

void FlatnessIntegrator::integrate_frame(const Pending& p, double v, bool missing) noexcept {
  const std::size_t n = static_cast<std::size_t>(n_);
  FrameRecord rec = p.rec;
  rec.stamp_ns = p.stamp_ns;
  rec.speed_missing = missing;
  if (missing) rec.flags |= quality_flags::kSpeedMissing;
  // Without a speed the strip is taken to keep the last known one, so that the position (and the
  // interval boundaries) stay the best estimate; the stretch is still left out (a hole).
  const double v_use = missing ? (have_prev_ ? prev_speed_mps_ : 0.0) : v;
  rec.speed_mps = v_use;
  if (!missing && v == 0.0) {
    rec.flags |= quality_flags::kSpeedNonPositive;
    ++rec.speed_zero;
  }
  double s = 0.0;
  if (have_prev_) {
    const double dt = static_cast<double>(p.stamp_ns - prev_stamp_ns_) * 1e-9;
    const double ds = 0.5 * (prev_speed_mps_ + v_use) * dt;
    s = prev_s_m_ + ds;
    if (!(ds > kMinAdvanceM)) {
      // The strip has not moved: keep the time and speed (for the next trapezoid), drop the
      // heights, and pass the frame's faults on to the next record.
      still_.flags |= rec.flags;
      still_.frames_missing += rec.frames_missing;
      still_.frames_rejected += rec.frames_rejected;
      still_.frames_standstill += rec.frames_standstill + 1;
      still_.speed_rejected += rec.speed_rejected;
      still_.speed_zero += rec.speed_zero;
      still_.speed_missing = still_.speed_missing || missing;
      prev_stamp_ns_ = p.stamp_ns;
      prev_speed_mps_ = v_use;
      prev_missing_ = prev_missing_ || missing;
      return;
    }
    rec.hole_before = missing || prev_missing_ || ds > params_.max_gap_m || still_.speed_missing;
    // Frames farther apart than a bridgeable gap: frames were lost (the camera or a service down)
    // even when the numbering does not show it.
    if (ds > params_.max_gap_m) rec.flags |= quality_flags::kFrameGap;
    if (rec.hole_before) {
      ++holes_all_;
      hole_m_all_ += ds;
      if (!in_hole_run_) hole_run_from_m_ = prev_s_m_;
      in_hole_run_ = true;
      hole_run_to_m_ = s;
    } else if (in_hole_run_) {
      // The first stretch measured after a loss: a loss of at least an interval starts the grid
      // of intervals again where the measurement resumed (see IntegrationParams::realign_after_loss).
      in_hole_run_ = false;
      if (params_.realign_after_loss && hole_run_to_m_ - hole_run_from_m_ >= params_.interval_m) {
        anchor_pending_ = true;
        anchor_m_ = hole_run_to_m_;
      }
    }
  }
  // Faults carried over from dropped standstill frames.
  rec.flags |= still_.flags;
  rec.frames_missing += still_.frames_missing;
  rec.frames_rejected += still_.frames_rejected;
  rec.frames_standstill += still_.frames_standstill;
  rec.speed_rejected += still_.speed_rejected;
  rec.speed_zero += still_.speed_zero;
  rec.speed_missing = rec.speed_missing || still_.speed_missing;
  still_ = FrameRecord{};
  rec.s_m = s;

  have_prev_ = true;
  prev_stamp_ns_ = p.stamp_ns;
  prev_speed_mps_ = v_use;
  prev_missing_ = missing;
  prev_s_m_ = s;
  last_s_m_ = s;

  if (p.has_x && !has_x_ && records_.empty()) has_x_ = true;
  records_.push_back(rec);
  const auto off = static_cast<std::ptrdiff_t>(p.slot * n);
  heights_.insert(heights_.end(), pending_heights_.begin() + off, pending_heights_.begin() + off + static_cast<std::ptrdiff_t>(n));
  valid_.insert(valid_.end(), pending_valid_.begin() + off, pending_valid_.begin() + off + static_cast<std::ptrdiff_t>(n));
  xs_.insert(xs_.end(), pending_x_.begin() + off, pending_x_.begin() + off + static_cast<std::ptrdiff_t>(n));
  ++frames_accepted_;
  complete_intervals();
  trim();
}

void FlatnessIntegrator::complete_intervals(bool strip_end) noexcept {
  const std::size_t n = static_cast<std::size_t>(n_);
  while (!records_.empty()) {
    const double a = interval_start(next_interval_);
    double b = a + params_.interval_m;
    if (anchor_pending_) {
      if (a + kAnchorSnapM < anchor_m_) {
        b = std::min(b, anchor_m_);  // began in the loss (it is longer than L): ends where it ends
      } else {
        // Every interval that began in the loss is out: the next begins where it ended, unless the
        // grid's own start is there (within kAnchorSnapM) or an interval already reached past it.
        anchor_pending_ = false;
        if (a - anchor_m_ > kAnchorSnapM && last_end_m_ <= anchor_m_ + kAnchorSnapM) {
          grid_origin_m_ = anchor_m_;
          grid_origin_interval_ = next_interval_;
          continue;
        }
      }
    }
    // The material at b must have passed the line on every fibre (see laser_tan).
    const double k_tan = params_.laser_tan * 1e-3;
    auto passed = [&](std::size_t row) {
      return records_[row].s_m - profile::material_lag_m(&heights_[row * n], &valid_[row * n], n, k_tan) >= b - kReachM;
    };
    if (!passed(records_.size() - 1)) break;
    auto by_s = [](const FrameRecord& r, double x) { return r.s_m < x; };
    // Last record with s <= a, first with s >= b.
    auto ub = std::upper_bound(records_.begin(), records_.end(), a,
                               [](double x, const FrameRecord& r) { return x < r.s_m; });
    const std::size_t lo = ub == records_.begin() ? 0 : static_cast<std::size_t>(ub - records_.begin()) - 1;
    std::size_t hi = static_cast<std::size_t>(
        std::lower_bound(records_.begin(), records_.end(), b - kReachM, by_s) - records_.begin());
    while (hi + 1 < records_.size() && !passed(hi)) ++hi;
    // The interval's end inside a loss of every fibre (rows fed while the strip is away): wait
    // for valid data past it (then the loss is bridged like any other) or for the strip's end
    // (then it is the strip's tail).
    auto any_valid = [&](std::size_t row) { return profile::row_has_data(&valid_[row * n], n); };
    bool tail = false;
    if (!any_valid(hi)) {
      std::size_t k = hi;
      while (k + 1 < records_.size() && !(any_valid(k) && passed(k))) ++k;
      if (any_valid(k) && passed(k)) {
        hi = k;
      } else if (strip_end) {
        hi = records_.size() - 1;
        tail = true;
      } else {
        break;
      }
    }
    const std::size_t cnt = hi - lo + 1;
    FrameWindow w;
    w.frames = std::span<const FrameRecord>(records_.data() + lo, cnt);
    w.heights_mm = std::span<const double>(heights_.data() + lo * n, cnt * n);
    w.valid = std::span<const std::uint8_t>(valid_.data() + lo * n, cnt * n);
    if (has_x_) w.fibre_x_mm = std::span<const float>(xs_.data() + lo * n, cnt * n);
    w.fibre_count = n_;
    w.strip_start = lo == 0 && !trimmed_;
    w.strip_end = tail;
    done_.emplace_back();
    FlatnessProfile& prof = done_.back();
    compute_profile(w, next_interval_, a, b, params_, scratch_, prof);
    prof.strip_id = strip_id_;
    last_end_m_ = b;
    ++next_interval_;
  }
}

void FlatnessIntegrator::trim() noexcept {
  const std::size_t n = static_cast<std::size_t>(n_);
  const double a = interval_start(next_interval_);
  // Keep from the last record with s <= a (the next interval's first stretch starts there).
  auto ub = std::upper_bound(records_.begin(), records_.end(), a,
                             [](double x, const FrameRecord& r) { return x < r.s_m; });
  std::size_t drop = ub == records_.begin() ? 0 : static_cast<std::size_t>(ub - records_.begin()) - 1;
  // Memory bound at very low speed: never keep more than the configured frames; the interval that
  // loses its head then has less coverage (and says so).
  const std::size_t cap = static_cast<std::size_t>(params_.max_frames_per_interval);
  if (records_.size() > cap) drop = std::max(drop, records_.size() - cap);
  if (drop == 0 || (drop < 64 && records_.size() < cap)) return;
  if (drop > 0) trimmed_ = true;
  records_.erase(records_.begin(), records_.begin() + static_cast<std::ptrdiff_t>(drop));
  heights_.erase(heights_.begin(), heights_.begin() + static_cast<std::ptrdiff_t>(drop * n));
  valid_.erase(valid_.begin(), valid_.begin() + static_cast<std::ptrdiff_t>(drop * n));
  xs_.erase(xs_.begin(), xs_.begin() + static_cast<std::ptrdiff_t>(drop * n));
}

}  // namespace flatsight::flatness
