#include "flatsight/pipeline/strip_integrator.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace flatsight::pipeline {

bool StripIntegratorParams::validate(std::string* error) const {
  auto fail = [error](const std::string& m) {
    if (error != nullptr) *error = m;
    return false;
  };
  if (!layout.validate(error)) return false;
  if (!integration.validate(error)) return false;
  if (layout.fibre_count != integration.fibre_count) {
    return fail("fibres: the layout and the integration must use the same number of fibres");
  }
  if (head_frames < 1) return fail("head_frames: expected an integer >= 1");
  if (!(head_width_tolerance_mm > 0.0) || !std::isfinite(head_width_tolerance_mm))
    return fail("head_width_tolerance_mm: expected a number > 0");
  if (tail_frames < 1) return fail("tail_frames: expected an integer >= 1");
  if (strip_id_prefix.empty() || strip_id_prefix.size() > 40) {
    return fail("strip_id_prefix: expected 1 to 40 characters");
  }
  if (speed_history_ns <= 0) return fail("speed_history_ns: expected a positive duration");
  if (!(despike_mm >= 0.0)) return fail("despike_mm: expected a number >= 0");
  return true;
}

namespace {
const StripIntegratorParams& checked(const StripIntegratorParams& p) {
  std::string error;
  if (!p.validate(&error)) throw std::invalid_argument(error);
  return p;
}
}  // namespace

StripIntegrator::StripIntegrator(const StripIntegratorParams& params)
    : params_(checked(params)), integrator_(params.integration) {}

bool valid_strip_id(const std::string& id) {
  if (id.empty() || id.size() > 64 || id[0] == '.') return false;
  for (const char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
                    c == '_' || c == '.';
    if (!ok) return false;
  }
  return true;
}

bool StripIntegrator::set_next_strip_id(std::string id) {
  if (!valid_strip_id(id)) return false;
  next_id_ = std::move(id);
  return true;
}

void StripIntegrator::add_speed(std::int64_t stamp_ns, double speed_mps, bool valid) noexcept {
  if (!valid) {
    ++speed_invalid_;
    return;
  }
  if (active_) {
    integrator_.add_speed(stamp_ns, speed_mps);
    return;
  }
  if (!speed_history_.empty() && speed_history_.back().first - stamp_ns > kClockJumpNs) speed_history_.clear();
  speed_history_.emplace_back(stamp_ns, speed_mps);
  while (!speed_history_.empty() && speed_history_.front().first < stamp_ns - params_.speed_history_ns) {
    speed_history_.pop_front();
  }
}

void StripIntegrator::sample(const StripProfileData& profile, bool present, Sampled& out) noexcept {
  const auto n = static_cast<std::size_t>(params_.layout.fibre_count);
  out.seq = profile.frame_seq;
  out.stamp_ns = profile.stamp_ns;
  out.heights.assign(n, 0.0);
  out.valid.assign(n, 0);
  out.x.assign(n, 0.0f);
  out.width_mm = 0.0;
  if (!present || profile.x_mm.size() != profile.valid.size() || profile.z_mm.size() != profile.valid.size()) {
    return;
  }
  flatness::ColumnProfileView view;
  view.x_mm = profile.x_mm;
  view.z_mm = profile.z_mm;
  view.valid = profile.valid;
  view.left_edge_mm = profile.left_edge_mm;
  view.right_edge_mm = profile.right_edge_mm;
  const auto r = flatness::sample_fibres(view, params_.layout, out.heights, out.valid, out.x);
  if (r.ok) out.width_mm = profile.right_edge_mm - profile.left_edge_mm;
  if (!r.ok || params_.despike_mm <= 0.0) return;
  // Despike against the median of the valid neighbours (the fibre itself included).
  const int count = static_cast<int>(n);
  std::vector<std::uint8_t>& keep = keep_;
  keep.assign(out.valid.begin(), out.valid.end());
  for (int j = 0; j < count; ++j) {
    if (out.valid[static_cast<std::size_t>(j)] == 0) continue;
    window_.clear();
    for (int k = std::max(0, j - 4); k <= std::min(count - 1, j + 4); ++k) {
      if (out.valid[static_cast<std::size_t>(k)] != 0) window_.push_back(out.heights[static_cast<std::size_t>(k)]);
    }
    if (window_.size() < 5) continue;
    auto mid = window_.begin() + static_cast<std::ptrdiff_t>(window_.size() / 2);
    std::nth_element(window_.begin(), mid, window_.end());
    if (std::abs(out.heights[static_cast<std::size_t>(j)] - *mid) > params_.despike_mm) {
      keep[static_cast<std::size_t>(j)] = 0;
      ++spikes_rejected_;
    }
  }
  for (int j = 0; j < count; ++j) {
    if (keep[static_cast<std::size_t>(j)] == 0) out.heights[static_cast<std::size_t>(j)] = 0.0;
  }
  out.valid.swap(keep);
}

void StripIntegrator::begin(std::int64_t stamp_ns) noexcept {
  ++strips_;
  strip_id_ = !next_id_.empty() ? next_id_ : params_.strip_id_prefix + "-" + std::to_string(strips_);
  next_id_.clear();
  integrator_.begin_strip(strip_id_);
  for (const auto& [t, v] : speed_history_) integrator_.add_speed(t, v);
  speed_history_.clear();
  active_ = true;
  head_missed_ = !seen_absent_;
  if (head_missed_) ++strips_joined_;
  width_sum_ = 0.0;
  width_count_ = 0;
  abs_sum_ = 0.0;
  abs_count_ = 0;
  max_iu_ = 0.0;
  intervals_ = 0;
  length_m_ = 0.0;
  map_ = flatness::FlatnessMap{};
  map_.strip_id = strip_id_;
  map_.fibre_count = params_.layout.fibre_count;
  StripEventData e;
  e.kind = StripEventData::Kind::kHeadIn;
  e.strip_id = strip_id_;
  e.stamp_ns = stamp_ns;
  e.head_missed = head_missed_;
  events_.push_back(std::move(e));
}

void StripIntegrator::restart_head() noexcept {
  integrator_.begin_strip(strip_id_);
  width_sum_ = 0.0;
  width_count_ = 0;
  length_m_ = 0.0;
}

void StripIntegrator::feed(const Sampled& s) noexcept {
  integrator_.add_frame(s.seq, s.stamp_ns, s.heights, s.valid, s.x);
  if (s.width_mm > 0.0) {
    width_sum_ += s.width_mm;
    ++width_count_;
  }
  drain();
}

void StripIntegrator::drain() noexcept {
  flatness::FlatnessProfile p;
  while (integrator_.pop_profile(p)) {
    if (head_missed_) p.quality.flags |= flatness::quality_flags::kHeadMissed;
    ++intervals_;
    for (std::size_t j = 0; j < p.iunits.size(); ++j) {
      if (j < p.fibre_valid.size() && p.fibre_valid[j] != 0 && std::isfinite(p.iunits[j])) {
        abs_sum_ += std::abs(p.iunits[j]);
        ++abs_count_;
      }
    }
    if (p.quality.usable) max_iu_ = std::max(max_iu_, p.max_iunits);
    flatness::append_to_map(p, map_);
    profiles_.push_back(std::move(p));
  }
  length_m_ = std::max(length_m_, integrator_.position_m());
}

void StripIntegrator::end(std::int64_t stamp_ns) noexcept {
  integrator_.end_strip();
  drain();
  active_ = false;
  StripEventData e;
  e.kind = StripEventData::Kind::kTailOut;
  e.strip_id = strip_id_;
  e.stamp_ns = stamp_ns;
  e.length_m = length_m_;
  e.width_mm = width_count_ > 0 ? width_sum_ / static_cast<double>(width_count_) : 0.0;
  e.intervals = intervals_;
  e.mean_abs_iunits = abs_count_ > 0 ? abs_sum_ / static_cast<double>(abs_count_) : 0.0;
  e.max_iunits = max_iu_;
  e.head_missed = head_missed_;
  e.map = std::move(map_);
  map_ = flatness::FlatnessMap{};
  events_.push_back(std::move(e));
}

void StripIntegrator::add_profile(const StripProfileData& profile) noexcept {
  ++frames_;
  // Numbered again from below and far back in time: the frame source is on a new clock (it was
  // restarted on another machine, a recording is played again). Nothing can be integrated across
  // that: the strip under way ends at its last frame, and the next is joined under way.
  if (frames_ > 1 && profile.frame_seq <= last_seq_ && last_stamp_ns_ - profile.stamp_ns > kClockJumpNs) {
    ++clock_resets_;
    if (active_) end(last_stamp_ns_);
    head_buffer_.clear();
    absent_run_ = 0;
    seen_absent_ = false;
  }
  last_seq_ = profile.frame_seq;
  last_stamp_ns_ = profile.stamp_ns;
  // Narrower than the narrowest strip the fibres accept, it is not a strip (a few false points
  // between the roll-path limits, or the last columns of a passing tail).
  const bool present = profile.strip_present &&
                       profile.right_edge_mm - profile.left_edge_mm >= params_.layout.min_width_mm;
  absent_run_ = present ? 0 : absent_run_ + 1;
  if (!present) seen_absent_ = true;
  if (!active_) {
    if (!present) {
      head_buffer_.clear();
      return;
    }
    // A head whose width still changes (against the first frame of the run) starts again from
    // this frame.
    const double width = profile.right_edge_mm - profile.left_edge_mm;
    if (head_buffer_.empty() || std::fabs(width - head_width_) > params_.head_width_tolerance_mm) {
      head_buffer_.clear();
      head_width_ = width;
    }
    Sampled s;
    sample(profile, true, s);
    head_buffer_.push_back(std::move(s));
    if (static_cast<int>(head_buffer_.size()) >= params_.head_frames) {
      begin(head_buffer_.front().stamp_ns);
      for (const auto& b : head_buffer_) feed(b);
      head_buffer_.clear();
    }
    return;
  }
  // A strip's width does not change by a tenth along it: before its first profile, a present
  // frame that much wider or narrower than the head shows that the "head" was something else (the
  // roll path's stripe taken for product where its stripe is broken, before the real head came).
  // The strip's integration starts again from this frame, under the same id; its head-in event,
  // already out, keeps the first head's stamp.
  constexpr double kHeadRestartWidthFraction = 0.1;
  if (present && intervals_ == 0 &&
      std::fabs((profile.right_edge_mm - profile.left_edge_mm) - head_width_) >
          kHeadRestartWidthFraction * head_width_) {
    restart_head();
    head_width_ = profile.right_edge_mm - profile.left_edge_mm;
    ++head_restarts_;
  }
  // A frame without the strip inside a strip is fed with every fibre invalid: the integrator
  // bridges short losses and flags long ones.
  sample(profile, present, scratch_);
  feed(scratch_);
  if (absent_run_ >= params_.tail_frames) end(profile.stamp_ns);
}

void StripIntegrator::finish(std::int64_t stamp_ns) noexcept {
  head_buffer_.clear();
  if (active_) end(stamp_ns);
}

bool StripIntegrator::pop_profile(flatness::FlatnessProfile& out) noexcept {
  if (profiles_.empty()) return false;
  out = std::move(profiles_.front());
  profiles_.pop_front();
  return true;
}

bool StripIntegrator::pop_event(StripEventData& out) noexcept {
  if (events_.empty()) return false;
  out = std::move(events_.front());
  events_.pop_front();
  return true;
}

}  // namespace flatsight::pipeline
