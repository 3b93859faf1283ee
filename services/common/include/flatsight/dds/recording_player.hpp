#pragma once
/// RecordingPlayer: plays an MCAP recording (docs/recording.md) as the camera and the velocimeter
/// did: its Frame and SpeedSample samples, in file order, decoded and paced, handed to a sink that
/// publishes them. It uses the DDS types but no DDS entity, so that the recorder service and
/// acquisition's `recording` sources both build on it.
///
/// What is played, and what changes (docs/recording.md, "Playback"):
/// - every field of every sample as recorded (seq, stamp_ns, rate_hz, exposure_us, speed_mps,
///   valid ...), so that the chain computes what it computed live; except
/// - frames stored ZLIB are inflated (ISA-L's inflate of the zlib stream, adler32 checked, accepting exactly
///   what zlib's inflate accepts) and delivered RAW: the pixels are the camera's bytes;
///   a frame that does not decode (damaged stream, wrong size) is counted and skipped, never
///   delivered broken; with PlaybackOptions::inflate false they are delivered as stored instead
///   (ZLIB, for consumers that inflate them), their streams checked only as far as their header;
/// - `source` is set to PlaybackOptions::source ("recording"), as docs/topics.md says;
/// - in the second and later passes of a loop, seq and stamp_ns are moved on by the span of one
///   pass (so that sequence numbers keep rising by 1 and time keeps going forwards across the
///   loop, as the chain expects of a camera); the first pass is the recording itself.
///
/// Pacing: the recorded timing (each message's publish time, which the recorder sets to the
/// sample's stamp_ns) divided by a rate factor; or `max`: as fast as the sink takes samples, with
/// optional flow control: at most `flow_window` frames delivered and not yet acknowledged
/// (acknowledge(), e.g. the extraction's strip profile for that frame).
///
/// Threads: open() and play() on one thread; stop(), acknowledge() and progress() from any thread.
/// Inside play(), a reader thread reads the file ahead (a few messages) and `decode_threads`
/// threads inflate frames; the sink is called on the thread of play(), in file order.
/// Nothing throws out of this class.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "flatsight/recording/mcap_reader.hpp"

namespace flatsight::idl {
class Frame;
class SpeedSample;
}  // namespace flatsight::idl

namespace flatsight::dds {

/// How a RecordingPlayer plays.
struct PlaybackOptions {
  /// Topics to play; messages on other channels are skipped. Default: the camera and the
  /// velocimeter. Any flatsight topic may be named (others than frames and speed reach the sink's
  /// on_sample() as CDR bytes).
  std::vector<std::string> topics = {"flatsight/frames", "flatsight/speed"};
  /// Rate factor on the recorded timing: 1 real time, 2 twice as fast, 0.5 half. > 0; ignored
  /// when `max`.
  double rate = 1.0;
  /// As fast as the sink takes the samples (and the flow control allows).
  bool max = false;
  /// With `max`: frames delivered and not yet acknowledged before the next frame waits; 0: no
  /// flow control (the sink's return is the only back-pressure).
  int flow_window = 0;
  /// A frame that waited this long for a credit is delivered anyway; each time is counted in
  /// PlaybackProgress::credit_timeouts (it means an acknowledgement never came). Seconds, > 0.
  double credit_timeout_s = 2.0;
  /// Start again at the end, until stop().
  bool loop = false;
  /// Written into Frame.source and SpeedSample.source (string<64>); empty: as recorded.
  std::string source = "recording";
  /// Threads that inflate frames ahead of their delivery (1..16). Inflating a 1280 x 1024 frame
  /// takes several ms: at rate max it is what limits playback, and frames are inflated in
  /// parallel, then delivered in file order.
  int decode_threads = 2;
  /// true: frames stored ZLIB are inflated and delivered RAW (the camera's bytes). false: they are
  /// delivered as stored (encoding ZLIB, pixels the stored zlib stream), for sinks whose readers
  /// inflate frames themselves (the extraction does): the player then does not inflate, which is
  /// most of its CPU per frame at rate max (docs/recording.md, "Speed at rate max"). Only the
  /// stream's two-byte zlib header (deflate, no preset dictionary, check bits) and its minimum
  /// length are checked then: a stream damaged further in is delivered, and found by whoever
  /// inflates it. Frames stored RAW are delivered RAW either way.
  bool inflate = true;

  /// True when the options can be used; otherwise *error names the option and the value.
  bool validate(std::string* error) const;
};

/// Parses a rate as written in a configuration or on a command line: a factor ("1", "2.5", "0.5")
/// or "max". False with *error ("expected a rate factor > 0 or 'max', got '...'") otherwise.
bool parse_playback_rate(const std::string& text, double& rate, bool& max, std::string* error);

/// Where the player delivers what it plays. Called on the thread that runs play(), in file order;
/// must not throw. A false return means the sample could not be published: it is counted in
/// PlaybackProgress::sink_failures and playing goes on.
class PlaybackSink {
 public:
  virtual ~PlaybackSink() = default;
  /// A frame, RAW (pixels: height * step bytes, the camera's own); with PlaybackOptions::inflate
  /// false, a frame stored ZLIB comes as stored (encoding ZLIB, pixels its zlib stream).
  virtual bool on_frame(const idl::Frame& frame) = 0;
  virtual bool on_speed(const idl::SpeedSample& sample) = 0;
  /// A sample of another chosen topic as its CDR bytes (valid during the call), as recorded.
  virtual bool on_sample(const std::string& topic, std::span<const std::uint8_t> cdr);
};

/// What has been played (a snapshot; counts over every pass of this play()).
struct PlaybackProgress {
  std::uint64_t messages = 0;            ///< samples delivered to the sink, every topic
  std::uint64_t frames = 0;              ///< frames delivered
  std::uint64_t speed_samples = 0;       ///< speed samples delivered
  std::uint64_t other_samples = 0;       ///< samples of other topics delivered
  std::uint64_t frames_undecodable = 0;  ///< frames skipped: CDR or pixels did not decode
  std::uint64_t samples_undecodable = 0; ///< speed samples skipped: CDR did not decode
  std::uint64_t sink_failures = 0;       ///< deliveries the sink refused
  std::uint64_t credit_timeouts = 0;     ///< frames delivered without a credit (flow control)
  std::uint64_t schedule_resets = 0;     ///< times the sink fell > 0.5 s behind the schedule
  std::uint64_t passes = 0;              ///< passes completed (loop)
  std::uint64_t pass_messages = 0;       ///< messages of the chosen topics in one pass
  std::uint64_t position_ns = 0;         ///< log time of the last message handled, from the start
  std::uint64_t duration_ns = 0;         ///< log time span of the recording
  bool playing = false;                  ///< inside play()
  bool finished = false;                 ///< play() returned at the end of the file
  bool stopped = false;                  ///< play() returned because of stop()
  std::string last_error;                ///< the last skipped frame or failed read, one line
};

/// Plays one recording. See the file comment.
class RecordingPlayer {
 public:
  RecordingPlayer();
  ~RecordingPlayer();
  RecordingPlayer(const RecordingPlayer&) = delete;
  RecordingPlayer& operator=(const RecordingPlayer&) = delete;

  /// Opens and validates `path` for `options`. Fails with a one-line message naming the file (and
  /// the offset) for a file that cannot be read, is not MCAP, of a future version, damaged before
  /// its end, has no channel of a chosen topic, or a channel whose encoding or schema is not what
  /// the recorder writes. A truncated file (the recorder was killed) opens: it plays up to its
  /// last complete chunk and warning() says so.
  recording::McapStatus open(const std::string& path, const PlaybackOptions& options);
  /// Empty, or one line about the file that does not stop it from playing (truncated).
  const std::string& warning() const;
  /// The file opened.
  const std::string& path() const;
  /// Messages per chosen topic in one pass (0 for a chosen topic the file lacks).
  std::uint64_t message_count(const std::string& topic) const;

  /// Plays from the start until the end (or, with loop, until stop()), delivering to `sink`.
  /// Returns success when it ended or was stopped, or the read error that ended it.
  recording::McapStatus play(PlaybackSink& sink);
  /// Ends play() soon (within one sample's delivery); also before play() starts.
  void stop();
  /// Credit for flow control: every delivered frame with seq <= `frame_seq` is no longer in
  /// flight. Any thread.
  void acknowledge(std::uint64_t frame_seq);
  /// Frames delivered and not acknowledged now.
  std::size_t frames_in_flight() const;
  PlaybackProgress progress() const;

 private:
  struct Pass;
  struct Job;
  struct Pipeline;
  bool wait_for_credit();
  void read_ahead(Pipeline& pipeline);
  void decode_frames(Pipeline& pipeline);
  void decode_frame(Job& job) const;
  void deliver(Pass& pass, Job& job);

  recording::McapReader reader_;
  PlaybackOptions options_;
  std::string path_;
  std::string warning_;
  bool opened_ = false;
  std::vector<std::uint16_t> channel_topic_;  // per channel id: index into options_.topics + 1, 0: skip
  std::vector<std::uint64_t> topic_counts_;

  mutable std::mutex mutex_;  // guards progress_, in_flight_, stop_requested_
  std::condition_variable wake_;
  bool stop_requested_ = false;
  std::deque<std::uint64_t> in_flight_;
  PlaybackProgress progress_;

};

}  // namespace flatsight::dds
