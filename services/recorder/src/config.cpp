#include "flatsight/recorder/config.hpp"

#include <algorithm>
#include <filesystem>

#include "flatsight/common/config.hpp"

namespace flatsight::recorder {

namespace {

std::string relative_to(const std::string& config_file, const std::string& path) {
  if (path.empty() || config_file.empty() || std::filesystem::path(path).is_absolute()) return path;
  return (std::filesystem::path(config_file).parent_path() / path).lexically_normal().string();
}

constexpr double kMiB = 1024.0 * 1024.0;

}  // namespace

bool load_config(const std::string& path, const std::vector<std::string>& topics, RecorderConfig& out,
                 std::vector<std::string>* errors) {
  auto config = path.empty() ? common::Config::empty("(defaults)") : common::Config::load_file(path);
  out.file = config.name();
  const std::string base = path;
  if (!config.error()) {
    auto& r = out.recorder;
    r.recordings_dir = relative_to(base, config.string("recordings_dir", r.recordings_dir));
    if (r.recordings_dir.empty()) config.fail("recordings_dir", "a directory", "nothing");
    r.topics = config.strings("topics", r.topics);
    if (r.topics.empty()) config.fail("topics", "at least one topic", "an empty list");
    for (std::size_t i = 0; i < r.topics.size(); ++i) {
      if (std::find(topics.begin(), topics.end(), r.topics[i]) == topics.end()) {
        config.fail("topics[" + std::to_string(i) + "]", "a flatsight topic (flatsight topics lists them)",
                    "'" + r.topics[i] + "'");
      }
    }
    r.mode = config.choice("mode", "manual", {"manual", "per-strip"}) == "per-strip" ? Mode::per_strip : Mode::manual;
    r.pre_trigger_s = config.number("pre_trigger_s", r.pre_trigger_s, 0.0, 3600.0);
    r.pre_trigger_max_bytes = static_cast<std::uint64_t>(
        config.number("pre_trigger_max_mb", static_cast<double>(r.pre_trigger_max_bytes) / kMiB, 1.0, 1 << 20) * kMiB);

    const auto compression = config.section("compression");
    r.workers = static_cast<int>(compression.integer("workers", r.workers, 1, 64));
    r.zlib_level = static_cast<int>(compression.integer("level", r.zlib_level, 0, 3));
    r.compression_nice = static_cast<int>(compression.integer("nice", r.compression_nice, 0, 19));
    r.compress_backlog = static_cast<std::size_t>(
        compression.integer("backlog", static_cast<std::int64_t>(r.compress_backlog), 1, 4096));

    const auto queue = config.section("queue");
    r.queue_items = static_cast<std::size_t>(queue.integer("items", static_cast<std::int64_t>(r.queue_items), 1, 1 << 20));
    r.queue_bytes = static_cast<std::uint64_t>(
        queue.number("max_mb", static_cast<double>(r.queue_bytes) / kMiB, 8.0, 1 << 20) * kMiB);
    out.dds_queue_frames = static_cast<std::size_t>(
        queue.integer("dds_frames", static_cast<std::int64_t>(out.dds_queue_frames), 1, 4096));
    out.dds_queue_samples = static_cast<std::size_t>(
        queue.integer("dds_samples", static_cast<std::int64_t>(out.dds_queue_samples), 1, 1 << 20));

    out.receive_rt_priority = static_cast<int>(
        config.section("receive").integer("rt_priority", out.receive_rt_priority, 0, 99));

    const auto rotate = config.section("rotate");
    r.rotate_bytes = static_cast<std::uint64_t>(rotate.number("max_mb", 0.0, 0.0, 1 << 30) * kMiB);
    r.rotate_s = rotate.number("max_s", 0.0, 0.0, 1e7);
    r.min_free_bytes =
        static_cast<std::uint64_t>(config.number("min_free_mb", static_cast<double>(r.min_free_bytes) / kMiB, 0.0, 1 << 30) * kMiB);
    r.quota_bytes = static_cast<std::uint64_t>(config.number("quota_mb", 0.0, 0.0, 1 << 30) * kMiB);

    const auto file = config.section("file");
    r.writer.chunk_size_bytes = static_cast<std::uint64_t>(
        file.integer("chunk_size_kb", static_cast<std::int64_t>(r.writer.chunk_size_bytes / 1024), 4, 1 << 20) * 1024);
    r.writer.fsync = file.choice("fsync", "none", {"none", "every_chunk"}) == "every_chunk"
                         ? recording::FsyncPolicy::every_chunk
                         : recording::FsyncPolicy::none;
    r.writer.drop_behind = file.boolean("drop_behind", r.writer.drop_behind);
    r.writer.direct_io = file.boolean("direct_io", r.writer.direct_io);

    r.calibration_file = relative_to(base, config.string("calibration", ""));
    const auto configs = config.section("configs");
    for (const auto& service : configs.keys()) {
      const std::string file_path = configs.string(service, "");
      if (file_path.empty()) {
        configs.fail(service, "the path of that service's configuration file", "nothing");
        continue;
      }
      r.config_files[service] = relative_to(base, file_path);
    }
    const auto playback = config.section("playback");
    out.playback_flow_window = static_cast<int>(playback.integer("flow_window", out.playback_flow_window, 0, 64));
    out.playback_credit_timeout_s =
        playback.number("credit_timeout_s", out.playback_credit_timeout_s, 0.001, 3600.0);
    out.playback_frames_stored = playback.choice("frames", "raw", {"raw", "stored"}) == "stored";
    out.status_period_ms = static_cast<int>(config.integer("status_period_ms", out.status_period_ms, 50, 60000));
    out.health_period_ms =
        static_cast<int>(config.section("health").integer("period_ms", out.health_period_ms, 100, 60000));
    config.reject_unknown_keys();
  }
  if (errors != nullptr) *errors = config.errors();
  return config.errors().empty();
}

}  // namespace flatsight::recorder
