#include "flatsight/recorder/recorder.hpp"

#include <sys/resource.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "flatsight/recorder/frame_cdr.hpp"
#include "flatsight/recording/frame_codec.hpp"

namespace flatsight::recorder {

namespace fsys = std::filesystem;

namespace {

std::int64_t wall_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& i : items) out += (out.empty() ? "" : ",") + i;
  return out;
}

std::string mib(std::uint64_t bytes) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f MiB", static_cast<double>(bytes) / (1 << 20));
  return text;
}

std::string number_text(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

bool read_text(const std::string& path, std::string& text) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream s;
  s << in.rdbuf();
  text = s.str();
  return true;
}

}  // namespace

struct Recorder::Item {
  std::uint64_t seq = 0;
  std::string topic;
  std::vector<std::uint8_t> bytes;
  std::int64_t log_ns = 0;
  std::int64_t publish_ns = 0;
  bool frame = false;
  bool ready = true;  // false while waiting for or in compression (mutex_)
  bool in_worker = false;  // a worker is reading its bytes (mutex_)
  bool taken_back = false;  // the writer stored it RAW before its worker was done (mutex_)
  enum class Stored { other, zlib, raw } stored = Stored::other;
  std::uint64_t raw_pixels = 0;     // bytes of the decoded pixels
  std::uint64_t stored_pixels = 0;  // bytes of the pixels as stored
};

const char* to_string(State state) {
  switch (state) {
    case State::idle: return "idle";
    case State::recording: return "recording";
    case State::failed: return "failed";
  }
  return "?";
}

bool RecorderOptions::validate(std::string* error) const {
  auto fail = [error](const std::string& why) {
    if (error != nullptr) *error = why;
    return false;
  };
  if (recordings_dir.empty()) return fail("recordings_dir: expected a directory, got nothing");
  if (topics.empty()) return fail("topics: expected at least one topic");
  for (const auto& t : topics) {
    if (known_topics.count(t) == 0) return fail("topics: '" + t + "' is not a flatsight topic");
  }
  if (workers < 1 || workers > 64) return fail("workers: expected 1 to 64");
  if (compression_nice < 0 || compression_nice > 19) return fail("compression_nice: expected 0 to 19");
  if (zlib_level < 0 || zlib_level > 3) return fail("zlib_level: expected 0 to 3");
  if (compress_backlog < 1) return fail("compress_backlog: expected at least 1");
  if (queue_items < 1) return fail("queue_items: expected at least 1");
  if (queue_bytes < (8u << 20)) return fail("queue_bytes: expected at least 8 MiB (one 2048 x 2048 x 2 frame)");
  if (pre_trigger_s < 0.0 || pre_trigger_s > 3600.0) return fail("pre_trigger_s: expected 0 to 3600 s");
  if (rotate_s < 0.0) return fail("rotate_s: expected 0 (off) or more seconds");
  return writer.validate(error);
}

Recorder::Recorder(RecorderOptions options) : options_(std::move(options)) {
  mode_name_ = options_.mode == Mode::per_strip ? "per-strip" : "manual";
  if (options_.pre_trigger_s > 0.0) mode_name_ += "+pre-trigger";
  status_.mode = mode_name_;
  status_.topics = join(options_.topics);
  status_.free_disk_bytes = free_disk_bytes(options_.recordings_dir);
  for (int i = 0; i < options_.workers; ++i) workers_.emplace_back([this] { worker_loop(); });
  writer_thread_ = std::thread([this] { writer_loop(); });
}

Recorder::~Recorder() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  writer_cv_.notify_all();
  work_cv_.notify_all();
  writer_thread_.join();
  for (auto& w : workers_) w.join();
}

bool Recorder::accepting(const std::string& topic) const {
  // While a command or strip event waits for the writer thread, samples are taken: the writer
  // decides, in order, whether they belong to the file that command opens (or are discarded).
  if (!controls_.empty() || control_running_) return options_.known_topics.count(topic) != 0;
  const auto& topics = recording_ ? active_topics_ : options_.topics;
  if (!recording_ && options_.pre_trigger_s <= 0.0) return false;
  return std::find(topics.begin(), topics.end(), topic) != topics.end();
}

bool Recorder::wants(const std::string& topic) const {
  std::lock_guard lock(mutex_);
  return !stop_ && accepting(topic);
}

void Recorder::store_as_received(Item& item) {
  FrameLayout layout;
  if (parse_frame_cdr(item.bytes, layout, nullptr)) {
    item.stored = layout.encoding == kFrameEncodingRaw ? Item::Stored::raw : Item::Stored::zlib;
    item.raw_pixels =
        layout.encoding == kFrameEncodingRaw ? layout.pixels_size : static_cast<std::uint64_t>(layout.height) * layout.step;
    item.stored_pixels = layout.pixels_size;
  } else {
    item.stored = Item::Stored::raw;
  }
  item.ready = true;
}

bool Recorder::under_pressure() const {
  return ordered_.size() * 2 >= options_.queue_items || queued_bytes_ * 2 >= options_.queue_bytes;
}

void Recorder::submit(const std::string& topic, std::vector<std::uint8_t>&& cdr, std::int64_t log_time_ns,
                      std::int64_t publish_time_ns) {
  const bool frame = topic == options_.frames_topic;
  {
    std::lock_guard lock(mutex_);
    if (stop_ || !accepting(topic)) return;
    if (frame) ++frames_received_;
    if (ordered_.size() >= options_.queue_items || queued_bytes_ + cdr.size() > options_.queue_bytes) {
      ++dropped_;
      return;
    }
    auto item = std::make_shared<Item>();
    item->seq = next_seq_++;
    item->topic = topic;
    item->bytes = std::move(cdr);
    item->log_ns = log_time_ns;
    item->publish_ns = publish_time_ns;
    item->frame = frame;
    if (frame) {
      if (to_compress_.size() + compressing_ < options_.compress_backlog && !under_pressure()) {
        item->ready = false;
        to_compress_.push_back(item);
        work_cv_.notify_one();
      } else {
        // Compression is behind: stored as received (RAW is lossless too), counted as such.
        store_as_received(*item);
        if (item->stored == Item::Stored::raw) ++frames_raw_behind_;
      }
    }
    queued_bytes_ += item->bytes.size();
    ordered_.push_back(std::move(item));
    high_water_ = std::max(high_water_, ordered_.size());
  }
  writer_cv_.notify_one();
}

std::vector<std::uint8_t> Recorder::take_buffer() {
  std::lock_guard lock(pool_mutex_);
  if (pool_.empty()) {
    ++buffers_allocated_;
    return {};
  }
  std::vector<std::uint8_t> buffer = std::move(pool_.back());
  pool_.pop_back();
  return buffer;
}

void Recorder::recycle(std::vector<std::uint8_t>&& buffer) {
  if (buffer.capacity() < (64u << 10) || buffer.capacity() > (16u << 20)) return;  // small ones are cheap
  std::lock_guard lock(pool_mutex_);
  if (pool_.size() < kBufferPool) pool_.push_back(std::move(buffer));
}

void Recorder::fill_pool() {
  const std::size_t bytes = frame_bytes_seen_.load(std::memory_order_relaxed);
  if (bytes < (64u << 10) || bytes > (16u << 20)) return;  // as recycle() keeps them
  while (true) {
    {
      std::lock_guard lock(pool_mutex_);
      if (pool_.size() >= kBufferPool) return;
    }
    std::vector<std::uint8_t> buffer(bytes);  // zeroed: every page touched now, not at a frame
    std::lock_guard lock(pool_mutex_);
    pool_.push_back(std::move(buffer));
  }
}

void Recorder::worker_loop() {
  // Below the threads that receive and write: what these cannot compress in time is stored RAW.
  if (options_.compression_nice > 0 && setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), options_.compression_nice) != 0) {
    std::fprintf(stderr, "flatsight-recorder: cannot lower the compression threads' priority (nice %d)\n",
                 options_.compression_nice);
  }
  // The stream goes into `encoded`, kept at its largest size (nothing allocated or zeroed per frame).
  thread_local std::vector<std::uint8_t> encoded, rewritten;
  while (true) {
    std::shared_ptr<Item> item;
    {
      std::unique_lock lock(mutex_);
      work_cv_.wait(lock, [&] { return stop_ || !to_compress_.empty(); });
      if (to_compress_.empty()) return;
      item = std::move(to_compress_.front());
      to_compress_.pop_front();
      ++compressing_;
      item->in_worker = true;
    }
    // Read only here: the writer may take the frame back (stored RAW) while this runs; the result
    // is applied below, under the lock, only if it did not.
    FrameLayout layout;
    Item::Stored stored = Item::Stored::raw;
    std::uint64_t raw_pixels = 0, stored_pixels = 0;
    bool compressed = false;
    if (!parse_frame_cdr(item->bytes, layout, nullptr)) {
      stored = Item::Stored::raw;  // not a Frame we can read: kept as received
    } else if (layout.encoding != kFrameEncodingRaw) {
      stored = Item::Stored::zlib;  // arrived compressed: kept as it is
      raw_pixels = static_cast<std::uint64_t>(layout.height) * layout.step;
      stored_pixels = layout.pixels_size;
    } else if (const std::size_t n = [&] {
                 if (encoded.size() < recording::zlib_bound(layout.pixels_size)) {
                   encoded.resize(recording::zlib_bound(layout.pixels_size));
                 }
                 return recording::encode_zlib(
                     std::span<const std::uint8_t>(item->bytes.data() + layout.pixels_offset, layout.pixels_size),
                     std::span<std::uint8_t>(encoded), options_.zlib_level);
               }();
               n > 0) {
      rewrite_frame_cdr(item->bytes, layout, std::span<const std::uint8_t>(encoded.data(), n), kFrameEncodingZlib,
                        rewritten);
      compressed = true;
      stored = Item::Stored::zlib;
      raw_pixels = layout.pixels_size;
      stored_pixels = n;
    } else {
      stored = Item::Stored::raw;
      raw_pixels = stored_pixels = layout.pixels_size;
    }
    {
      std::lock_guard lock(mutex_);
      --compressing_;
      item->in_worker = false;
      if (!item->taken_back) {
        const std::size_t before = item->bytes.size();
        if (compressed) item->bytes.swap(rewritten);  // the raw buffer stays with this worker for the next frame
        queued_bytes_ = queued_bytes_ - before + item->bytes.size();
        item->stored = stored;
        item->raw_pixels = raw_pixels;
        item->stored_pixels = stored_pixels;
        item->ready = true;
      }
    }
    writer_cv_.notify_one();
  }
}

void Recorder::command(Command command) {
  {
    std::lock_guard lock(mutex_);
    Control c;
    c.command = std::move(command);
    c.barrier = next_seq_;
    controls_.push_back(std::move(c));
  }
  writer_cv_.notify_one();
}

void Recorder::strip_event(bool head, const std::string& strip_id, double length_m) {
  {
    std::lock_guard lock(mutex_);
    Control c;
    c.kind = head ? Control::Kind::strip_head : Control::Kind::strip_tail;
    c.strip_id = strip_id;
    c.a = length_m;
    c.barrier = next_seq_;
    controls_.push_back(std::move(c));
  }
  writer_cv_.notify_one();
}

void Recorder::strip_data(const std::string& strip_id, double width_mm, double thickness_mm) {
  {
    std::lock_guard lock(mutex_);
    Control c;
    c.kind = Control::Kind::strip_data;
    c.strip_id = strip_id;
    c.a = width_mm;
    c.b = thickness_mm;
    c.barrier = next_seq_;
    controls_.push_back(std::move(c));
  }
  writer_cv_.notify_one();
}

void Recorder::set_external_dropped(std::uint64_t total) {
  std::lock_guard lock(status_mutex_);
  if (total != external_dropped_) {
    external_dropped_ = total;
    bump();
  }
}

std::vector<std::string> Recorder::wanted_topics() const {
  std::lock_guard lock(mutex_);
  std::vector<std::string> out = options_.topics;
  for (const auto& t : active_topics_) {
    if (std::find(out.begin(), out.end(), t) == out.end()) out.push_back(t);
  }
  return out;
}

Status Recorder::status() const {
  Status s;
  {
    std::lock_guard lock(status_mutex_);
    s = status_;
    s.dropped = dropped_.load() + external_dropped_;
  }
  s.frames_received = frames_received_.load();
  s.frames_raw = frames_raw_.load();
  s.frames_zlib = frames_zlib_.load();
  s.dropped_queue = dropped_.load();
  s.frames_raw_behind = frames_raw_behind_.load();
  s.frames_raw_taken = frames_raw_taken_.load();
  s.buffers_allocated = buffers_allocated_.load();
  std::lock_guard lock(mutex_);
  s.queue_depth = ordered_.size();
  s.queue_high_water = high_water_;
  s.compress_depth = to_compress_.size() + compressing_;
  return s;
}

bool Recorder::wait_answered(std::uint64_t id, std::chrono::milliseconds timeout) {
  std::unique_lock lock(status_mutex_);
  return status_cv_.wait_for(lock, timeout, [&] { return status_.command_id == id; });
}

void Recorder::bump() {
  ++status_.version;
  status_cv_.notify_all();
}

void Recorder::answer(std::uint64_t id, bool refused, const std::string& message) {
  std::lock_guard lock(status_mutex_);
  status_.command_id = id;
  status_.command_refused = refused;
  status_.message = message;
  bump();
}

void Recorder::writer_loop() {
  std::unique_lock lock(mutex_);
  while (true) {
    if (!ordered_.empty() && !ordered_.front()->ready && under_pressure() &&
        (controls_.empty() || ordered_.front()->seq < controls_.front().barrier)) {
      // The queue is half full behind a frame still waiting for (or in) compression: it is stored
      // as received instead, so that RAW writing, cheaper than compressing, keeps up and nothing
      // is dropped while it can. A worker busy with it finishes and throws its result away.
      Item& head = *ordered_.front();
      if (!head.in_worker) {
        const auto at = std::find(to_compress_.begin(), to_compress_.end(), ordered_.front());
        if (at != to_compress_.end()) to_compress_.erase(at);
      }
      head.taken_back = true;
      store_as_received(head);
      if (head.stored == Item::Stored::raw) ++frames_raw_taken_;
    }
    const bool item_first = !ordered_.empty() && ordered_.front()->ready &&
                            (controls_.empty() || ordered_.front()->seq < controls_.front().barrier);
    if (item_first) {
      std::shared_ptr<Item> item = std::move(ordered_.front());
      ordered_.pop_front();
      queued_bytes_ -= item->bytes.size();
      lock.unlock();
      if (writer_.is_open()) {
        write_item(*item);
        bool reading = false;  // a worker still reads the bytes of a frame taken back from it
        if (item->taken_back) {
          std::lock_guard relock(mutex_);
          reading = item->in_worker;
        }
        if (!reading) recycle(std::move(item->bytes));
      } else {
        buffer_item(std::move(item));
      }
      check_limits();
      lock.lock();
      continue;
    }
    if (!controls_.empty() && (ordered_.empty() || ordered_.front()->seq >= controls_.front().barrier)) {
      Control c = std::move(controls_.front());
      controls_.pop_front();
      control_running_ = true;  // samples keep being taken until it has opened (or not) its file
      lock.unlock();
      switch (c.kind) {
        case Control::Kind::command: handle(c.command); break;
        case Control::Kind::strip_head: handle_strip(true, c.strip_id, c.a); break;
        case Control::Kind::strip_tail: handle_strip(false, c.strip_id, c.a); break;
        case Control::Kind::strip_data: strip_data_[c.strip_id] = {c.a, c.b}; break;
      }
      lock.lock();
      control_running_ = false;
      continue;
    }
    if (stop_ && ordered_.empty() && controls_.empty()) break;
    const bool idle = !recording_;
    lock.unlock();
    check_limits();
    // Idle, with frames arriving: the buffer pool is filled now (once), not when a start comes
    // (which would delay its answer by the faulting in of 32 frames).
    if (idle) fill_pool();
    lock.lock();
    writer_cv_.wait_for(lock, std::chrono::milliseconds(100), [&] {
      return stop_ || !controls_.empty() || (!ordered_.empty() && ordered_.front()->ready);
    });
  }
  lock.unlock();
  if (writer_.is_open()) close_file("");
}

void Recorder::buffer_item(std::shared_ptr<Item> item) {
  if (options_.pre_trigger_s <= 0.0) return;
  if (std::find(options_.topics.begin(), options_.topics.end(), item->topic) == options_.topics.end()) return;
  pre_trigger_bytes_ += item->bytes.size();
  const std::int64_t newest = item->log_ns;
  pre_trigger_.push_back(std::move(item));
  const auto window_ns = static_cast<std::int64_t>(options_.pre_trigger_s * 1e9);
  while (!pre_trigger_.empty() &&
         (newest - pre_trigger_.front()->log_ns > window_ns || pre_trigger_bytes_ > options_.pre_trigger_max_bytes)) {
    pre_trigger_bytes_ -= pre_trigger_.front()->bytes.size();
    pre_trigger_.pop_front();
  }
  std::lock_guard lock(status_mutex_);
  status_.pre_trigger_s = pre_trigger_.empty() ? 0.0 : static_cast<double>(newest - pre_trigger_.front()->log_ns) * 1e-9;
  status_.pre_trigger_bytes = pre_trigger_bytes_;
}

void Recorder::write_item(Item& item) {
  const auto channel = channels_.find(item.topic);
  if (channel == channels_.end()) return;  // a topic of the previous recording, still queued
  std::uint32_t& seq = sequences_[item.topic];
  const auto written = writer_.write(channel->second, seq, static_cast<std::uint64_t>(std::max<std::int64_t>(0, item.log_ns)),
                                     static_cast<std::uint64_t>(std::max<std::int64_t>(0, item.publish_ns)), item.bytes);
  if (!written.ok()) {
    fail("writing " + status_.file + ": " + written.message);
    return;
  }
  ++seq;
  if (item.frame) {
    if (item.stored == Item::Stored::zlib) {
      ++frames_zlib_;
    } else {
      ++frames_raw_;
    }
    raw_pixel_bytes_ += item.raw_pixels;
    stored_pixel_bytes_ += item.stored_pixels;
  }
  {
    std::lock_guard lock(status_mutex_);
    ++status_.messages;
    if (item.frame) ++status_.frames;
    const std::uint64_t now_bytes = writer_.bytes_written();
    status_.bytes_total += now_bytes - status_.bytes;
    status_.bytes = now_bytes;
    status_.compression_ratio =
        stored_pixel_bytes_ > 0 ? static_cast<double>(raw_pixel_bytes_) / static_cast<double>(stored_pixel_bytes_) : 0.0;
  }
  if (options_.rotate_bytes > 0 && writer_.bytes_written() >= options_.rotate_bytes) next_part("rotation by size");
}

void Recorder::check_limits() {
  const auto now = std::chrono::steady_clock::now();
  // Every 200 ms, and after every chunk written: a fast stream must not outrun the free-space margin.
  const std::uint64_t written = writer_.is_open() ? writer_.bytes_written() : 0;
  if (now - last_limits_check_ < std::chrono::milliseconds(200) && written == last_checked_bytes_) return;
  last_limits_check_ = now;
  last_checked_bytes_ = written;
  const std::uint64_t free_bytes = free_disk_bytes(options_.recordings_dir);
  {
    std::lock_guard lock(status_mutex_);
    status_.free_disk_bytes = free_bytes;
    if (writer_.is_open()) status_.duration_s = std::chrono::duration<double>(now - opened_at_).count();
  }
  if (!writer_.is_open()) return;
  if (free_bytes < options_.min_free_bytes) {
    // Stop while there is still room for the last chunk and the summary: the file stays whole.
    const std::string why = "free disk " + mib(free_bytes) + " in " + options_.recordings_dir + " below min_free " +
                            mib(options_.min_free_bytes) + ": recording stopped";
    close_file(why);
    std::lock_guard lock(status_mutex_);
    status_.state = State::failed;
    status_.last_error = why;
    bump();
    std::fprintf(stderr, "flatsight-recorder: %s\n", why.c_str());
    return;
  }
  if (options_.rotate_s > 0.0 && now - opened_at_ >= std::chrono::duration<double>(options_.rotate_s)) {
    next_part("rotation by duration");
  }
}

void Recorder::fail(const std::string& error) {
  if (writer_.is_open()) writer_.close();  // the error is sticky: the file stays readable up to its last chunk
  {
    std::lock_guard lock(mutex_);
    recording_ = false;
    active_topics_.clear();
  }
  channels_.clear();
  sequences_.clear();
  per_strip_recording_ = false;
  std::lock_guard lock(status_mutex_);
  status_.state = State::failed;
  status_.last_error = error;
  ++status_.files;
  bump();
  std::fprintf(stderr, "flatsight-recorder: %s\n", error.c_str());
}

void Recorder::next_part(const char* why) {
  close_file("", true);
  std::string error;
  ++part_;
  if (!open_file(base_path_ + "_part" + std::to_string(part_) + ".mcap", &error)) {
    fail(std::string(why) + ": " + error);
  }
}

void Recorder::close_file(const std::string& why, bool reopening) {
  const auto closed = writer_.close();
  if (!reopening) {
    std::lock_guard lock(mutex_);
    recording_ = false;
  }
  channels_.clear();
  sequences_.clear();
  {
    std::lock_guard lock(status_mutex_);
    ++status_.files;
    status_.state = State::idle;
    if (!closed.ok()) {
      status_.state = State::failed;
      status_.last_error = "closing " + status_.file + ": " + closed.message;
    } else if (!why.empty()) {
      status_.last_error = why;
    }
    bump();
  }
  if (!closed.ok()) std::fprintf(stderr, "flatsight-recorder: closing %s: %s\n", current_path_.c_str(), closed.message.c_str());
  apply_quota();
}

void Recorder::apply_quota() {
  if (options_.quota_bytes == 0) return;
  std::error_code ec;
  struct Entry {
    fsys::file_time_type time;
    std::uint64_t size;
    fsys::path path;
  };
  std::vector<Entry> entries;
  std::uint64_t total = 0;
  for (const auto& e : fsys::directory_iterator(options_.recordings_dir, ec)) {
    if (!e.is_regular_file(ec) || e.path().extension() != ".mcap") continue;
    const std::uint64_t size = e.file_size(ec);
    total += size;
    if (writer_.is_open() && e.path() == fsys::path(current_path_)) continue;  // never the open file
    entries.push_back({e.last_write_time(ec), size, e.path()});
  }
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) { return a.time < b.time; });
  for (const auto& e : entries) {
    if (total <= options_.quota_bytes) break;
    if (fsys::remove(e.path, ec)) {
      total -= e.size;
      std::fprintf(stderr, "flatsight-recorder: quota %s: deleted %s (%s)\n", mib(options_.quota_bytes).c_str(),
                   e.path.c_str(), mib(e.size).c_str());
      std::lock_guard lock(status_mutex_);
      ++status_.quota_deleted;
    }
  }
}

std::string Recorder::start_recording(const std::string& file, const std::string& name, std::vector<std::string> topics,
                                      const std::string& reason, const std::string& origin, std::uint64_t command_id) {
  if (writer_.is_open()) return "already recording to " + current_path_ + " (stop it first)";
  if (topics.empty()) topics = options_.topics;
  std::set<std::string> seen;
  for (const auto& t : topics) {
    if (options_.known_topics.count(t) == 0) {
      std::string known;
      for (const auto& [k, v] : options_.known_topics) known += (known.empty() ? "" : ", ") + k;
      return "unknown topic '" + t + "' (expected one of " + known + ")";
    }
    if (!seen.insert(t).second) return "topic '" + t + "' named twice";
  }
  std::string error;
  const auto path = recording_path(options_.recordings_dir, file, name, wall_ns(), &error);
  if (!path) return error;
  std::error_code ec;
  if (fsys::exists(*path, ec)) return "file " + *path + " exists already (recordings are never overwritten)";
  const std::uint64_t free_bytes = free_disk_bytes(options_.recordings_dir);
  if (free_bytes < options_.min_free_bytes) {
    return "free disk " + mib(free_bytes) + " in " + options_.recordings_dir + " below min_free " +
           mib(options_.min_free_bytes);
  }
  recording_topics_ = topics;
  reason_ = reason;
  origin_ = origin;
  start_command_id_ = command_id;
  name_ = name.empty() ? fsys::path(*path).stem().string() : name;
  base_path_ = path->substr(0, path->size() - 5);  // without ".mcap"
  part_ = 1;
  raw_pixel_bytes_ = stored_pixel_bytes_ = 0;
  if (!open_file(*path, &error)) return error;
  // What the pre-trigger buffer holds goes first: the file begins before the start.
  for (auto& item : pre_trigger_) write_item(*item);
  pre_trigger_.clear();
  pre_trigger_bytes_ = 0;
  {
    std::lock_guard lock(status_mutex_);
    status_.pre_trigger_s = 0.0;
    status_.pre_trigger_bytes = 0;
  }
  return {};
}

bool Recorder::open_file(const std::string& path, std::string* error) {
  const auto opened = writer_.open(path, options_.writer);
  if (!opened.ok()) {
    *error = opened.message;
    writer_.close();
    return false;
  }
  current_path_ = path;
  opened_at_ = std::chrono::steady_clock::now();
  const std::int64_t now = wall_ns();
  writer_.add_metadata("flatsight.recording", {{"software_version", options_.software_version},
                                               {"started_by", origin_},
                                               {"reason", reason_},
                                               {"command_id", std::to_string(start_command_id_)},
                                               {"name", name_},
                                               {"host", options_.host},
                                               {"started_utc", utc_iso8601(now)},
                                               {"topics", join(recording_topics_)}});
  if (!options_.calibration_file.empty()) {
    std::string text;
    if (!read_text(options_.calibration_file, text)) {
      std::fprintf(stderr, "flatsight-recorder: calibration file %s cannot be read: recorded without its text\n",
                   options_.calibration_file.c_str());
    }
    writer_.add_metadata("flatsight.calibration", {{"file", options_.calibration_file}, {"text", text}});
  }
  for (const auto& [service, file] : options_.config_files) {
    std::string text;
    if (!read_text(file, text)) {
      std::fprintf(stderr, "flatsight-recorder: configuration file %s of %s cannot be read: recorded without its text\n",
                   file.c_str(), service.c_str());
    }
    writer_.add_metadata("flatsight.config." + service, {{"file", file}, {"text", text}});
  }
  if (!current_strip_.empty()) write_strip_metadata(current_strip_, current_strip_head_m_);
  std::map<std::string, std::uint16_t> schemas;
  for (const auto& topic : recording_topics_) {
    const TopicSchema& schema = options_.known_topics.at(topic);
    auto found = schemas.find(schema.schema_name);
    if (found == schemas.end()) {
      const auto id = writer_.add_schema(
          schema.schema_name, "omgidl",
          std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(schema.schema_text.data()),
                                        schema.schema_text.size()));
      found = schemas.emplace(schema.schema_name, id).first;
    }
    channels_[topic] = writer_.add_channel(found->second, topic, "cdr");
    sequences_[topic] = 0;
  }
  if (!writer_.status().ok()) {
    *error = writer_.status().message;
    writer_.close();
    channels_.clear();
    return false;
  }
  {
    std::lock_guard lock(mutex_);
    recording_ = true;
    active_topics_ = recording_topics_;
  }
  std::lock_guard lock(status_mutex_);
  status_.state = State::recording;
  status_.file = path;
  status_.name = name_;
  status_.topics = join(recording_topics_);
  status_.part = part_;
  status_.frames = status_.messages = status_.bytes = 0;
  status_.bytes = writer_.bytes_written();
  status_.compression_ratio = 0.0;
  status_.duration_s = 0.0;
  status_.last_error.clear();
  bump();
  return true;
}

void Recorder::write_strip_metadata(const std::string& strip_id, double head_m) {
  std::string width, thickness;
  const auto data = strip_data_.find(strip_id);
  if (data != strip_data_.end()) {
    width = number_text(data->second.first);
    thickness = number_text(data->second.second);
  }
  writer_.add_metadata("flatsight.strip",
                       {{"strip_id", strip_id}, {"width_mm", width}, {"thickness_mm", thickness}, {"head_m", number_text(head_m)}});
}

void Recorder::handle_strip(bool head, const std::string& strip_id, double length_m) {
  if (head) {
    if (writer_.is_open() && per_strip_recording_) close_file("");  // the last strip's tail never came
    current_strip_ = strip_id;
    current_strip_head_m_ = length_m;
    if (writer_.is_open()) {
      write_strip_metadata(strip_id, length_m);
    } else if (options_.mode == Mode::per_strip) {
      const std::string error = start_recording("", strip_id, {}, "per-strip", "strip events", 0);
      if (error.empty()) {
        per_strip_recording_ = true;
      } else {
        std::lock_guard lock(status_mutex_);
        status_.last_error = "per-strip recording of " + strip_id + " not started: " + error;
        bump();
        std::fprintf(stderr, "flatsight-recorder: %s\n", status_.last_error.c_str());
      }
    }
    return;
  }
  if (writer_.is_open() && per_strip_recording_ && (strip_id == current_strip_ || strip_id.empty())) {
    close_file("");
    per_strip_recording_ = false;
  }
  current_strip_.clear();
}

void Recorder::handle(const Command& c) {
  switch (c.action) {
    case Action::start: {
      const std::string error = start_recording(c.file, c.name, c.topics,
                                                c.reason == Command::Reason::plc ? "plc" : "command", c.origin, c.id);
      if (!error.empty()) {
        answer(c.id, true, error);
      } else {
        per_strip_recording_ = false;
        answer(c.id, false, "recording to " + current_path_);
      }
      return;
    }
    case Action::stop: {
      if (!writer_.is_open()) {
        answer(c.id, false, "not recording");
        return;
      }
      const std::string file = current_path_;
      close_file("");
      per_strip_recording_ = false;
      answer(c.id, false, "stopped: " + file);
      return;
    }
    case Action::split: {
      if (!writer_.is_open()) {
        answer(c.id, true, "not recording: nothing to split");
        return;
      }
      const std::string file = current_path_;
      next_part("split");
      if (!writer_.is_open()) {
        answer(c.id, true, "split: " + status().last_error);
        return;
      }
      answer(c.id, false, "split: " + file + " closed, recording to " + current_path_);
      return;
    }
    case Action::query: answer(c.id, false, ""); return;
    case Action::start_playback:
    case Action::stop_playback:
      answer(c.id, true, "playback is not available in this recorder (use the acquisition's recording sources)");
      return;
    case Action::unknown: answer(c.id, true, "unknown command"); return;
  }
}

std::uint64_t free_disk_bytes(const std::string& path) {
  struct statvfs s {};
  if (statvfs(path.c_str(), &s) != 0) return 0;
  return static_cast<std::uint64_t>(s.f_bavail) * s.f_frsize;
}

std::string sanitise(const std::string& text) {
  std::string out = text;
  for (char& ch : out) {
    const auto u = static_cast<unsigned char>(ch);
    if (!(std::isalnum(u) || ch == '-' || ch == '_' || ch == '.')) ch = '_';
  }
  return out;
}

std::optional<std::string> recording_path(const std::string& dir, const std::string& file, const std::string& name,
                                          std::int64_t utc_ns, std::string* error) {
  auto refuse = [error](const std::string& why) {
    if (error != nullptr) *error = why;
    return std::optional<std::string>();
  };
  std::error_code ec;
  const fsys::path root = fsys::weakly_canonical(fsys::absolute(dir, ec), ec);
  if (ec) return refuse("recordings directory " + dir + ": " + ec.message());
  std::string base;
  if (file.empty()) {
    std::string n = sanitise(name);
    while (!n.empty() && n.front() == '.') n.erase(n.begin());
    if (n.empty()) n = "recording";
    if (n.size() > 120) n.resize(120);
    base = n + "_" + utc_compact(utc_ns) + ".mcap";
  } else {
    const fsys::path p(file);
    fsys::path leaf;
    if (p.is_absolute()) {
      // Absolute: only directly in the recordings directory (after resolving links and dots).
      const fsys::path parent = fsys::weakly_canonical(p.parent_path(), ec);
      if (ec || parent != root) {
        return refuse("file '" + file + "' is outside the recordings directory " + root.string());
      }
      leaf = p.filename();
    } else {
      for (const auto& part : p) {
        if (part == "..") return refuse("file '" + file + "': '..' is not allowed (recordings stay in " + root.string() + ")");
      }
      if (p.has_parent_path()) {
        return refuse("file '" + file + "': a file name without directories is expected (recordings stay in " +
                      root.string() + ")");
      }
      leaf = p;
    }
    const std::string l = leaf.string();
    if (l.empty() || l.front() == '.') return refuse("file '" + file + "': expected a file name not starting with '.'");
    if (sanitise(l) != l) {
      return refuse("file '" + file + "': only letters, digits, '-', '_' and '.' are allowed in a file name");
    }
    if (l.size() > 200) return refuse("file '" + file + "': longer than 200 characters");
    base = l.size() > 5 && l.substr(l.size() - 5) == ".mcap" ? l : l + ".mcap";
  }
  return (root / base).string();
}

std::string utc_compact(std::int64_t utc_ns) {
  const std::time_t t = static_cast<std::time_t>(utc_ns / 1000000000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char text[32];
  std::strftime(text, sizeof text, "%Y%m%dT%H%M%SZ", &tm);
  return text;
}

std::string utc_iso8601(std::int64_t utc_ns) {
  const std::time_t t = static_cast<std::time_t>(utc_ns / 1000000000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char text[40];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%S", &tm);
  char out[48];
  std::snprintf(out, sizeof out, "%s.%03dZ", text, static_cast<int>((utc_ns / 1000000) % 1000));
  return out;
}

}  // namespace flatsight::recorder
