#pragma once
/// Interframe processing: fibre lengths by eq. (9) over integration intervals, I-units by eq. (1),
/// steepness by eq. (2), and the streaming integrator the integration service and the offline
/// `flatsight flatness` verb share (same calls in the same order give bit-identical profiles).
///
/// Along the strip. The position of frame i is s_i = s_(i-1) + (v_(i-1) + v_i) / 2 * (t_i - t_(i-1))
/// (m, s_0 = 0 at the first frame of the strip), with v the measured speed interpolated linearly
/// at the frame times. Interval k covers [k * step, k * step + L], L = `interval_m`,
/// step = L * (1 - `overlap`) (the paper's Fig. 4: overlap 0.5 gives i1, i1', i2, i2', ...), and is
/// complete, and computed at once, when the first frame with s >= its end arrives. After a loss
/// of an interval or more the grid starts again where the measurement resumed
/// (`IntegrationParams::realign_after_loss`).
///
/// Eq. (9). For fibre j the length over [a, b] is the sum over consecutive valid samples p, q of
/// sqrt((h_q - h_p)^2 + (s_q - s_p)^2) (h in m), each chord clipped to [a, b] in proportion
/// (the surface between two frames is taken straight, which is what eq. (9) assumes); the excess
/// over the flat length is accumulated separately, so that I-units keep full precision.
///
/// Missing data, never hidden:
///  - a fibre invalid in some frames is bridged by the chord between its valid samples (linear
///    interpolation) when the bridged stretch is at most `max_gap_m`; at the ends of the data it is
///    held flat over at most `max_gap_m`; longer: the fibre is invalid for that interval. At the
///    strip's head each fibre's trace starts where its own first sample lit the strip: the
///    profile's `start_m` is the latest of those starts (the material every fibre was measured
///    on), and `coverage` drops by the difference; likewise `end_m` at the tail, for an interval
///    whose end lies in rows without data when the strip ends (one whose end lies in a loss of
///    every fibre waits for valid data past it, and is then bridged);
///  - a stretch between two frames that cannot be trusted (longer than `max_gap_m`, e.g. after a
///    gap in the frame sequence, or without a usable speed) is a "hole": it is left out of every
///    fibre alike, so that I-units stay comparable, and `coverage` drops;
///  - a profile whose coverage is below `min_coverage` or whose valid fibres are fewer than
///    `min_valid_fibre_fraction` of N is published with `usable = false` and kIntervalInvalid.
///
/// Speed. A sample that is not finite, is negative, exceeds `max_speed_mps` or whose stamp is not
/// after the previous sample's is rejected (counted, flagged). A frame waits for the first speed
/// sample at or after its stamp (to interpolate) until a frame `speed_wait_ns` later arrives; it
/// then holds the last sample if that is at most `max_speed_age_ns` old, and otherwise has no
/// speed: the stretch next to it is a hole, and the strip position advances with the held speed.
/// Profiles depend only on the sequence of calls; the service gets the offline result as long as
/// each speed sample reaches it within `speed_wait_ns` (frame time) of the frames it brackets.
///
/// Frames. A frame whose stamp is not after the previous frame's is rejected (kTimeBackwards);
/// a jump in `seq` counts the missing frames (kFrameGap); a frame at which the strip has not moved
/// (zero speed) is dropped (counted), so that vertical motion at standstill adds no length.
/// A `seq` at or below the previous one with a later stamp is a new session of the frame source
/// (the acquisition restarted and numbers from 0 again): counted (`source_restarts`), flagged
/// kFrameGap, and the numbering goes on from it. A stretch between two frames longer than
/// `max_gap_m` (the camera or the chain stopped delivering for a while, whatever the numbering
/// says) is a hole flagged kFrameGap too: no profile spanning a loss of frames is published
/// without a flag.

#include <cstdint>
#include <deque>
#include <span>
#include <string>
#include <vector>

#include "flatsight/flatness/profile.hpp"
#include "flatsight/flatness/shape.hpp"

namespace flatsight::flatness {

/// Parameters of the integration. Defaults suit a hot or cold strip mill at 40 fps.
struct IntegrationParams {
  /// Number of fibres N in every frame. 1..1024.
  int fibre_count = 200;
  /// Integration interval length L, m. The shortest strip wave of interest (about 0.5 m) should
  /// fit several times; profiles every 2 m are what a flatness controller uses. (0, 1000].
  double interval_m = 2.0;
  /// Overlap of consecutive intervals as a fraction of L: 0 none, 0.5 the paper's Fig. 4. [0, 0.95].
  double overlap = 0.0;
  /// The reference fibre of eq. (1). Default the mean (see docs/flatness.md: zero-mean profiles as
  /// a shapemeter roll gives, and the least noisy reference; "shortest" is biased by noise).
  ReferenceFibre reference = ReferenceFibre::kMean;
  /// Longest stretch along the strip bridged by interpolation, m (fibre gaps, frame gaps). Must
  /// exceed the frame spacing v / fps (8.3 cm at 200 m/min and 40 fps); 0.15 m allows 360 m/min
  /// at 40 fps while a gap is still short against the shortest waves (0.5 m). > 0.
  double max_gap_m = 0.15;
  /// Lowest integrated fraction of the interval for a usable profile. [0, 1].
  double min_coverage = 0.9;
  /// Lowest fraction of valid fibres for a usable profile. [0, 1].
  double min_valid_fibre_fraction = 0.9;
  /// How long (frame time) a frame waits for a later speed sample before holding the last one, ns.
  std::int64_t speed_wait_ns = 100'000'000;
  /// Oldest speed sample that may be held, ns; older: no speed (hole, kSpeedMissing). > 0.
  std::int64_t max_speed_age_ns = 500'000'000;
  /// Highest plausible strip speed, m/s; above: rejected. > 0.
  double max_speed_mps = 40.0;
  /// Below this RMS of a fibre's detrended height trace, mm, the fibre has no wave (steepness 0).
  double wave_floor_mm = 0.02;
  /// Most frames kept for one interval (protects memory at very low speed). >= 4.
  int max_frames_per_interval = 20000;
  /// Tangent of the laser plane's tilt from the vertical (the calibration's laser_plane.angle_deg;
  /// tan 45 = 1 for the paper's layout). The point the line lights at height z lies z * laser_tan
  /// further along the travel than the line's foot, so the material it shows is that much behind
  /// s: eq. (9)'s chords and the interval ends are taken between material positions
  /// s - z * laser_tan. 0: a vertical plane (no correction). At 400 I-units on a 1.85 m wave the
  /// correction is about 20 I-units at 45 degrees. [-10, 10].
  double laser_tan = 0.0;
  /// A fibre sample farther than this (mm) from the mean of its neighbours in time -- and more
  /// than 1.5 times their difference, so that no wave is cut -- is a false stripe point: left out
  /// of the interval and bridged (counted in quality.points_despiked). In the first and last
  /// frame of a window (one neighbour in it): twice this from the line through the next two
  /// frames inward, and more than 3 times their difference. 0: off. >= 0.
  double trace_despike_mm = 3.0;
  /// After a loss at least `interval_m` long (holes in a row: a service or the camera down, the
  /// speed lost), the intervals start again where the measurement resumed instead of keeping the
  /// grid of k * step: the interval that began before the end of the loss ends there (it lies
  /// wholly in the loss: coverage 0, kIntervalInvalid, shorter than `interval_m`, its `end_m`
  /// says so), and the next one begins at the first measured frame after the loss. So the first
  /// usable profile after a loss comes one interval of strip after the measurement resumed, not
  /// up to two (the interval the loss ended in could not be usable). false: the grid is kept
  /// and the interval the loss ended in is published with the coverage it has.
  bool realign_after_loss = true;
  /// Removal of the rigid vertical motion of the whole strip (flutter, bounce), which eq. (9)
  /// would otherwise fold into every fibre's length through its cross term with the waves (see
  /// docs/flatness.md). Per interval: flat fibres all carry the same height trace, the rigid
  /// motion. The longest run of at least `rigid_min_fibres` neighbouring fibres whose traces agree
  /// within `rigid_match_mm` (RMS of their difference) is taken as flat, provided its trace varies
  /// less than `rigid_gate` times the 90th percentile of the fibres' (a strip waving everywhere
  /// alike, such as a herringbone, has no flat part and is left as it is); its mean trace is
  /// subtracted from every fibre.
  bool rigid_motion_compensation = true;
  int rigid_min_fibres = 10;        ///< >= 2
  double rigid_match_mm = 0.1;      ///< > 0
  double rigid_gate = 0.25;         ///< (0, 1]
  double rigid_max_mm = 1.0;        ///< largest RMS of a rigid motion, mm; > 0
  /// The shape analysis of each profile.
  ShapeParams shape;

  bool validate(std::string* error) const;
};

/// One accepted frame as kept for integration (what `compute_profile` needs besides heights).
struct FrameRecord {
  std::int64_t stamp_ns = 0;
  double s_m = 0.0;              ///< position along the strip, m from the head
  double speed_mps = 0.0;        ///< speed at the frame time (0 if none)
  bool speed_missing = false;    ///< no usable speed at this frame
  bool hole_before = false;      ///< the stretch from the previous record is not integrated
  std::uint32_t flags = 0;       ///< quality bits raised since the previous record
  std::uint32_t frames_missing = 0;
  std::uint32_t frames_rejected = 0;
  std::uint32_t frames_standstill = 0;
  std::uint32_t speed_rejected = 0;
  std::uint32_t speed_zero = 0;
};

/// The frames around one interval: records sorted by s, with row-major fibre data
/// (`heights_mm[i * N + j]`, `valid[...]`, and `fibre_x_mm[...]` or empty).
struct FrameWindow {
  std::span<const FrameRecord> frames;
  std::span<const double> heights_mm;
  std::span<const std::uint8_t> valid;
  std::span<const float> fibre_x_mm;
  int fibre_count = 0;
  /// The first row is the strip's first (its head): no fibre has data before it.
  bool strip_start = false;
  /// The strip has ended inside the window (its tail): no fibre has data after its last sample.
  bool strip_end = false;
};

/// Working memory of `compute_profile`, reused across calls so that it does not allocate.
struct ProfileScratch {
  std::vector<double> excess_m, prev_s, prev_h, sum_h, sum_h2, h0;
  std::vector<double> corrected, trace, trace_var, sorted_var, pair_sum, pair_sum2, elongation;
  std::vector<double> pair_count;
  std::vector<std::uint8_t> trace_ok, despiked;
  std::vector<double> mean_h, hyst, prev_r, prev_s2, zero_at, first_cross, last_cross, state, active,
      crossings;
  std::vector<double> ok_d, interpolated_d, prev_i_d, have_prev_d, valid_row, use, events;
  std::vector<double> count;
  std::vector<std::uint32_t> interpolated;
  std::vector<std::uint8_t> fibre_ok, have_prev, row_full;
  ShapeResult shape;
};

/// Computes the profile of interval [start_m, end_m] from `window` (which must contain the last
/// frame with s <= start_m and the first with s >= end_m when they exist). Pure: same inputs, same
/// output bits. Never throws; after the first call with a given N it does not allocate.
void compute_profile(const FrameWindow& window, std::uint32_t interval, double start_m,
                     double end_m, const IntegrationParams& params, ProfileScratch& scratch,
                     FlatnessProfile& out);

/// The builds of `compute_profile`: the same code compiled for the x86-64 baseline (SSE2) and for
/// x86-64-v3 (AVX2), which `compute_profile` uses when the processor has it. Both give the same
/// output bits, so a recording replayed on any machine gives the live run's profiles.
enum class ProfileBuild : std::uint8_t { kBaseline, kX86_64_v3 };

/// True when this processor runs the x86-64-v3 build (the one `compute_profile` then uses).
bool x86_64_v3_supported() noexcept;

/// `compute_profile` through one given build (for tests and benchmarks that compare them). Returns
/// false, leaving `out` alone, when this processor cannot run that build.
bool compute_profile_build(ProfileBuild build, const FrameWindow& window, std::uint32_t interval,
                           double start_m, double end_m, const IntegrationParams& params,
                           ProfileScratch& scratch, FlatnessProfile& out);

/// What `add_frame` did with a frame.
enum class FrameStatus : std::uint8_t {
  kAccepted,         ///< kept (possibly waiting for speed)
  kRejectedStamp,    ///< stamp not after the previous frame's: dropped, counted
  kRejectedSize,     ///< wrong number of fibres: dropped, counted
  kNotStarted,       ///< `begin_strip` was not called
};

/// The streaming integrator: feed speed samples and per-frame fibre heights, take profiles as
/// intervals complete. Not thread-safe (one worker owns it). Per-frame calls never throw.
class FlatnessIntegrator {
 public:
  /// Throws std::invalid_argument (message from `validate`) if `params` are invalid: this is
  /// start-up code; validate first to report configuration errors your own way.
  explicit FlatnessIntegrator(const IntegrationParams& params);

  const IntegrationParams& params() const { return params_; }

  /// Starts a new strip: forgets all frames, speed samples and pending profiles; s = 0 at the
  /// next accepted frame; intervals count from 0.
  void begin_strip(std::string strip_id);

  /// A speed reading at `stamp_ns` (same clock as the frames). Not finite, negative, above
  /// `max_speed_mps` or not after the previous sample: rejected and counted. More than
  /// kSpeedClockJumpNs before the previous sample: the source is on a new clock (counted in
  /// `speed_clock_resets`, flagged kTimeBackwards); the samples kept are dropped and it is taken. Samples are kept
  /// back to 2 * `max_speed_age_ns` + `speed_wait_ns` before the newest while no frame waits
  /// (so frames lagging the speed by more than that lose their bracketing sample).
  void add_speed(std::int64_t stamp_ns, double speed_mps) noexcept;

  /// One frame's fibre heights (mm) and validity (!= 0 valid); `fibre_x_mm` may be empty.
  /// `seq` is the frame sequence number (gaps are counted as missing frames). May complete
  /// profiles (see `pop_profile`), possibly of earlier frames that were waiting for speed.
  FrameStatus add_frame(std::uint64_t seq, std::int64_t stamp_ns, std::span<const double> heights_mm,
                        std::span<const std::uint8_t> valid,
                        std::span<const float> fibre_x_mm = {}) noexcept;

  /// End of the strip (tail out, or end of a file): frames still waiting for speed are integrated
  /// with the speed they can get. A last interval that is not complete is not published.
  void end_strip() noexcept;

  /// Moves the oldest completed profile into `out`; false if there is none.
  bool pop_profile(FlatnessProfile& out) noexcept;

  /// Counters since construction (every strip): frames absent from the numbering, new sessions
  /// of the frame source, stretches left out (holes) and their length along the strip, m.
  std::uint64_t frames_missing_total() const { return frames_missing_all_; }
  std::uint64_t source_restarts() const { return source_restarts_; }
  std::uint64_t speed_clock_resets() const { return speed_clock_resets_; }
  /// A speed stamp this far behind the previous one is a new clock, not a late sample, ns.
  static constexpr std::int64_t kSpeedClockJumpNs = 1'000'000'000;
  std::uint64_t holes() const { return holes_all_; }
  double hole_m() const { return hole_m_all_; }

  /// Counters since `begin_strip`.
  std::uint64_t frames_accepted() const { return frames_accepted_; }
  std::uint64_t frames_rejected() const { return frames_rejected_total_; }
  std::uint64_t speed_rejected() const { return speed_rejected_total_; }
  std::uint64_t profiles_completed() const { return next_interval_; }
  /// Speed samples kept for interpolation (bounded: see `add_speed`).
  std::size_t speed_samples_kept() const { return speeds_.size(); }
  /// Position of the last integrated frame along the strip, m.
  double position_m() const { return records_.empty() ? last_s_m_ : records_.back().s_m; }

 private:
  struct Pending {
    std::uint64_t seq = 0;
    std::int64_t stamp_ns = 0;
    std::size_t slot = 0;  // row of pending_heights_ / pending_valid_ / pending_x_
    bool has_x = false;
    FrameRecord rec;       // faults counted when the frame arrived
  };
  struct Speed {
    std::int64_t stamp_ns;
    double speed_mps;
  };

  void resolve_pending(bool force) noexcept;
  void integrate_frame(const Pending& p, double speed_mps, bool speed_missing) noexcept;
  void complete_intervals(bool strip_end = false) noexcept;
  void trim() noexcept;
  bool speed_at(std::int64_t stamp_ns, bool force, double* speed_mps, bool* missing) const noexcept;

  IntegrationParams params_;
  int n_ = 0;
  double step_m_ = 0.0;
  std::string strip_id_;
  bool started_ = false;

  // Speed samples, oldest first (trimmed to what pending frames can still need).
  std::deque<Speed> speeds_;
  bool have_speed_stamp_ = false;
  std::int64_t last_speed_stamp_ns_ = 0;

  // Frames waiting for speed: their data lives in pending_* rows.
  std::deque<Pending> pending_;
  std::vector<double> pending_heights_;
  std::vector<std::uint8_t> pending_valid_;
  std::vector<float> pending_x_;
  std::vector<std::size_t> free_slots_;

  // Integrated frames of the open intervals.
  std::vector<FrameRecord> records_;
  std::vector<double> heights_;
  std::vector<std::uint8_t> valid_;
  std::vector<float> xs_;
  bool has_x_ = false;
  bool trimmed_ = false;  // records of this strip were dropped: records_[0] is not its head

  // Sequence and stamp state, and faults waiting for the next record.
  bool have_frame_ = false;
  std::uint64_t last_seq_ = 0;
  std::int64_t last_stamp_ns_ = 0;
  double last_s_m_ = 0.0;
  FrameRecord carry_;  // faults to attach to the next frame added
  FrameRecord still_;  // faults of frames dropped at standstill, for the next record

  // The last integrated (or standstill) frame: start of the next stretch.
  bool have_prev_ = false;
  std::int64_t prev_stamp_ns_ = 0;
  double prev_speed_mps_ = 0.0;
  bool prev_missing_ = false;
  double prev_s_m_ = 0.0;

  std::uint32_t next_interval_ = 0;
  // The grid of intervals: interval k starts at grid_origin_m_ + (k - grid_origin_interval_) * step.
  // A loss of an interval or more moves the origin to where the measurement resumed (anchor_m_,
  // taken once every interval that began before it is out).
  double interval_start(std::uint32_t k) const {
    return grid_origin_m_ + static_cast<double>(k - grid_origin_interval_) * step_m_;
  }
  double grid_origin_m_ = 0.0;
  std::uint32_t grid_origin_interval_ = 0;
  bool anchor_pending_ = false;
  double anchor_m_ = 0.0;
  double last_end_m_ = 0.0;  // end of the last interval completed, m
  // The run of consecutive holes under way (stretches not integrated), from and to, m.
  bool in_hole_run_ = false;
  double hole_run_from_m_ = 0.0, hole_run_to_m_ = 0.0;
  std::deque<FlatnessProfile> done_;
  ProfileScratch scratch_;

  std::uint64_t frames_accepted_ = 0;
  std::uint64_t frames_rejected_total_ = 0;
  std::uint64_t speed_rejected_total_ = 0;
  std::uint64_t frames_missing_all_ = 0;
  std::uint64_t source_restarts_ = 0;
  std::uint64_t speed_clock_resets_ = 0;
  std::uint64_t holes_all_ = 0;
  double hole_m_all_ = 0.0;
};

}  // namespace flatsight::flatness
