#pragma once
/// Interframe processing as the integration service and the offline tools run it: strip head and
/// tail detection, fibres across the tracked strip (libs/flatness sample_fibres), the streaming
/// eq. (9) integrator, and the strip's flatness map and summary at its tail.
///
/// The same calls in the same order give bit-identical profiles, live or replayed.

#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "flatsight/flatness/fibres.hpp"
#include "flatsight/flatness/integration.hpp"
#include "flatsight/flatness/map.hpp"
#include "flatsight/pipeline/frame_processor.hpp"

namespace flatsight::pipeline {

struct StripIntegratorParams {
  flatness::FibreLayoutParams layout;
  flatness::IntegrationParams integration;
  /// Consecutive frames with the strip present (edges at least layout.min_width_mm apart: a
  /// narrower "strip" is a few false points or the last columns of a tail) that make a head. >= 1.
  int head_frames = 3;
  /// ... and whose widths agree within this: a head is seen growing for a few frames (under an
  /// oblique laser its crests are lit only once they are past the line, and fibres placed across
  /// the part seen would measure the wrong material), so the strip begins where its width has
  /// settled. mm, > 0.
  double head_width_tolerance_mm = 10.0;
  /// Consecutive frames without the strip that make a tail (the strip ends). >= 1.
  int tail_frames = 10;
  /// Strip ids are "<prefix>-<n>" (n from 1) unless set_next_strip_id() gave one (from the PLC).
  std::string strip_id_prefix = "strip";
  /// A fibre height farther than this from the median of its 9 neighbours (fibres j-4..j+4) in
  /// the same frame is a false stripe point (a spark, a reflection taken for the stripe) and is
  /// made invalid, to be bridged like any gap. Fibres are a few mm apart, so a real surface
  /// cannot step this much from one to the next. mm; 0 disables.
  double despike_mm = 3.0;
  /// Speed samples kept while no strip is under the laser (fed to the next strip), ns.
  std::int64_t speed_history_ns = 2'000'000'000;
  bool validate(std::string* error) const;
};

/// Strip head in / tail out, with the summary and the map at the tail.
struct StripEventData {
  enum class Kind { kHeadIn, kTailOut };
  Kind kind = Kind::kHeadIn;
  std::string strip_id;
  std::int64_t stamp_ns = 0;
  double length_m = 0.0;        ///< measured length so far (tail: the whole strip)
  double width_mm = 0.0;        ///< mean tracked width
  std::uint32_t intervals = 0;  ///< profiles published for the strip
  bool head_missed = false;     ///< the strip was joined under way (see StripIntegrator::strips_joined)
  double mean_abs_iunits = 0.0; ///< over the valid fibres of every profile
  double max_iunits = 0.0;
  flatness::FlatnessMap map;    ///< the strip's map (tail only)
};

/// True if `id` can name a strip and its directory of files: 1 to 64 characters among letters,
/// digits, '-', '_' and '.', not starting with '.' (so never "..", never a path).
bool valid_strip_id(const std::string& id);

class StripIntegrator {
 public:
  /// Throws std::invalid_argument when params fail validate() (start-up code).
  explicit StripIntegrator(const StripIntegratorParams& params);

  /// The id of the next strip (e.g. the coil number from the PLC); used once. False (and not
  /// taken) when it fails valid_strip_id().
  bool set_next_strip_id(std::string id);
  /// The id set_next_strip_id() gave, until a strip takes it.
  const std::string& next_strip_id() const { return next_id_; }
  /// Numbers the strips without an id from the PLC after `strips_before` earlier ones (the next
  /// is "<prefix>-<strips_before + 1>"): a restarted integration does not reuse the ids, and the
  /// directories, of the strips it measured before.
  void continue_numbering(std::uint64_t strips_before) noexcept { strips_ = strips_before; }
  /// A speed reading; invalid readings are not integrated (counted).
  void add_speed(std::int64_t stamp_ns, double speed_mps, bool valid) noexcept;
  /// One frame's strip profile. May complete profiles and events.
  void add_profile(const StripProfileData& profile) noexcept;
  /// End of input: a strip under way ends (its last incomplete interval is not published).
  void finish(std::int64_t stamp_ns) noexcept;

  bool pop_profile(flatness::FlatnessProfile& out) noexcept;
  bool pop_event(StripEventData& out) noexcept;

  bool strip_active() const { return active_; }
  const std::string& strip_id() const { return strip_id_; }
  std::uint64_t frames() const { return frames_; }
  /// Times a strip's integration started again before its first profile because its width
  /// jumped (what was taken for the head was not the strip; see add_profile).
  std::uint64_t head_restarts() const { return head_restarts_; }
  std::uint64_t speed_invalid() const { return speed_invalid_; }
  /// Fibre heights rejected by the despike test since construction.
  std::uint64_t spikes_rejected() const { return spikes_rejected_; }
  std::uint64_t strips() const { return strips_; }
  /// Strips whose head was not seen: the first frames ever fed showed the strip (the integration
  /// started, or restarted, while a strip was under the laser). Their profiles carry
  /// flatness::quality_flags::kHeadMissed, and their positions count from the first frame.
  std::uint64_t strips_joined() const { return strips_joined_; }
  /// Times the frames came numbered again from below and more than kClockJumpNs back in time: a
  /// frame source on a new clock. The strip under way ended there; the next is joined under way.
  std::uint64_t clock_resets() const { return clock_resets_; }
  /// A frame or speed stamp this far behind the previous one is a new clock, ns: the flatness
  /// integrator's threshold for speed samples, so that both layers agree on what a new clock is.
  static constexpr std::int64_t kClockJumpNs = flatness::FlatnessIntegrator::kSpeedClockJumpNs;
  /// True while the strip being measured is such a strip.
  bool head_missed() const { return active_ && head_missed_; }
  const flatness::FlatnessIntegrator& integrator() const { return integrator_; }

 private:
  struct Sampled {
    std::uint64_t seq = 0;
    std::int64_t stamp_ns = 0;
    std::vector<double> heights;
    std::vector<std::uint8_t> valid;
    std::vector<float> x;
    double width_mm = 0.0;
  };
  void sample(const StripProfileData& profile, bool present, Sampled& out) noexcept;
  void begin(std::int64_t stamp_ns) noexcept;
  void end(std::int64_t stamp_ns) noexcept;
  void feed(const Sampled& s) noexcept;
  void restart_head() noexcept;
  void drain() noexcept;

  StripIntegratorParams params_;
  flatness::FlatnessIntegrator integrator_;
  bool active_ = false;
  std::string strip_id_;
  std::string next_id_;
  std::uint64_t strips_ = 0;
  std::uint64_t frames_ = 0;
  std::uint64_t speed_invalid_ = 0;
  std::uint64_t spikes_rejected_ = 0;
  std::vector<double> window_;
  std::vector<std::uint8_t> keep_;
  int absent_run_ = 0;
  bool seen_absent_ = false;  // a frame without the strip came since construction
  bool head_missed_ = false;  // the active strip began without a frame of roll path before it
  std::uint64_t strips_joined_ = 0;
  std::uint64_t clock_resets_ = 0;
  std::uint64_t last_seq_ = 0;
  std::int64_t last_stamp_ns_ = 0;
  std::deque<Sampled> head_buffer_;
  double head_width_ = 0.0;  // tracked width of the first frame in head_buffer_ (then: the head's)
  std::uint64_t head_restarts_ = 0;
  std::deque<std::pair<std::int64_t, double>> speed_history_;
  Sampled scratch_;
  // Strip summary.
  double width_sum_ = 0.0;
  std::uint64_t width_count_ = 0;
  double abs_sum_ = 0.0;
  std::uint64_t abs_count_ = 0;
  double max_iu_ = 0.0;
  std::uint32_t intervals_ = 0;
  double length_m_ = 0.0;
  flatness::FlatnessMap map_;
  std::deque<flatness::FlatnessProfile> profiles_;
  std::deque<StripEventData> events_;
};

}  // namespace flatsight::pipeline
