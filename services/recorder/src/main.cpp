// flatsight-recorder: the configured topics into MCAP files, toggled on flatsight/recorder/command,
// reporting on flatsight/recorder/status; plays a recording back as camera and velocimeter.
#include <malloc.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include <CLI/CLI.hpp>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripDataPubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "flatsight/common/clock.hpp"
#include "flatsight/dds/cdr.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/dds/health.hpp"
#include "flatsight/dds/json.hpp"
#include "flatsight/dds/recording_player.hpp"
#include "flatsight/dds/signals.hpp"
#include "flatsight/dds/topic_types.hpp"
#include "flatsight/recorder/cdr_frame_type.hpp"
#include "flatsight/recorder/config.hpp"
#include "flatsight/recorder/frame_cdr.hpp"
#include "flatsight/recorder/recorder.hpp"

namespace fs = flatsight;
namespace rec = flatsight::recorder;

namespace {

/// One subscribed topic: a DDS reader (its listener only queues) and a thread that serialises each
/// sample back to its CDR bytes and hands them to the recorder.
class Feed {
 public:
  virtual ~Feed() = default;
  virtual std::uint64_t dropped() const = 0;  ///< the sum of the three below
  virtual std::uint64_t dds_lost() const = 0;  ///< reported lost by DDS (overwritten in the writer's history, or on a link)
  virtual std::uint64_t dds_queue_dropped() const = 0;  ///< the reader's queue full (this feed's thread behind)
  virtual std::uint64_t serialise_failed() const = 0;   ///< not serialisable back to CDR (frames: not taken)
  virtual std::uint64_t seq_missing() const { return 0; }  ///< frames: skipped in the frames' seq
  virtual std::int64_t handover_max_us() const { return 0; }  ///< frames: the longest wait of DDS's thread on the recorder
  virtual std::uint64_t received() const = 0;
  virtual std::size_t high_water() const = 0;
};

template <typename T>
std::int64_t stamp_of(const T& sample) {
  if constexpr (requires { sample.stamp_ns(); }) {
    return sample.stamp_ns();
  } else if constexpr (requires { sample.end_stamp_ns(); }) {
    return sample.end_stamp_ns();
  } else {
    return 0;
  }
}

template <typename PubSubT>
class TopicFeed : public Feed {
 public:
  TopicFeed(fs::dds::Participant& participant, std::string topic, std::size_t capacity, rec::Recorder& recorder)
      : topic_(std::move(topic)), recorder_(recorder), reader_(participant, topic_, capacity) {
    thread_ = std::thread([this] { run(); });
  }
  ~TopicFeed() override {
    stop_ = true;
    reader_.close();
    thread_.join();
  }
  std::uint64_t dropped() const override { return reader_.dropped() + failed_.load(); }
  std::uint64_t dds_lost() const override { return reader_.dds_lost(); }
  std::uint64_t dds_queue_dropped() const override { return reader_.queue_dropped(); }
  std::uint64_t serialise_failed() const override { return failed_.load(); }
  std::uint64_t received() const override { return reader_.received(); }
  std::size_t high_water() const override { return reader_.queue_high_water(); }

 private:
  void run() {
    while (!stop_) {
      auto item = reader_.pop_for(std::chrono::milliseconds(100));
      if (!item) continue;
      if (recorder_.wants(topic_)) {
        std::vector<std::uint8_t> cdr;
        if constexpr (std::is_same_v<PubSubT, fs::dds::FrameTypeSupport>) cdr = recorder_.take_buffer();
        if (fs::dds::to_cdr(type_, item->sample, cdr)) {
          // log time: the receive time on the wall clock (the reader stamped it on the monotonic one).
          const std::int64_t log_ns = fs::common::wall_clock_ns() - (fs::common::monotonic_ns() - item->received_ns);
          recorder_.submit(topic_, std::move(cdr), log_ns, stamp_of(item->sample));
        } else {
          ++failed_;
        }
      }
      reader_.recycle(std::move(*item));
    }
  }

  std::string topic_;
  rec::Recorder& recorder_;
  PubSubT type_;
  fs::dds::Reader<PubSubT> reader_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> failed_{0};
  std::thread thread_;
};

/// The frames: taken straight into the recorder on DDS's thread, as their CDR bytes (one copy out
/// of DDS's payload into a buffer the writer thread is done with; no deserialisation into a Frame,
/// no serialisation back, no queue and thread of their own in between). Recorder::submit only
/// queues (a lock held for a push), so the listener does not block; what DDS lost before the take
/// is counted from on_sample_lost.
class FrameFeed : public Feed {
 public:
  FrameFeed(fs::dds::Participant& participant, const std::string& topic, std::size_t history, int rt_priority,
            rec::Recorder& recorder)
      : participant_(participant), listener_(topic, recorder) {
    listener_.rt_priority = rt_priority;
    auto* t = participant.topic<rec::CdrFrameType>(topic);
    if (t == nullptr) throw std::runtime_error("cannot create DDS topic " + topic);
    auto qos = fs::dds::reader_qos(fs::dds::qos_of(topic));
    qos.history().depth = static_cast<std::int32_t>(history);
    reader_ = participant.subscriber()->create_datareader(t, qos, &listener_);
    if (reader_ == nullptr) throw std::runtime_error("cannot create DDS reader on " + topic);
  }
  ~FrameFeed() override {
    reader_->set_listener(nullptr);
    participant_.subscriber()->delete_datareader(reader_);
  }
  /// Frames lost before the recorder: the larger of what DDS reported and the gaps in seq.
  std::uint64_t dropped() const override { return std::max(dds_lost(), seq_missing()) + serialise_failed(); }
  std::uint64_t dds_lost() const override { return listener_.lost.load(); }
  std::uint64_t seq_missing() const override { return listener_.seq_missing.load(); }
  std::uint64_t dds_queue_dropped() const override { return 0; }
  std::uint64_t serialise_failed() const override { return listener_.failed.load(); }
  std::uint64_t received() const override { return listener_.received.load(); }
  std::size_t high_water() const override { return 0; }
  std::int64_t handover_max_us() const override { return listener_.handover_max_ns.load() / 1000; }

 private:
  struct Listener : eprosima::fastdds::dds::DataReaderListener {
    Listener(std::string t, rec::Recorder& r) : topic(std::move(t)), recorder(r) {}
    void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
      raise_priority();
      try {
        eprosima::fastdds::dds::SampleInfo info;
        while (true) {
          if (sample.bytes.capacity() == 0) sample.bytes = recorder.take_buffer();
          const auto taken = reader->take_next_sample(&sample, &info);
          if (taken != eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
            if (taken != eprosima::fastrtps::types::ReturnCode_t::RETCODE_NO_DATA) ++failed;
            break;
          }
          if (!info.valid_data) continue;
          ++received;
          rec::FrameLayout layout;
          const bool frame = rec::parse_frame_cdr(sample.bytes, layout, nullptr);
          if (frame) {
            recorder.frame_size_seen(sample.bytes.size());
            // A frame's seq rises by 1 from each writer (camera): what it skips never reached this
            // reader, whether or not DDS reported it lost (a data-sharing sample overwritten before
            // it was taken is not). A seq going back (the camera restarted) starts again.
            const auto writer = info.sample_identity.writer_guid();
            const auto last = last_seq.find(writer);
            if (last != last_seq.end() && layout.seq > last->second + 1) seq_missing += layout.seq - last->second - 1;
            last_seq[writer] = layout.seq;
          }
          const std::int64_t t0 = fs::common::monotonic_ns();
          if (recorder.wants(topic)) {
            recorder.submit(topic, std::move(sample.bytes), fs::common::wall_clock_ns(), frame ? layout.stamp_ns : 0);
          }
          const std::int64_t waited = fs::common::monotonic_ns() - t0;
          if (waited > handover_max_ns.load(std::memory_order_relaxed)) handover_max_ns.store(waited, std::memory_order_relaxed);
        }
      } catch (...) {
        ++failed;
      }
    }
    void on_sample_lost(eprosima::fastdds::dds::DataReader*, const eprosima::fastdds::dds::SampleLostStatus& s) override {
      lost.fetch_add(static_cast<std::uint64_t>(s.total_count_change));
    }
    /// receive.rt_priority: the DDS thread that hands frames over (it only copies them) runs under
    /// SCHED_FIFO at that priority, once per thread: above every normal process (a build, the
    /// compression), below the measuring chain (10 to 20), so that it takes each frame before the
    /// writer's history (16 frames) overwrites it. Refused (no RLIMIT_RTPRIO or CAP_SYS_NICE):
    /// said once, and the thread stays as it was.
    void raise_priority() {
      thread_local bool done = false;
      if (done || rt_priority <= 0) return;
      done = true;
      sched_param param{};
      param.sched_priority = rt_priority;
      const int error = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
      if (error != 0 && !refused.exchange(true)) {
        std::fprintf(stderr,
                     "flatsight-recorder: receive.rt_priority %d: SCHED_FIFO refused for the frames' DDS thread (%s): "
                     "frames are received at normal scheduling (the unit's LimitRTPRIO allows it)\n",
                     rt_priority, std::strerror(error));
      }
    }
    int rt_priority = 0;
    std::atomic<bool> refused{false};
    std::string topic;
    rec::Recorder& recorder;
    rec::CdrFrame sample;
    std::map<eprosima::fastrtps::rtps::GUID_t, std::uint64_t> last_seq;  // per writer
    std::atomic<std::uint64_t> received{0}, lost{0}, failed{0}, seq_missing{0};
    std::atomic<std::int64_t> handover_max_ns{0};  // the longest hand-over to the recorder (its locks)
  };

  fs::dds::Participant& participant_;
  Listener listener_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
};

std::unique_ptr<Feed> make_feed(fs::dds::Participant& p, const std::string& t, const rec::RecorderConfig& c,
                                rec::Recorder& r) {
  namespace d = fs::dds;
  const std::size_t n = c.dds_queue_samples;
  if (t == d::kFramesTopic) return std::make_unique<FrameFeed>(p, t, c.dds_queue_frames, c.receive_rt_priority, r);
  if (t == d::kSpeedTopic) return std::make_unique<TopicFeed<fs::idl::SpeedSamplePubSubType>>(p, t, n, r);
  if (t == d::kStripProfilesTopic) return std::make_unique<TopicFeed<fs::idl::StripProfilePubSubType>>(p, t, n, r);
  if (t == d::kFlatnessProfilesTopic) return std::make_unique<TopicFeed<fs::idl::FlatnessProfilePubSubType>>(p, t, n, r);
  if (t == d::kStripEventsTopic) return std::make_unique<TopicFeed<fs::idl::StripEventPubSubType>>(p, t, n, r);
  if (t == d::kStripDataTopic) return std::make_unique<TopicFeed<fs::idl::StripDataPubSubType>>(p, t, n, r);
  if (t == d::kRecorderCommandTopic) return std::make_unique<TopicFeed<fs::idl::RecorderCommandPubSubType>>(p, t, n, r);
  if (t == d::kRecorderStatusTopic) return std::make_unique<TopicFeed<fs::idl::RecorderStatusPubSubType>>(p, t, n, r);
  if (t == d::kHealthTopic) return std::make_unique<TopicFeed<fs::idl::HealthPubSubType>>(p, t, n, r);
  return nullptr;
}

std::vector<std::string> split_topics(const std::string& text) {
  std::vector<std::string> out;
  std::string current;
  auto flush = [&] {
    const auto b = current.find_first_not_of(" \t");
    const auto e = current.find_last_not_of(" \t");
    if (b != std::string::npos) out.push_back(current.substr(b, e - b + 1));
    current.clear();
  };
  for (char ch : text) {
    if (ch == ',') {
      flush();
    } else {
      current += ch;
    }
  }
  flush();
  return out;
}

rec::Action action_of(fs::idl::RecorderAction a) {
  switch (a) {
    case fs::idl::RecorderAction::START_RECORDING: return rec::Action::start;
    case fs::idl::RecorderAction::STOP_RECORDING: return rec::Action::stop;
    case fs::idl::RecorderAction::SPLIT_RECORDING: return rec::Action::split;
    case fs::idl::RecorderAction::QUERY: return rec::Action::query;
    case fs::idl::RecorderAction::START_PLAYBACK: return rec::Action::start_playback;
    case fs::idl::RecorderAction::STOP_PLAYBACK: return rec::Action::stop_playback;
  }
  return rec::Action::unknown;
}

fs::idl::RecorderState state_of(rec::State s) {
  switch (s) {
    case rec::State::idle: return fs::idl::RecorderState::IDLE;
    case rec::State::recording: return fs::idl::RecorderState::RECORDING;
    case rec::State::failed: return fs::idl::RecorderState::FAILED;
  }
  return fs::idl::RecorderState::FAILED;
}

/// Publishes what a RecordingPlayer plays: frames and speed on their topics.
class PublishSink : public fs::dds::PlaybackSink {
 public:
  explicit PublishSink(fs::dds::Participant& p) : frames_(p, fs::dds::kFramesTopic), speed_(p, fs::dds::kSpeedTopic) {}
  /// Serialised here and written as bytes: the participant's frames type is CdrFrameType (FrameFeed).
  bool on_frame(const fs::idl::Frame& frame) override {
    return fs::dds::to_cdr(frame_type_, frame, cdr_.bytes) && frames_.write(cdr_);
  }
  bool on_speed(const fs::idl::SpeedSample& sample) override { return speed_.write(sample); }

 private:
  fs::dds::FrameTypeSupport frame_type_;
  rec::CdrFrame cdr_;
  fs::dds::Writer<rec::CdrFrameType> frames_;
  fs::dds::Writer<fs::idl::SpeedSamplePubSubType> speed_;
};

/// One playback at a time, on a thread of its own. At rate max with a flow window, the frames'
/// strip profiles (flatsight/strip_profiles, frame_seq) are the credits, as for acquisition's
/// recording source: as fast as the chain takes the frames, none lost on the best-effort topic.
class Playback {
 public:
  Playback(fs::dds::Participant& p, int flow_window, double credit_timeout_s, bool frames_stored)
      : participant_(p), flow_window_(flow_window), credit_timeout_s_(credit_timeout_s), frames_stored_(frames_stored) {}
  ~Playback() { stop(); }
  /// Opens `path` and starts playing; false with the reason in *error. *how: the pacing, in words.
  bool start(const std::string& path, double rate, std::string* error, std::string* how) {
    stop();
    fs::dds::PlaybackOptions options;
    options.max = rate <= 0.0;
    options.rate = rate > 0.0 ? rate : 1.0;
    options.inflate = !frames_stored_;
    const bool credits = options.max && flow_window_ > 0;
    if (credits) {
      options.flow_window = flow_window_;
      options.credit_timeout_s = credit_timeout_s_;
    }
    player_ = std::make_unique<fs::dds::RecordingPlayer>();
    const auto opened = player_->open(path, options);
    if (!opened.ok()) {
      *error = opened.message;
      player_.reset();
      return false;
    }
    if (!sink_) sink_ = std::make_unique<PublishSink>(participant_);
    if (credits && !profiles_) {
      profiles_ = std::make_unique<fs::dds::Reader<fs::idl::StripProfilePubSubType>>(
          participant_, fs::dds::kStripProfilesTopic, 64);
    }
    if (profiles_) {
      while (profiles_->pop_for(std::chrono::milliseconds(0))) {
      }
    }
    file_ = path;
    char text[128];
    if (credits) {
      std::snprintf(text, sizeof text, "at rate max, flow window %d on %s", flow_window_, fs::dds::kStripProfilesTopic);
    } else if (options.max) {
      std::snprintf(text, sizeof text, "at rate max, no flow control");
    } else {
      std::snprintf(text, sizeof text, "at rate %g", options.rate);
    }
    *how = text;
    if (frames_stored_) *how += ", frames as stored";
    done_ = false;
    thread_ = std::thread([this] {
      const auto played = player_->play(*sink_);
      done_ = true;
      const auto p = player_->progress();
      if (!played.ok()) std::fprintf(stderr, "flatsight-recorder: playback of %s: %s\n", file_.c_str(), played.message.c_str());
      std::fprintf(stderr, "flatsight-recorder: playback of %s ended (%llu frames, %llu speed samples, %llu credit timeouts)\n",
                   file_.c_str(), static_cast<unsigned long long>(p.frames),
                   static_cast<unsigned long long>(p.speed_samples), static_cast<unsigned long long>(p.credit_timeouts));
    });
    if (credits) {
      credit_thread_ = std::thread([this] {
        while (!done_) {
          if (auto s = profiles_->pop_for(std::chrono::milliseconds(20))) player_->acknowledge(s->sample.frame_seq());
        }
      });
    }
    return true;
  }
  void stop() {
    if (player_) player_->stop();
    if (thread_.joinable()) thread_.join();
    if (credit_thread_.joinable()) credit_thread_.join();
  }
  bool playing() const { return player_ && player_->progress().playing; }
  std::uint64_t frames() const { return player_ ? player_->progress().frames : 0; }
  const std::string& file() const { return file_; }

 private:
  fs::dds::Participant& participant_;
  int flow_window_;
  double credit_timeout_s_;
  bool frames_stored_;
  std::unique_ptr<fs::dds::RecordingPlayer> player_;
  std::unique_ptr<PublishSink> sink_;
  std::unique_ptr<fs::dds::Reader<fs::idl::StripProfilePubSubType>> profiles_;
  std::atomic<bool> done_{true};
  std::string file_;
  std::thread thread_, credit_thread_;
};

/// A recording to play: an existing file inside the recordings directory.
std::string playback_path(const std::string& dir, const std::string& file, std::string* error) {
  if (file.empty()) {
    *error = "START_PLAYBACK needs the file to play";
    return {};
  }
  const auto path = rec::recording_path(dir, file, "", 0, error);
  if (!path) return {};
  std::error_code ec;
  if (!std::filesystem::is_regular_file(*path, ec)) {
    *error = "no recording " + *path;
    return {};
  }
  return *path;
}

std::string host_name() {
  char buffer[256] = {};
  if (gethostname(buffer, sizeof(buffer) - 1) != 0) return "unknown";
  return buffer;
}

}  // namespace

int main(int argc, char** argv) {
  // Frame buffers freed go back to malloc's heap and stay there, faulted in, for the next frames:
  // a 1.3 MB frame allocated afresh (mmap, then a page fault per 4 KiB) took DDS's thread
  // milliseconds here, and frames were overwritten in DDS meanwhile. The heap stays bounded by the
  // queues' bound (docs/recording.md, Memory).
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  fs::dds::TerminationSignals signals;
  CLI::App app{"flatsight-recorder: records flatsight topics (default flatsight/frames and flatsight/speed) into "
               "MCAP files in its recordings directory, frames compressed to zlib streams on worker threads. "
               "Toggled on flatsight/recorder/command (start, stop, split; `flatsight record`), reporting on "
               "flatsight/recorder/status; modes manual, per-strip and a pre-trigger buffer. docs/recording.md."};
  std::string config_path, profiles, dir;
  int domain = -1;
  app.add_option("--config", config_path, "recorder configuration (YAML, see deploy/config/recorder.yaml)");
  app.add_option("--recordings-dir", dir, "the recordings directory (overrides recordings_dir)");
  app.add_option("--domain", domain, "DDS domain (default: $FLATSIGHT_DOMAIN, else 0)");
  app.add_option("--dds-profiles", profiles, "Fast DDS XML profiles (default: $FLATSIGHT_DDS_PROFILES)");
  CLI11_PARSE(app, argc, argv);

  std::vector<std::string> topic_names;
  std::map<std::string, rec::TopicSchema> known;
  for (const auto& t : fs::dds::topic_types()) {
    topic_names.emplace_back(t.topic);
    known[std::string(t.topic)] = {std::string(t.type_name), std::string(fs::dds::idl_text(t.idl_file))};
  }
  rec::RecorderConfig config;
  std::vector<std::string> errors;
  if (!rec::load_config(config_path, topic_names, config, &errors)) {
    for (const auto& e : errors) std::fprintf(stderr, "flatsight-recorder: %s\n", e.c_str());
    return 2;
  }
  auto& options = config.recorder;
  if (!dir.empty()) options.recordings_dir = dir;
  options.known_topics = known;
  options.software_version = FLATSIGHT_VERSION;
  options.host = host_name();
  std::string error;
  if (!options.validate(&error)) {
    std::fprintf(stderr, "flatsight-recorder: %s: %s\n", config.file.c_str(), error.c_str());
    return 2;
  }
  std::error_code ec;
  std::filesystem::create_directories(options.recordings_dir, ec);
  if (!std::filesystem::is_directory(options.recordings_dir, ec) || access(options.recordings_dir.c_str(), W_OK) != 0) {
    std::fprintf(stderr, "flatsight-recorder: %s: key 'recordings_dir': %s is not a writable directory\n",
                 config.file.c_str(), options.recordings_dir.c_str());
    return 2;
  }

  fs::dds::ParticipantOptions participant_options;
  participant_options.domain = domain;
  participant_options.profiles_file = profiles;
  participant_options.name = "flatsight-recorder";
  auto participant = fs::dds::Participant::create(participant_options, &error);
  if (!participant) {
    std::fprintf(stderr, "flatsight-recorder: %s\n", error.c_str());
    return 1;
  }
  int rc = 0;
  try {
    rec::Recorder recorder(options);
    fs::dds::HealthPublisher health(*participant, "recorder", std::chrono::milliseconds(config.health_period_ms));
    fs::dds::Writer<fs::idl::RecorderStatusPubSubType> status_out(*participant, fs::dds::kRecorderStatusTopic);
    fs::dds::Reader<fs::idl::RecorderCommandPubSubType> commands(*participant, fs::dds::kRecorderCommandTopic, 64,
                                                               fs::common::OverflowPolicy::kDropNewest);
    fs::dds::Reader<fs::idl::StripEventPubSubType> strip_events(*participant, fs::dds::kStripEventsTopic, 64);
    fs::dds::Reader<fs::idl::StripDataPubSubType> strip_data(*participant, fs::dds::kStripDataTopic, 64);
    // The feeds grow on the main loop (a start naming new topics) while the health thread walks
    // them: insertions and that walk hold feeds_mutex; the main loop, the only writer, reads freely.
    std::map<std::string, std::unique_ptr<Feed>> feeds;
    std::mutex feeds_mutex;
    auto subscribe = [&](const std::vector<std::string>& topics) {
      for (const auto& t : topics) {
        if (feeds.count(t) != 0 || known.count(t) == 0) continue;
        auto feed = make_feed(*participant, t, config, recorder);
        const std::lock_guard<std::mutex> lock(feeds_mutex);
        feeds[t] = std::move(feed);
      }
    };
    subscribe(options.topics);
    Playback playback(*participant, config.playback_flow_window, config.playback_credit_timeout_s,
                      config.playback_frames_stored);

    std::atomic<std::uint64_t> commands_received{0};
    std::uint64_t commands_dropped_seen = 0;
    auto dropped_total = [&] {
      std::uint64_t d = 0;
      for (const auto& [t, f] : feeds) d += f->dropped();
      return d;
    };
    health.on_report([&](fs::dds::HealthPublisher& h) {
      const std::lock_guard<std::mutex> feeds_lock(feeds_mutex);
      const rec::Status s = recorder.status();
      h.set_counter("recording", s.state == rec::State::recording ? 1 : 0);
      h.set_counter("frames_received", s.frames_received);
      h.set_counter("frames_zlib", s.frames_zlib);
      h.set_counter("frames_raw", s.frames_raw);
      h.set_counter("frames_file", s.frames);
      h.set_counter("messages_file", s.messages);
      h.set_counter("bytes_file", s.bytes);
      h.set_counter("bytes_total", s.bytes_total);
      h.set_counter("files", s.files);
      h.set_counter("dropped", s.dropped);
      // Where samples were dropped: in DDS before the recorder took them, in its readers' queues,
      // not serialisable, in the writer's queue.
      std::uint64_t dds_lost = strip_events.dds_lost() + strip_data.dds_lost();
      std::uint64_t dds_queue = strip_events.queue_dropped() + strip_data.queue_dropped(), serialise = 0;
      std::uint64_t seq_missing = 0;
      std::int64_t handover = 0;
      std::size_t dds_high = 0;
      for (const auto& [t, f] : feeds) {
        dds_lost += f->dds_lost();
        dds_queue += f->dds_queue_dropped();
        serialise += f->serialise_failed();
        seq_missing += f->seq_missing();
        handover = std::max(handover, f->handover_max_us());
        dds_high = std::max(dds_high, f->high_water());
      }
      h.set_counter("dropped_dds_lost", dds_lost);
      h.set_counter("frames_seq_missing", seq_missing);
      h.set_counter("handover_max_us", handover);
      h.set_counter("buffers_allocated", s.buffers_allocated);
      h.set_counter("dropped_dds_queue", dds_queue);
      h.set_counter("dropped_serialise", serialise);
      h.set_counter("dropped_queue", s.dropped_queue);
      h.set_counter("frames_raw_behind", s.frames_raw_behind);
      h.set_counter("frames_raw_taken", s.frames_raw_taken);
      h.set_counter("queue_depth", s.queue_depth);
      h.set_counter("queue_high_water", s.queue_high_water);
      h.set_counter("compress_depth", s.compress_depth);
      h.set_counter("pre_trigger_bytes", s.pre_trigger_bytes);
      h.set_counter("free_disk_mb", s.free_disk_bytes >> 20);
      h.set_counter("quota_deleted", s.quota_deleted);
      h.set_counter("commands", commands_received);
      h.set_counter("dds_queue_high_water", dds_high);
      h.set_counter("playback_frames", playback.frames());
      if (s.state == rec::State::failed) {
        h.set_state(fs::dds::ServiceState::kError, s.last_error);
      } else if (s.dropped > 0) {
        h.set_state(fs::dds::ServiceState::kWarning, std::to_string(s.dropped) + " samples dropped");
      } else {
        h.set_state(fs::dds::ServiceState::kOk);
      }
    });
    health.set_state(fs::dds::ServiceState::kOk);
    std::fprintf(stderr, "flatsight-recorder: running on domain %d; recordings in %s; mode %s; topics",
                 participant->domain(), options.recordings_dir.c_str(), recorder.status().mode.c_str());
    for (const auto& t : options.topics) std::fprintf(stderr, " %s", t.c_str());
    std::fprintf(stderr, "\n");

    std::uint64_t last_version = ~0ull;
    bool was_playing = false;
    auto last_publish = std::chrono::steady_clock::now() - std::chrono::hours(1);
    while (!signals.wait_for(std::chrono::milliseconds(20))) {
      while (auto c = commands.pop_for(std::chrono::milliseconds(0))) {
        ++commands_received;
        const auto& in = c->sample;
        rec::Command command;
        command.id = in.command_id();
        command.action = action_of(in.action());
        command.file = in.file().to_string();
        command.name = in.name().to_string();
        command.topics = split_topics(in.topics().to_string());
        command.origin = in.origin().to_string();
        command.reason = in.reason() == fs::idl::RecorderReason::REASON_PLC ? rec::Command::Reason::plc
                                                                             : rec::Command::Reason::command;
        std::fprintf(stderr, "flatsight-recorder: command %llu %s from '%s'%s%s\n",
                     static_cast<unsigned long long>(command.id), fs::dds::to_json(in)["action"].get<std::string>().c_str(),
                     command.origin.c_str(), command.file.empty() ? "" : " file ", command.file.c_str());
        if (command.action == rec::Action::start_playback) {
          std::string why, how;
          const std::string path = playback_path(options.recordings_dir, command.file, &why);
          if (path.empty() || !playback.start(path, in.playback_rate(), &why, &how)) {
            recorder.answer_external(command.id, true, why);
          } else {
            recorder.answer_external(command.id, false, "playing " + path + " " + how);
          }
          continue;
        }
        if (command.action == rec::Action::stop_playback) {
          const bool was = playback.playing();
          playback.stop();
          recorder.answer_external(command.id, false, was ? "playback stopped" : "not playing");
          continue;
        }
        if (command.action == rec::Action::start) {
          subscribe(command.topics.empty() ? options.topics : command.topics);
        }
        recorder.command(std::move(command));
      }
      if (commands.dropped() != commands_dropped_seen) {
        std::fprintf(stderr, "flatsight-recorder: %llu commands dropped (queue full)\n",
                     static_cast<unsigned long long>(commands.dropped() - commands_dropped_seen));
        commands_dropped_seen = commands.dropped();
      }
      while (auto e = strip_events.pop_for(std::chrono::milliseconds(0))) {
        recorder.strip_event(e->sample.kind() == fs::idl::StripEventKind::HEAD_IN, e->sample.strip_id().to_string(),
                             e->sample.length_m());
      }
      while (auto d = strip_data.pop_for(std::chrono::milliseconds(0))) {
        recorder.strip_data(d->sample.strip_id().to_string(), d->sample.width_mm(), d->sample.thickness_mm());
      }
      recorder.set_external_dropped(dropped_total() + strip_events.dropped() + strip_data.dropped());
      // Topics of a per-strip recording or a start are subscribed when first wanted.
      subscribe(recorder.wanted_topics());

      const rec::Status s = recorder.status();
      const bool playing = playback.playing();
      const auto now = std::chrono::steady_clock::now();
      if (s.version != last_version || playing != was_playing ||
          now - last_publish >= std::chrono::milliseconds(config.status_period_ms)) {
        fs::idl::RecorderStatus out;
        out.command_id(s.command_id);
        out.stamp_ns(fs::common::monotonic_ns());
        out.state(playing && s.state != rec::State::recording ? fs::idl::RecorderState::PLAYING : state_of(s.state));
        out.file(((playing && s.state != rec::State::recording) ? playback.file() : s.file).substr(0, 256));
        out.frames(s.frames);
        out.bytes(s.bytes);
        out.dropped(s.dropped);
        out.message(s.message.substr(0, 256));
        out.command_refused(s.command_refused);
        out.mode(s.mode.substr(0, 16));
        out.name(s.name.substr(0, 64));
        out.topics(s.topics.substr(0, 1024));
        out.part(s.part);
        out.messages(s.messages);
        out.frames_zlib(s.frames_zlib);
        out.frames_raw(s.frames_raw);
        out.compression_ratio(s.compression_ratio);
        out.duration_s(s.duration_s);
        out.free_disk_bytes(s.free_disk_bytes);
        out.last_error(s.last_error.substr(0, 256));
        out.files(s.files);
        out.pre_trigger_s(s.pre_trigger_s);
        status_out.write(out);
        last_version = s.version;
        was_playing = playing;
        last_publish = now;
      }
    }
    health.on_report(nullptr);
    playback.stop();
    commands.close();
    {
      const std::lock_guard<std::mutex> lock(feeds_mutex);
      feeds.clear();  // no more samples; the recorder's destructor writes what is queued and closes the file
    }
    const rec::Status s = recorder.status();
    std::fprintf(stderr, "flatsight-recorder: stopping (%llu files, %llu frames stored: %llu zlib, %llu raw; %llu dropped)\n",
                 static_cast<unsigned long long>(s.files + (s.state == rec::State::recording ? 1 : 0)),
                 static_cast<unsigned long long>(s.frames_zlib + s.frames_raw),
                 static_cast<unsigned long long>(s.frames_zlib), static_cast<unsigned long long>(s.frames_raw),
                 static_cast<unsigned long long>(s.dropped));
  } catch (const std::exception& e) {
    // A reader or writer refused at start (DDS Security's permissions, a bad QoS profile): said,
    // and the participant is still closed, which an abort would not do.
    std::fprintf(stderr, "flatsight-recorder: %s\n", e.what());
    rc = 1;
  }
  participant.reset();
  return rc;
}
