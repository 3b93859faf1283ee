#include "flatsight/dds/recording_player.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <thread>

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
  if (decode_threads < 1 || decode_threads > 16) {
    return fail("playback decode_threads: expected 1 to 16, got " + std::to_string(decode_threads));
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

// One message read ahead: its fields, its bytes, and once ready its decoded sample.
struct RecordingPlayer::Job {
  enum class Kind { kFrame, kSpeed, kOther, kEndOfPass, kEnd } kind = Kind::kEnd;
  std::uint16_t topic = 0;  // index into options_.topics + 1
  std::uint32_t sequence = 0;
  std::uint64_t log_time_ns = 0, publish_time_ns = 0, offset = 0;
  bool in_chunk = false;
  std::vector<std::uint8_t> cdr;
  idl::Frame frame;  // reused: its buffers keep their capacity between frames
  idl::SpeedSample speed;
  std::vector<std::uint8_t> pixels;
  bool claimed = false, ready = false, good = true;
  std::string why;
  McapStatus status;  // kEnd: how reading ended
};

// The jobs in file order, and the free ones. Guarded by the player's mutex_; every change is
// signalled on wake_.
struct RecordingPlayer::Pipeline {
  std::vector<std::unique_ptr<Job>> storage;
  std::vector<Job*> free;
  std::deque<Job*> queue;
  bool quit = false;  // play() is leaving: the reader and the decoders end
};

RecordingPlayer::RecordingPlayer() = default;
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

void RecordingPlayer::read_ahead(Pipeline& pipeline) {
  // Takes a free job, waiting for one; throws StopPlaying when play() is leaving.
  auto take = [&]() -> Job* {
    std::unique_lock lock(mutex_);
    wake_.wait(lock, [&] { return pipeline.quit || stop_requested_ || !pipeline.free.empty(); });
    if (pipeline.quit || stop_requested_) throw StopPlaying{};
    Job* job = pipeline.free.back();
    pipeline.free.pop_back();
    return job;
  };
  auto push = [&](Job* job) {
    {
      std::lock_guard lock(mutex_);
      pipeline.queue.push_back(job);
    }
    wake_.notify_all();
  };
  try {
    while (true) {
      const McapStatus status = reader_.for_each_message([&](const McapMessageView& m) {
        if (m.channel_id >= channel_topic_.size() || channel_topic_[m.channel_id] == 0) return;
        Job* job = take();
        job->topic = channel_topic_[m.channel_id];
        const std::string& topic = options_.topics[job->topic - 1u];
        job->kind = topic == kFramesTopic ? Job::Kind::kFrame
                    : topic == kSpeedTopic ? Job::Kind::kSpeed
                                           : Job::Kind::kOther;
        job->sequence = m.sequence;
        job->log_time_ns = m.log_time_ns;
        job->publish_time_ns = m.publish_time_ns;
        job->in_chunk = m.chunk_offset != 0;
        job->offset = job->in_chunk ? m.chunk_offset : m.record_offset;
        job->cdr.assign(m.data.begin(), m.data.end());
        job->claimed = job->kind != Job::Kind::kFrame;
        job->ready = job->kind != Job::Kind::kFrame;
        job->good = true;
        if (job->kind == Job::Kind::kSpeed) {
          job->good = from_cdr<idl::SpeedSamplePubSubType>(job->cdr, job->speed);
          if (!job->good) job->why = "not a valid SpeedSample";
        }
        push(job);
      });
      Job* job = take();
      job->claimed = job->ready = true;
      if (!status.ok()) {
        job->kind = Job::Kind::kEnd;
        job->status = status;
        push(job);
        return;
      }
      job->kind = Job::Kind::kEndOfPass;
      push(job);
      if (!options_.loop) {
        Job* end = take();
        end->claimed = end->ready = true;
        end->kind = Job::Kind::kEnd;
        end->status = {};
        push(end);
        return;
      }
    }
  } catch (const StopPlaying&) {
  } catch (const std::exception& e) {
    std::lock_guard lock(mutex_);
    if (!pipeline.free.empty()) {
      Job* job = pipeline.free.back();
      pipeline.free.pop_back();
      job->kind = Job::Kind::kEnd;
      job->claimed = job->ready = true;
      job->status = {McapError::io, 0, path_ + ": playback failed: " + e.what()};
      pipeline.queue.push_back(job);
    } else {
      pipeline.quit = true;
    }
    wake_.notify_all();
  }
}

void RecordingPlayer::decode_frames(Pipeline& pipeline) {
  while (true) {
    Job* job = nullptr;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] {
        if (pipeline.quit || stop_requested_) return true;
        for (Job* j : pipeline.queue) {
          if (!j->claimed) return true;
        }
        return false;
      });
      if (pipeline.quit || stop_requested_) return;
      for (Job* j : pipeline.queue) {
        if (!j->claimed) {
          job = j;
          break;
        }
      }
      job->claimed = true;
    }
    decode_frame(*job);
    {
      std::lock_guard lock(mutex_);
      job->ready = true;
    }
    wake_.notify_all();
  }
}

void RecordingPlayer::decode_frame(Job& job) const {
  idl::Frame& f = job.frame;
  job.good = from_cdr<idl::FramePubSubType>(job.cdr, f);
  if (!job.good) {
    job.why = "not a valid Frame sample";
    return;
  }
  const std::uint64_t size = static_cast<std::uint64_t>(f.height()) * f.step();
  if (size > idl::FRAME_MAX_BYTES) {
    job.good = false;
    job.why = "height * step " + std::to_string(size) + " bytes exceeds FRAME_MAX_BYTES";
  } else if (f.encoding() == idl::FrameEncoding::ZLIB && !options_.inflate) {
    // Delivered as stored: the header (RFC 1950: CM 8, a window of at most 32 KiB, no preset
    // dictionary, CMF * 256 + FLG a multiple of 31) and room for a block and the adler32.
    const auto& z = f.pixels();
    if (z.size() < 7) {
      job.good = false;
      job.why = "zlib pixels of " + std::to_string(z.size()) + " bytes: too short for a zlib stream";
    } else if ((z[0] & 0x0F) != 8 || (z[0] >> 4) > 7 || (z[1] & 0x20) != 0 || ((z[0] << 8) | z[1]) % 31 != 0) {
      job.good = false;
      job.why = "zlib pixels: not a zlib stream header (" + std::to_string(z[0]) + ", " + std::to_string(z[1]) + ")";
    }
  } else if (f.encoding() == idl::FrameEncoding::ZLIB) {
    job.good = recording::decode_zlib(f.pixels(), static_cast<std::size_t>(size), job.pixels, &job.why);
    if (job.good) {
      f.pixels().swap(job.pixels);
      f.encoding(idl::FrameEncoding::RAW);
    }
  } else if (f.pixels().size() != size) {
    job.good = false;
    job.why = "RAW pixels of " + std::to_string(f.pixels().size()) + " bytes, height * step is " +
              std::to_string(size);
  }
}

void RecordingPlayer::deliver(Pass& pass, Job& job) {
  const std::string& topic = options_.topics[job.topic - 1u];
  const auto start = reader_.counts().message_start_time_ns;
  const std::uint64_t position = job.log_time_ns > start ? job.log_time_ns - start : 0;
  using Kind = Job::Kind;

  if (!job.good) {
    std::lock_guard lock(mutex_);
    if (job.kind == Kind::kFrame) ++progress_.frames_undecodable;
    if (job.kind == Kind::kSpeed) ++progress_.samples_undecodable;
    progress_.position_ns = position;
    progress_.last_error = path_ + ": " + (job.kind == Kind::kFrame ? "frame" : "speed sample") + " at offset " +
                           std::to_string(job.offset) + (job.in_chunk ? " (chunk)" : "") + ", sequence " +
                           std::to_string(job.sequence) + " skipped: " + job.why;
    return;
  }
  if (job.kind == Kind::kFrame) {
    idl::Frame& f = job.frame;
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
  } else if (job.kind == Kind::kSpeed) {
    idl::SpeedSample& s = job.speed;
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
      pass.base_publish_ns = job.publish_time_ns;
    }
    if (job.publish_time_ns > pass.base_publish_ns) {
      const double offset_ns = static_cast<double>(job.publish_time_ns - pass.base_publish_ns) / options_.rate;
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
  } else if (job.kind == Kind::kFrame && options_.flow_window > 0) {
    if (!wait_for_credit()) throw StopPlaying{};
  }

  bool ok = true;
  switch (job.kind) {
    case Kind::kFrame:
      if (options_.max && options_.flow_window > 0) {
        std::lock_guard lock(mutex_);
        in_flight_.push_back(job.frame.seq());
      }
      ok = pass.sink->on_frame(job.frame);
      break;
    case Kind::kSpeed:
      ok = pass.sink->on_speed(job.speed);
      break;
    default:
      ok = pass.sink->on_sample(topic, job.cdr);
      break;
  }
  std::lock_guard lock(mutex_);
  ++progress_.messages;
  if (job.kind == Kind::kFrame) ++progress_.frames;
  if (job.kind == Kind::kSpeed) ++progress_.speed_samples;
  if (job.kind == Kind::kOther) ++progress_.other_samples;
  if (!ok) ++progress_.sink_failures;
  progress_.position_ns = position;
}

McapStatus RecordingPlayer::play(PlaybackSink& sink) {
  if (!opened_) return {McapError::invalid_argument, 0, path_ + ": play() before a successful open()"};
  Pipeline pipeline;
  const auto jobs = static_cast<std::size_t>(2 * options_.decode_threads + 2);
  {
    std::lock_guard lock(mutex_);
    const auto pass_messages = progress_.pass_messages;
    const auto duration = progress_.duration_ns;
    progress_ = {};
    progress_.pass_messages = pass_messages;
    progress_.duration_ns = duration;
    progress_.playing = true;
    in_flight_.clear();
    for (std::size_t i = 0; i < jobs; ++i) {
      pipeline.storage.push_back(std::make_unique<Job>());
      pipeline.free.push_back(pipeline.storage.back().get());
    }
  }
  std::thread reader;
  std::vector<std::thread> decoders;
  Pass pass;
  pass.sink = &sink;
  McapStatus status;
  bool stopped = false;
  try {
    reader = std::thread([this, &pipeline] { read_ahead(pipeline); });
    for (int i = 0; i < options_.decode_threads; ++i) {
      decoders.emplace_back([this, &pipeline] { decode_frames(pipeline); });
    }
    while (true) {
      Job* job = nullptr;
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [&] {
          return stop_requested_ || pipeline.quit || (!pipeline.queue.empty() && pipeline.queue.front()->ready);
        });
        if (stop_requested_) throw StopPlaying{};
        if (pipeline.quit) {  // the reader could not even report its failure
          status = {McapError::io, 0, path_ + ": playback failed"};
          break;
        }
        job = pipeline.queue.front();
        pipeline.queue.pop_front();
      }
      auto release = [&] {
        {
          std::lock_guard lock(mutex_);
          pipeline.free.push_back(job);
        }
        wake_.notify_all();
      };
      if (job->kind == Job::Kind::kEnd) {
        status = job->status;
        release();
        break;
      }
      if (job->kind == Job::Kind::kEndOfPass) {
        release();
        {
          std::lock_guard lock(mutex_);
          ++progress_.passes;
        }
        // The next pass continues the stream: seq rises by 1 from the last, and time goes on by
        // one frame period (the frames' own when there are frames, else the mean spacing of the
        // samples) after the last sample.
        Pass next;
        next.sink = &sink;
        next.index = pass.index + 1;
        const bool by_frames = pass.frames > 1;
        const std::int64_t span = by_frames ? pass.frame_stamp_max - pass.frame_stamp_min
                                            : (pass.stamp_seen ? pass.stamp_max - pass.stamp_min : 0);
        const std::uint64_t samples = by_frames ? pass.frames : pass.samples;
        const std::int64_t period = samples > 1 ? span / static_cast<std::int64_t>(samples - 1) : 1'000'000;
        next.stamp_offset_ns = pass.stamp_offset_ns + span + std::max<std::int64_t>(period, 1);
        next.frame_seq_offset =
            pass.frame_seq_offset + (pass.frame_seen ? pass.frame_seq_max - pass.frame_seq_min + 1 : 0);
        next.speed_seq_offset =
            pass.speed_seq_offset + (pass.speed_seen ? pass.speed_seq_max - pass.speed_seq_min + 1 : 0);
        next.start_delay = std::chrono::nanoseconds(
            options_.max ? 0 : static_cast<std::int64_t>(static_cast<double>(period) / options_.rate));
        pass = next;
        continue;
      }
      try {
        deliver(pass, *job);
      } catch (...) {
        release();
        throw;
      }
      release();
    }
  } catch (const StopPlaying&) {
    stopped = true;
    status = {};
  } catch (const std::exception& e) {
    status = {McapError::io, 0, path_ + ": playback failed: " + e.what()};
  }
  {
    std::lock_guard lock(mutex_);
    pipeline.quit = true;
  }
  wake_.notify_all();
  if (reader.joinable()) reader.join();
  for (auto& t : decoders) t.join();
  std::lock_guard lock(mutex_);
  progress_.playing = false;
  progress_.stopped = stopped;
  progress_.finished = !stopped && status.ok();
  if (!status.ok()) progress_.last_error = status.message;
  in_flight_.clear();
  return status;
}

}  // namespace flatsight::dds
