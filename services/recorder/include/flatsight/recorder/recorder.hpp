#pragma once
/// The recorder without DDS: samples in (as CDR bytes), MCAP files out.
///
/// Threads: the callers of submit() (the DDS shell's readers) never block; frames are compressed
/// by `workers` threads; one writer thread owns the McapWriter, runs the commands and writes the
/// samples in the order they were submitted. Every queue is bounded (items and bytes); a sample
/// that finds the queue full is dropped and counted, a frame that finds the compression backlog
/// full is stored as received (RAW, lossless) and counted, never lost silently; so is a frame still
/// waiting for (or in) compression when the writer's queue is half full behind it (taken back),
/// so that a sample is dropped only when writing frames RAW cannot keep up.
///
/// Memory: at most `queue_items` samples and `queue_bytes` bytes wait for the writer (frames
/// uncompressed until a worker is done with them), plus the pre-trigger buffer of at most
/// `pre_trigger_max_bytes`, plus one chunk (`writer.chunk_size_bytes`) in the McapWriter, plus
/// `kBufferPool` buffers written out and kept for the next samples (each at most one frame).

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "flatsight/recording/mcap_writer.hpp"

namespace flatsight::recorder {

/// How a topic is described in a recording (MCAP schema).
struct TopicSchema {
  std::string schema_name;  ///< e.g. "flatsight::idl::Frame"
  std::string schema_text;  ///< the IDL text (schema encoding "omgidl")
};

/// When recordings start and stop.
enum class Mode {
  manual,     ///< on commands only
  per_strip,  ///< also at each strip's head event, until its tail event (one file per strip)
};

struct RecorderOptions {
  std::string recordings_dir = "/var/lib/flatsight/recordings";
  /// Topics recorded when a start command names none (and held in the pre-trigger buffer).
  std::vector<std::string> topics = {"flatsight/frames", "flatsight/speed"};
  /// Every topic a recording may hold, with its schema; a start naming another is refused.
  std::map<std::string, TopicSchema> known_topics;
  std::string frames_topic = "flatsight/frames";  ///< the topic whose samples are Frames
  Mode mode = Mode::manual;

  int workers = 2;            ///< compression threads
  /// Niceness added to the compression threads (0..19): receiving, serialising and writing go
  /// first, so a machine short of CPU stores more frames RAW instead of dropping any.
  int compression_nice = 10;
  int zlib_level = 1;         ///< ISA-L igzip level, 0..3
  /// Frames waiting for or in compression; a frame beyond this is stored RAW.
  std::size_t compress_backlog = 8;
  std::size_t queue_items = 256;            ///< samples waiting for the writer; beyond: dropped
  std::uint64_t queue_bytes = 512ull << 20;  ///< bytes of those samples; beyond: dropped

  double pre_trigger_s = 0.0;  ///< seconds kept in memory while idle; 0: off
  std::uint64_t pre_trigger_max_bytes = 1ull << 30;  ///< bound of that buffer

  std::uint64_t rotate_bytes = 0;  ///< a new part once the file reaches this size; 0: never
  double rotate_s = 0.0;           ///< a new part after this many seconds; 0: never
  std::uint64_t min_free_bytes = 1ull << 30;  ///< below this free space: refuse to start, stop
  std::uint64_t quota_bytes = 0;  ///< the directory's .mcap files above this: oldest deleted; 0: off

  recording::McapWriterOptions writer;  ///< chunk size, fsync policy

  // Metadata written into every file.
  std::string software_version;
  std::string host;
  std::string calibration_file;                      ///< empty: no flatsight.calibration record
  std::map<std::string, std::string> config_files;  ///< service -> configuration file path

  /// True when the options can be used; otherwise *error names the option.
  bool validate(std::string* error) const;
};

/// `unknown`: an action this recorder does not know (refused with the reason in the status).
enum class Action { start, stop, split, query, start_playback, stop_playback, unknown };

/// A command, as received on flatsight/recorder/command.
struct Command {
  std::uint64_t id = 0;
  Action action = Action::query;
  std::string file;                 ///< start: a file name inside the recordings directory
  std::string name;                 ///< start: the recording's name
  std::vector<std::string> topics;  ///< start: empty: the configured ones
  std::string origin;               ///< who asked
  /// start: why, as a kind, written into the file's metadata as its `reason`.
  enum class Reason { command, plc } reason = Reason::command;
};

enum class State { idle, recording, failed };

/// What flatsight/recorder/status reports.
struct Status {
  std::uint64_t command_id = 0;  ///< last command answered
  bool command_refused = false;
  std::string message;  ///< the answer to that command
  State state = State::idle;
  std::string mode;  ///< "manual", "per-strip", "+pre-trigger" appended when on
  std::string file;  ///< the file being written, or the last one
  std::string name;
  std::string topics;  ///< comma-separated
  std::uint32_t part = 0;
  std::uint64_t frames = 0;    ///< frames in the current (or last) file
  std::uint64_t messages = 0;  ///< messages in the current (or last) file
  std::uint64_t bytes = 0;     ///< bytes of the current (or last) file
  double compression_ratio = 0.0;  ///< raw / stored pixel bytes in the file; 0 before a frame
  double duration_s = 0.0;
  std::uint64_t free_disk_bytes = 0;
  std::string last_error;
  std::uint64_t files = 0;  ///< files completed since start-up
  double pre_trigger_s = 0.0;
  std::uint64_t pre_trigger_bytes = 0;
  // Counters since start-up.
  std::uint64_t dropped = 0;         ///< samples dropped here (dropped_queue) and before (set_external_dropped)
  std::uint64_t dropped_queue = 0;   ///< of those, dropped here: the writer's queue full
  std::uint64_t frames_zlib = 0;     ///< frames stored compressed
  std::uint64_t frames_raw = 0;      ///< frames stored as received, RAW
  std::uint64_t frames_raw_behind = 0;  ///< of the frames handed over, those that found the compression backlog full
  std::uint64_t frames_raw_taken = 0;   ///< those taken back from compression (queue half full behind them)
  std::uint64_t buffers_allocated = 0;  ///< take_buffer() calls that found no buffer to reuse
  std::uint64_t frames_received = 0;
  std::uint64_t bytes_total = 0;     ///< bytes written to every file
  std::uint64_t quota_deleted = 0;   ///< files deleted by the quota
  std::size_t queue_depth = 0;       ///< samples waiting for the writer now
  std::size_t queue_high_water = 0;
  std::size_t compress_depth = 0;    ///< frames waiting for or in compression now
  std::uint64_t version = 0;  ///< rises on every change worth a status message
};

/// The recorder. See the file comment for threads and memory.
class Recorder {
 public:
  explicit Recorder(RecorderOptions options);
  ~Recorder();  ///< stops the threads; a recording is closed whole
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  /// Hands one sample over (any thread, never blocks). `log_time_ns`: CLOCK_REALTIME when received;
  /// `publish_time_ns`: the sample's own stamp. Samples of topics not being recorded (or buffered)
  /// are ignored; a full queue drops the sample and counts it.
  void submit(const std::string& topic, std::vector<std::uint8_t>&& cdr, std::int64_t log_time_ns,
              std::int64_t publish_time_ns);

  /// A buffer for the next sample's bytes (any thread): one the writer thread is done with when
  /// there is one (at most `kBufferPool` are kept), else an empty vector. Saves an allocation, its
  /// page faults and its zeroing per frame.
  std::vector<std::uint8_t> take_buffer();
  static constexpr std::size_t kBufferPool = 32;
  /// The size of the frames arriving (any thread, also while idle): while idle the writer thread
  /// fills the buffer pool with buffers of that size, touched once, so that a recording's first
  /// frames do not each allocate and fault in a fresh buffer while the writer's first recycled ones
  /// are still to come.
  void frame_size_seen(std::size_t bytes) { frame_bytes_seen_.store(bytes, std::memory_order_relaxed); }

  /// True if a sample of `topic` would be taken now (recording it, or buffering it): lets the
  /// shell skip serialising samples nobody wants.
  bool wants(const std::string& topic) const;

  /// Queues a command; the writer thread answers it in the status (command_id, refused, message).
  void command(Command command);
  /// Answers a command the shell ran itself (playback) in the status, as the recorder's own answers.
  void answer_external(std::uint64_t id, bool refused, const std::string& message) { answer(id, refused, message); }
  /// Waits until the command `id` is answered (for tests and the shell); false on timeout.
  bool wait_answered(std::uint64_t id, std::chrono::milliseconds timeout);

  /// A strip's head (true) or tail (false) event: per-strip mode starts and stops files here; any
  /// recording gets a flatsight.strip record at the head.
  void strip_event(bool head, const std::string& strip_id, double length_m);
  /// The PLC's data of the next strip (flatsight/strip_data), kept for its flatsight.strip record.
  void strip_data(const std::string& strip_id, double width_mm, double thickness_mm);

  /// Samples lost before they reached submit() (DDS queues, DDS gaps): the shell's running total.
  void set_external_dropped(std::uint64_t total);

  /// The topics the shell has to subscribe now (configured ones, and those of the recording).
  std::vector<std::string> wanted_topics() const;

  Status status() const;

 private:
  struct Item;
  struct Strip;
  void worker_loop();
  /// Marks `item` to be stored as it came (RAW, or zlib if it came so), ready for the writer.
  static void store_as_received(Item& item);
  /// The writer's queue is half full (items or bytes): frames still to compress are stored RAW.
  bool under_pressure() const;  // caller holds mutex_
  void writer_loop();
  void handle(const Command& c);
  void handle_strip(bool head, const std::string& strip_id, double length_m);
  /// Starts a recording (not a part): checks, path, open. Empty string on success, else the reason.
  std::string start_recording(const std::string& file, const std::string& name, std::vector<std::string> topics,
                              const std::string& reason, const std::string& origin, std::uint64_t command_id);
  bool open_file(const std::string& path, std::string* error);
  void write_strip_metadata(const std::string& strip_id, double head_m);
  /// Closes the file. `reopening`: a new part follows at once (samples keep being accepted).
  void close_file(const std::string& why, bool reopening = false);
  void next_part(const char* why);
  void write_item(Item& item);
  void buffer_item(std::shared_ptr<Item> item);
  void fail(const std::string& error);
  void check_limits();
  void apply_quota();
  void answer(std::uint64_t id, bool refused, const std::string& message);
  void bump();  // status changed (caller holds status_mutex_)
  bool accepting(const std::string& topic) const;  // caller holds mutex_

  RecorderOptions options_;
  std::string mode_name_;

  // Queues (mutex_): the ordered samples, the frames to compress, the commands.
  mutable std::mutex mutex_;
  std::condition_variable work_cv_;    // workers
  std::condition_variable writer_cv_;  // writer thread
  std::deque<std::shared_ptr<Item>> ordered_;
  std::deque<std::shared_ptr<Item>> to_compress_;
  std::size_t compressing_ = 0;
  std::uint64_t queued_bytes_ = 0;
  /// A command or a strip event, run by the writer thread once every sample submitted before it
  /// (seq < barrier) is written.
  struct Control {
    enum class Kind { command, strip_head, strip_tail, strip_data } kind = Kind::command;
    Command command;
    std::string strip_id;
    double a = 0.0, b = 0.0;
    std::uint64_t barrier = 0;
  };
  std::deque<Control> controls_;
  bool control_running_ = false;  // the writer thread is running one (mutex_)
  std::uint64_t next_seq_ = 0;
  std::vector<std::string> active_topics_;  // being recorded (mutex_)
  bool recording_ = false;                  // mutex_
  bool stop_ = false;

  // Owned by the writer thread.
  recording::McapWriter writer_;
  std::map<std::string, std::uint16_t> channels_;
  std::map<std::string, std::uint32_t> sequences_;
  std::deque<std::shared_ptr<Item>> pre_trigger_;
  std::uint64_t pre_trigger_bytes_ = 0;
  std::string base_path_;  // of the recording (without .mcap), parts add _partN
  std::string reason_, origin_;
  std::uint64_t start_command_id_ = 0;
  bool per_strip_recording_ = false;
  std::string current_strip_;
  double current_strip_head_m_ = 0.0;
  std::string name_;
  std::uint32_t part_ = 0;
  std::vector<std::string> recording_topics_;
  std::string current_path_;
  std::map<std::string, std::pair<double, double>> strip_data_;  // id -> width, thickness
  std::chrono::steady_clock::time_point opened_at_{};
  std::chrono::steady_clock::time_point last_limits_check_{};
  std::uint64_t last_checked_bytes_ = 0;
  std::uint64_t raw_pixel_bytes_ = 0, stored_pixel_bytes_ = 0;

  std::atomic<std::size_t> frame_bytes_seen_{0};
  void fill_pool();  // writer thread, while idle
  std::mutex pool_mutex_;
  std::vector<std::vector<std::uint8_t>> pool_;  // buffers written out, for take_buffer()
  void recycle(std::vector<std::uint8_t>&& buffer);

  mutable std::mutex status_mutex_;
  std::condition_variable status_cv_;
  Status status_;
  std::uint64_t external_dropped_ = 0;
  std::atomic<std::uint64_t> dropped_{0}, frames_received_{0}, frames_raw_{0}, frames_zlib_{0};
  std::atomic<std::uint64_t> frames_raw_behind_{0}, frames_raw_taken_{0}, buffers_allocated_{0};
  std::size_t high_water_ = 0;

  std::vector<std::thread> workers_;
  std::thread writer_thread_;
};

/// Free bytes for an unprivileged writer on the file system of `path`; 0 if it cannot be read.
std::uint64_t free_disk_bytes(const std::string& path);

/// The file a start command asks for, as a path inside `dir`, or nothing with the reason in *error:
/// `file` must be a plain file name (or an absolute path directly in `dir`), not hidden, without
/// `..`; empty `file`: `<name>_<utc>.mcap` with the name sanitised (letters, digits, "-_." kept,
/// others "_"; empty: "recording"). ".mcap" is appended when missing.
std::optional<std::string> recording_path(const std::string& dir, const std::string& file, const std::string& name,
                                          std::int64_t utc_ns, std::string* error);

/// `text` with every character other than letters, digits, '-', '_' and '.' replaced by '_'.
std::string sanitise(const std::string& text);

/// UTC time as yyyymmddThhmmssZ (file names) or as ISO 8601 yyyy-mm-ddThh:mm:ss.mmmZ.
std::string utc_compact(std::int64_t utc_ns);
std::string utc_iso8601(std::int64_t utc_ns);

const char* to_string(State state);

}  // namespace flatsight::recorder
