#include "flatsight/acquisition/recording_sources.hpp"

#include <filesystem>

#include "flatsight/dds/topics.hpp"

namespace flatsight::acquisition {

std::unique_ptr<RecordingPlayback> RecordingPlayback::open(const AcquisitionConfig& config, std::string* error,
                                                           std::vector<std::string>* warnings) {
  const bool frames = config.camera.source == "recording";
  const bool speed = config.speed.source == "recording";
  if (!frames && !speed) {
    *error = config.file + ": neither camera.source nor speed.source is 'recording'";
    return nullptr;
  }
  const auto& rec = config.camera.recording;
  dds::PlaybackOptions base;
  base.rate = rec.rate;
  base.max = rec.max;
  base.loop = rec.loop;
  base.credit_timeout_s = rec.credit_timeout_s;
  base.source = "recording";
  // frames.encoding zlib sends frames stored ZLIB as they are: inflating them only to compress
  // them again would double the cost of each frame (a region of interest needs the rows, so it
  // inflates).
  base.inflate = !(config.frames.encoding == "zlib" && config.frames.roi_height == 0);

  std::unique_ptr<RecordingPlayback> playback(new RecordingPlayback());
  auto add = [&](const std::string& file, std::vector<std::string> topics, const char* key) -> Player* {
    auto p = std::make_unique<Player>();
    dds::PlaybackOptions options = base;
    options.topics = topics;
    const bool with_frames = topics.front() == dds::kFramesTopic;
    options.flow_window = with_frames && rec.max ? rec.flow_window : 0;
    const auto status = p->player.open(file, options);
    if (!status.ok()) {
      *error = config.file + ": key '" + key + "': " + status.message;
      return nullptr;
    }
    for (const auto& topic : topics) {
      if (p->player.message_count(topic) == 0) {
        *error = config.file + ": key '" + key + "': " + file + ": no message on " + topic;
        return nullptr;
      }
    }
    if (!p->player.warning().empty() && warnings != nullptr) warnings->push_back(p->player.warning());
    playback->players_.push_back(std::move(p));
    return playback->players_.back().get();
  };
  if (frames) {
    std::vector<std::string> topics = {dds::kFramesTopic};
    const bool same_file = speed && config.speed.recording_file == rec.file;
    if (same_file) topics.push_back(dds::kSpeedTopic);
    playback->frames_ = add(rec.file, topics, "camera.recording.file");
    if (playback->frames_ == nullptr) return nullptr;
    if (same_file) playback->speed_ = playback->frames_;
    playback->credits_ = rec.max && rec.flow_window > 0;
  }
  if (speed && playback->speed_ == nullptr) {
    playback->speed_ = add(config.speed.recording_file, {dds::kSpeedTopic}, "speed.recording.file");
    if (playback->speed_ == nullptr) return nullptr;
  }
  return playback;
}

RecordingPlayback::~RecordingPlayback() {
  stop();
  join();
}

std::string RecordingPlayback::name() const {
  const Player* p = frames_ != nullptr ? frames_ : speed_;
  return "recording:" + std::filesystem::path(p->player.path()).filename().string();
}

void RecordingPlayback::start(dds::PlaybackSink& sink) {
  for (auto& p : players_) {
    Player* player = p.get();
    player->thread = std::thread([player, &sink] {
      player->result = player->player.play(sink);
      player->done = true;
    });
  }
}

void RecordingPlayback::stop() {
  for (auto& p : players_) p->player.stop();
}

void RecordingPlayback::join() {
  for (auto& p : players_) {
    if (p->thread.joinable()) p->thread.join();
  }
}

void RecordingPlayback::acknowledge(std::uint64_t frame_seq) {
  if (frames_ != nullptr) frames_->player.acknowledge(frame_seq);
}

bool RecordingPlayback::wants_credits() const { return credits_; }

PlaybackState RecordingPlayback::state() const {
  PlaybackState s;
  s.progress.finished = !players_.empty();
  bool first = true;
  for (const auto& p : players_) {
    const dds::PlaybackProgress q = p->player.progress();
    auto& t = s.progress;
    t.messages += q.messages;
    t.frames += q.frames;
    t.speed_samples += q.speed_samples;
    t.other_samples += q.other_samples;
    t.frames_undecodable += q.frames_undecodable;
    t.samples_undecodable += q.samples_undecodable;
    t.sink_failures += q.sink_failures;
    t.credit_timeouts += q.credit_timeouts;
    t.schedule_resets += q.schedule_resets;
    t.pass_messages += q.pass_messages;
    if (first) {  // the frames' player comes first when there is one
      t.passes = q.passes;
      t.position_ns = q.position_ns;
      t.duration_ns = q.duration_ns;
      first = false;
    }
    if (!q.last_error.empty()) t.last_error = q.last_error;
    if (!p->done.load()) s.active = true;
    if (p->done.load() && !p->result.ok()) s.failed = true;
    t.finished = t.finished && q.finished;
    t.stopped = t.stopped || q.stopped;
  }
  return s;
}

}  // namespace flatsight::acquisition
