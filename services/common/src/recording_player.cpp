#include "flatsight/dds/recording_player.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <exception>

#include <flatsight/idl/FramePubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>

#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/topic_types.hpp"
#include "flatsight/dds/topics.hpp"
#include "flatsight/recording/frame_codec.hpp"

namespace flatsight::dds {

using recording::McapError;
using recording::McapMessageView;
using recording::McapStatus;
using Clock = std::chrono::steady_clock;

namespace {

// Thrown from inside McapReader::for_each_message's callback to leave it at stop(); caught in
// play(). The reader holds nothing that this could leave inconsistent (it is const while reading).
struct StopPlaying {};

constexpr auto kMaxBehind = std::chrono::milliseconds(500);

std::string number_text(double v) {
  std::string s = std::to_string(v);
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

}  // namespace

bool PlaybackSink::on_sample(const std::string&, std::span<const std::uint8_t>) { return true; }

bool PlaybackOptions::validate(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = what;
    return false;
  };
  if (topics.empty()) return fail("playback topics: expected at least one topic, got none");
  for (const auto& t : topics) {
    if (topic_type_of(t) == nullptr) return fail("playback topics: '" + t + "' is not a flatsight topic");
  }
  if (!max && !(rate > 0.0 && std::isfinite(rate))) {
    return fail("playback rate: expected a factor > 0 or 'max', got '" + number_text(rate) + "'");
  }
  if (flow_window < 0) return fail("playback flow_window: expected 0 or more, got " + std::to_string(flow_window));
  if (!(credit_timeout_s > 0.0 && std::isfinite(credit_timeout_s))) {
    return fail("playback credit_timeout_s: expected a time > 0, got '" + number_text(credit_timeout_s) + "'");
  }
  if (source.size() > 64) return fail("playback source: at most 64 characters, got " + std::to_string(source.size()));
  return true;
}

bool parse_playback_rate(const std::string& text, double& rate, bool& max, std::string* error) {
  if (text == "max") {
    max = true;
    return true;
  }
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end == nullptr || *end != '\0' || !(v > 0.0) || !std::isfinite(v)) {
    if (error != nullptr) *error = "expected a rate factor > 0 or 'max', got '" + text + "'";
    return false;
  }
  rate = v;
  max = false;
  return true;
}

// One pass through the file, and what the next pass moves seq and stamp_ns on by.
struct RecordingPlayer::Pass {
  PlaybackSink* sink = nullptr;
  std::uint64_t index = 0;
  bool started = false;
  Clock::time_point wall0;
  std::uint64_t base_publish_ns = 0;
  // Offsets applied in this pass.
  std::uint64_t frame_seq_offset = 0, speed_seq_offset = 0;
  std::int64_t stamp_offset_ns = 0;
  // Spans seen in this pass (as recorded), for the next pass's offsets.
  bool frame_seen = false, speed_seen = false, stamp_seen = false;
  std::uint64_t frame_seq_min = 0, frame_seq_max = 0, speed_seq_min = 0, speed_seq_max = 0;
  std::int64_t stamp_min = 0, stamp_max = 0, frame_stamp_min = 0, frame_stamp_max = 0;
  std::uint64_t frames = 0, samples = 0;
  std::chrono::nanoseconds start_delay{0};

  void see_stamp(std::int64_t stamp) {
    if (!stamp_seen || stamp < stamp_min) stamp_min = stamp;
    if (!stamp_seen || stamp > stamp_max) stamp_max = stamp;
    stamp_seen = true;
    ++samples;
  }
};

RecordingPlayer::RecordingPlayer()
    : frame_(std::make_unique<idl::Frame>()), speed_(std::make_unique<idl::SpeedSample>()) {}
RecordingPlayer::~RecordingPlayer() = default;

const std::string& RecordingPlayer::warning() const { return warning_; }
const std::string& RecordingPlayer::path() const { return path_; }

std::uint64_t RecordingPlayer::message_count(const std::string& topic) const {
  for (std::size_t i = 0; i < options_.topics.size() && i < topic_counts_.size(); ++i) {
    if (options_.topics[i] == topic) return topic_counts_[i];
  }
  return 0;
}

McapStatus RecordingPlayer::open(const std::string& path, const PlaybackOptions& options) {
  opened_ = false;
  path_ = path;
  {
    std::lock_guard lock(mutex_);
    stop_requested_ = false;
  }
  warning_.clear();
  options_ = options;
  channel_topic_.clear();
  topic_counts_.assign(options.topics.size(), 0);
  std::string error;
  if (!options.validate(&error)) return {McapError::invalid_argument, 0, path + ": " + error};

  const McapStatus status = reader_.open(path);
  if (!status.ok() && status.error != McapError::truncated) return status;

  std::uint16_t max_id = 0;
  for (const auto& [id, channel] : reader_.channels()) max_id = std::max(max_id, id);
  channel_topic_.assign(static_cast<std::size_t>(max_id) + 1, 0);
  for (const auto& [id, channel] : reader_.channels()) {
    const auto it = std::find(options.topics.begin(), options.topics.end(), channel.topic);
    if (it == options.topics.end()) continue;
    const std::string what = path + ": channel " + std::to_string(id) + " (" + channel.topic + "): ";
    if (channel.message_encoding != "cdr") {
      return {McapError::unsupported, 0,
              what + "message encoding '" + channel.message_encoding + "', expected 'cdr'"};
    }
    const TopicType* type = topic_type_of(channel.topic);
    const auto schema = reader_.schemas().find(channel.schema_id);
    if (schema == reader_.schemas().end() || schema->second.name != type->type_name) {
      return {McapError::unsupported, 0,
              what + "schema '" + (schema == reader_.schemas().end() ? std::string() : schema->second.name) +
                  "', expected '" + std::string(type->type_name) + "'"};
    }
    const auto index = static_cast<std::size_t>(it - options.topics.begin());
    channel_topic_[id] = static_cast<std::uint16_t>(index + 1);
    const auto n = reader_.counts().channel_message_counts.find(id);
    if (n != reader_.counts().channel_message_counts.end()) topic_counts_[index] += n->second;
  }
  std::uint64_t total = 0;
  for (const auto n : topic_counts_) total += n;
  if (total == 0) {
    std::string names;
    for (const auto& t : options.topics) names += (names.empty() ? "" : ", ") + t;
    return {McapError::invalid_argument, 0,
            path + ": no message on " + names + " (" + std::to_string(reader_.counts().message_count) +
                " messages on other topics)"};
  }
  if (status.error == McapError::truncated) {
    warning_ = status.message + "; playing up to its last complete chunk (" +
               std::to_string(reader_.counts().chunk_count) + " chunks, " + std::to_string(total) +
               " messages of the chosen topics)";
  }
  {
    std::lock_guard lock(mutex_);
    progress_ = {};
    progress_.pass_messages = total;
    progress_.duration_ns = reader_.counts().message_end_time_ns - reader_.counts().message_start_time_ns;
    in_flight_.clear();
  }
  opened_ = true;
  return {};
}

void RecordingPlayer::stop() {
  {
    std::lock_guard lock(mutex_);
    stop_requested_ = true;
  }
  wake_.notify_all();
}

void RecordingPlayer::acknowledge(std::uint64_t frame_seq) {
  {
    std::lock_guard lock(mutex_);
    while (!in_flight_.empty() && in_flight_.front() <= frame_seq) in_flight_.pop_front();
  }
  wake_.notify_all();
}

std::size_t RecordingPlayer::frames_in_flight() const {
  std::lock_guard lock(mutex_);
  return in_flight_.size();
}

PlaybackProgress RecordingPlayer::progress() const {
  std::lock_guard lock(mutex_);
  return progress_;
}

bool RecordingPlayer::wait_for_credit() {
  const auto window = static_cast<std::size_t>(options_.flow_window);
  std::unique_lock lock(mutex_);
  const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(options_.credit_timeout_s));
  const bool got = wake_.wait_until(lock, until, [&] { return stop_requested_ || in_flight_.size() < window; });
  if (stop_requested_) return false;
  if (!got) {
    // The acknowledgement of the oldest frame never came (a frame lost on the way, or one the
    // consumer skipped): counted, and it no longer holds the window.
    ++progress_.credit_timeouts;
    in_flight_.pop_front();
  }
  return true;
}

void RecordingPlayer::deliver(Pass& pass, const McapMessageView& message) {
  {
    std::lock_guard lock(mutex_);
    if (stop_requested_) throw StopPlaying{};
  }
  if (message.channel_id >= channel_topic_.size() || channel_topic_[message.channel_id] == 0) return;
  const std::string& topic = options_.topics[channel_topic_[message.channel_id] - 1u];
  const auto start = reader_.counts().message_start_time_ns;
  const std::uint64_t position = message.log_time_ns > start ? message.log_time_ns - start : 0;

  enum class Kind { kFrame, kSpeed, kOther } kind = Kind::kOther;
  if (topic == kFramesTopic) {
    kind = Kind::kFrame;
    idl::Frame& f = *frame_;
    std::string why;
    bool good = from_cdr<idl::FramePubSubType>(message.data, f);
    if (!good) why = "not a valid Frame sample";
    const std::uint64_t size = good ? static_cast<std::uint64_t>(f.height()) * f.step() : 0;
    if (good && size > idl::FRAME_MAX_BYTES) {
      good = false;
      why = "height * step " + std::to_string(size) + " bytes exceeds FRAME_MAX_BYTES";
    }
    if (good && f.encoding() == idl::FrameEncoding::ZLIB) {
      good = recording::decode_zlib(f.pixels(), static_cast<std::size_t>(size), pixels_, &why);
      if (good) {
        f.pixels().swap(pixels_);
        f.encoding(idl::FrameEncoding::RAW);
      }
    } else if (good && f.pixels().size() != size) {
      good = false;
      why = "RAW pixels of " + std::to_string(f.pixels().size()) + " bytes, height * step is " +
            std::to_string(size);
    }
    if (!good) {
      std::lock_guard lock(mutex_);
      ++progress_.frames_undecodable;
      progress_.position_ns = position;
      progress_.last_error = path_ + ": frame at offset " +
                             std::to_string(message.chunk_offset != 0 ? message.chunk_offset : message.record_offset) +
                             (message.chunk_offset != 0 ? " (chunk)" : "") + ", sequence " +
                             std::to_string(message.sequence) + " skipped: " + why;
      return;
    }
    if (!pass.frame_seen || f.seq() < pass.frame_seq_min) pass.frame_seq_min = f.seq();
    if (!pass.frame_seen || f.seq() > pass.frame_seq_max) pass.frame_seq_max = f.seq();
    if (!pass.frame_seen || f.stamp_ns() < pass.frame_stamp_min) pass.frame_stamp_min = f.stamp_ns();
    if (!pass.frame_seen || f.stamp_ns() > pass.frame_stamp_max) pass.frame_stamp_max = f.stamp_ns();
    pass.frame_seen = true;
    pass.see_stamp(f.stamp_ns());
    ++pass.frames;
    f.seq(f.seq() + pass.frame_seq_offset);
    f.stamp_ns(f.stamp_ns() + pass.stamp_offset_ns);
    if (!options_.source.empty()) f.source(options_.source);
  } else if (topic == kSpeedTopic) {
    kind = Kind::kSpeed;
    idl::SpeedSample& s = *speed_;
    if (!from_cdr<idl::SpeedSamplePubSubType>(message.data, s)) {
      std::lock_guard lock(mutex_);
      ++progress_.samples_undecodable;
      progress_.position_ns = position;
      progress_.last_error = path_ + ": speed sample at offset " +
                             std::to_string(message.chunk_offset != 0 ? message.chunk_offset : message.record_offset) +
                             ", sequence " + std::to_string(message.sequence) + " skipped: not a valid SpeedSample";
      return;
    }
    if (!pass.speed_seen || s.seq() < pass.speed_seq_min) pass.speed_seq_min = s.seq();
    if (!pass.speed_seen || s.seq() > pass.speed_seq_max) pass.speed_seq_max = s.seq();
    pass.speed_seen = true;
    pass.see_stamp(s.stamp_ns());
    s.seq(s.seq() + pass.speed_seq_offset);
    s.stamp_ns(s.stamp_ns() + pass.stamp_offset_ns);
    if (!options_.source.empty()) s.source(options_.source);
  }

  // Pacing: after decoding, so that the sample leaves on time rather than a decode late.
  if (!options_.max) {
    if (!pass.started) {
      pass.started = true;
      pass.wall0 = Clock::now() + pass.start_delay;
      pass.base_publish_ns = message.publish_time_ns;
    }
    if (message.publish_time_ns > pass.base_publish_ns) {
      const double offset_ns = static_cast<double>(message.publish_time_ns - pass.base_publish_ns) / options_.rate;
      const auto target = pass.wall0 + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double, std::nano>(offset_ns));
      std::unique_lock lock(mutex_);
      wake_.wait_until(lock, target, [&] { return stop_requested_; });
      if (stop_requested_) throw StopPlaying{};
      const auto now = Clock::now();
      if (now - target > kMaxBehind) {
        // The sink is slower than the recording: the schedule restarts here instead of bursting.
        pass.wall0 += now - target;
        ++progress_.schedule_resets;
      }
    }
  } else if (kind == Kind::kFrame && options_.flow_window > 0) {
    if (!wait_for_credit()) throw StopPlaying{};
  }

  bool ok = true;
  switch (kind) {
    case Kind::kFrame:
      if (options_.max && options_.flow_window > 0) {
        std::lock_guard lock(mutex_);
        in_flight_.push_back(frame_->seq());
      }
      ok = pass.sink->on_frame(*frame_);
      break;
    case Kind::kSpeed:
      ok = pass.sink->on_speed(*speed_);
      break;
    case Kind::kOther:
      ok = pass.sink->on_sample(topic, message.data);
      break;
  }
  std::lock_guard lock(mutex_);
  ++progress_.messages;
  if (kind == Kind::kFrame) ++progress_.frames;
  if (kind == Kind::kSpeed) ++progress_.speed_samples;
  if (kind == Kind::kOther) ++progress_.other_samples;
  if (!ok) ++progress_.sink_failures;
  progress_.position_ns = position;
}

McapStatus RecordingPlayer::play(PlaybackSink& sink) {
  if (!opened_) return {McapError::invalid_argument, 0, path_ + ": play() before a successful open()"};
  {
    std::lock_guard lock(mutex_);
    const auto pass_messages = progress_.pass_messages;
    const auto duration = progress_.duration_ns;
    progress_ = {};
    progress_.pass_messages = pass_messages;
    progress_.duration_ns = duration;
    progress_.playing = true;
    in_flight_.clear();
  }
  Pass pass;
  pass.sink = &sink;
  McapStatus status;
  bool stopped = false;
  try {
    while (true) {
      status = reader_.for_each_message([&](const McapMessageView& m) { deliver(pass, m); });
      if (!status.ok()) break;
      {
        std::lock_guard lock(mutex_);
        ++progress_.passes;
        if (stop_requested_) throw StopPlaying{};
      }
      if (!options_.loop) break;
      // The next pass continues the stream: seq rises by 1 from the last and time goes on by one
      // frame period after the last sample.
      Pass next;
      next.sink = &sink;
      next.index = pass.index + 1;
      // The frames' own period when there are frames (so the next pass's first frame comes one
      // period after the last), else the mean spacing of all samples.
      const bool by_frames = pass.frames > 1;
      const std::int64_t span = by_frames ? pass.frame_stamp_max - pass.frame_stamp_min
                                          : (pass.stamp_seen ? pass.stamp_max - pass.stamp_min : 0);
      const std::uint64_t samples = by_frames ? pass.frames : pass.samples;
      const std::int64_t period = samples > 1 ? span / static_cast<std::int64_t>(samples - 1) : 1'000'000;
      next.stamp_offset_ns = pass.stamp_offset_ns + span + std::max<std::int64_t>(period, 1);
      next.frame_seq_offset = pass.frame_seq_offset + (pass.frame_seen ? pass.frame_seq_max - pass.frame_seq_min + 1 : 0);
      next.speed_seq_offset = pass.speed_seq_offset + (pass.speed_seen ? pass.speed_seq_max - pass.speed_seq_min + 1 : 0);
      next.start_delay = std::chrono::nanoseconds(
          options_.max ? 0 : static_cast<std::int64_t>(static_cast<double>(period) / options_.rate));
      pass = next;
    }
  } catch (const StopPlaying&) {
    stopped = true;
    status = {};
  } catch (const std::exception& e) {
    status = {McapError::io, 0, path_ + ": playback failed: " + e.what()};
  }
  std::lock_guard lock(mutex_);
  progress_.playing = false;
  progress_.stopped = stopped;
  progress_.finished = !stopped && status.ok();
  if (!status.ok()) progress_.last_error = status.message;
  in_flight_.clear();
  return status;
}

}  // namespace flatsight::dds
