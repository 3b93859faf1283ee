#include "flatsight/recording/mcap_writer.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <vector>

#include <zlib.h>

#include "mcap_format.hpp"

namespace flatsight::recording {

using mcap::Encoder;

bool McapWriterOptions::validate(std::string* error) const {
  if (use_chunks && chunk_size_bytes == 0) {
    if (error) *error = "chunk_size_bytes: expected > 0 when use_chunks";
    return false;
  }
  return true;
}

namespace {

// The most one write() call writes. This machine's kernel runs preempt=none: a thread inside a
// system call keeps its core until the call returns, even from a SCHED_FIFO thread that wakes for
// it, and a chunk's write() of 4 to 5 MiB took 4.3 ms (median) to 87 ms here while the chain
// measured at 250 frames/s beside the recorder (the page cache's new pages are initialised in it).
// In pieces of 256 KiB the extraction's profiles over 1 ms fell from 0.9-1.1 % to 0.1-0.4 % in
// that bench (docs/recording.md); the bytes written are the same. (Cutting sync_file_range() and
// posix_fadvise() the same way made it worse: the chain's publisher then woke up to 126 ms late.)
constexpr std::size_t kMaxSyscallBytes = 256u << 10;

struct SchemaEntry {
  std::uint16_t id;
  std::string name, encoding;
  std::vector<std::uint8_t> data;
};
struct ChannelEntry {
  std::uint16_t id, schema_id;
  std::string topic, encoding;
  std::map<std::string, std::string> metadata;
};
struct ChunkIndexEntry {
  std::uint64_t start_time, end_time, offset, length;
  std::map<std::uint16_t, std::uint64_t> index_offsets;
  std::uint64_t index_length, size;
};
struct MetadataIndexEntry {
  std::uint64_t offset, length;
  std::string name;
};

void encode_schema(Encoder& e, const SchemaEntry& s) {
  const auto at = e.begin_record(mcap::kSchema);
  e.u16(s.id);
  e.str(s.name);
  e.str(s.encoding);
  e.u32(static_cast<std::uint32_t>(s.data.size()));
  e.bytes(s.data);
  e.end_record(at);
}

void encode_channel(Encoder& e, const ChannelEntry& c) {
  const auto at = e.begin_record(mcap::kChannel);
  e.u16(c.id);
  e.u16(c.schema_id);
  e.str(c.topic);
  e.str(c.encoding);
  e.string_map(c.metadata);
  e.end_record(at);
}

}  // namespace

struct McapWriter::State {
  std::string path;
  McapWriterOptions options;
  int fd = -1;
  std::uint64_t pos = 0;        // bytes in the file
  std::uint32_t crc = 0;        // running CRC of the section being written
  McapStatus status;
  std::vector<SchemaEntry> schemas;
  std::vector<ChannelEntry> channels;
  std::map<std::uint16_t, std::size_t> channel_by_id;
  std::map<std::uint16_t, std::size_t> schema_by_id;
  std::uint16_t next_schema_id = 1, next_channel_id = 1;
  // The open chunk: its records, times and per-channel (log time, offset) entries.
  std::vector<std::uint8_t> chunk;
  std::uint64_t chunk_start = 0, chunk_end = 0, chunk_messages = 0;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index;
  // Summary material.
  std::vector<ChunkIndexEntry> chunk_indexes;
  std::vector<MetadataIndexEntry> metadata_indexes;
  std::uint64_t message_count = 0, start_time = 0, end_time = 0;
  std::map<std::uint16_t, std::uint64_t> channel_counts;

  McapStatus fail(McapError error, const std::string& what) {
    if (status.ok()) {
      status.error = error;
      status.offset = pos;
      status.message = path + ": offset " + std::to_string(pos) + ": " + what;
    }
    return status;
  }

  /// Appends `bytes` to the file (direct: to the staging buffer, until commit()). `bytes_crc`:
  /// their CRC32 when the caller has it already (a chunk's records), so that they are not run
  /// through the CRC a second time (combined with zlib's crc32_combine instead).
  McapStatus put(std::span<const std::uint8_t> bytes, const std::uint32_t* bytes_crc = nullptr) {
    if (!status.ok()) return status;
    crc = bytes_crc != nullptr ? static_cast<std::uint32_t>(::crc32_combine(crc, *bytes_crc, static_cast<z_off_t>(bytes.size())))
                               : mcap::crc32_update(crc, bytes);
    if (direct) {
      stage_append(bytes);
      pos += bytes.size();
      return status;
    }
    return write_all(fd, bytes.data(), bytes.size(), nullptr);
  }

  /// write() until every byte is written, at most kMaxSyscallBytes per call; pos advances by
  /// what was written. `at`: pwrite there.
  McapStatus write_all(int to, const std::uint8_t* data, std::size_t size, const std::uint64_t* at) {
    std::size_t done = 0;
    while (done < size) {
      const std::size_t piece = std::min(size - done, kMaxSyscallBytes);
      const ssize_t n = at != nullptr ? ::pwrite(to, data + done, piece, static_cast<off_t>(*at + done))
                                      : ::write(to, data + done, piece);
      if (n < 0) {
        if (errno == EINTR) continue;
        return fail(McapError::io, std::string("write failed: ") + std::strerror(errno));
      }
      done += static_cast<std::size_t>(n);
      if (at == nullptr) pos += static_cast<std::uint64_t>(n);
    }
    return status;
  }

  // Direct I/O (McapWriterOptions::direct_io): the file's bytes from stage_start (a multiple of
  // kAlign) to pos wait in `stage` (kAlign-aligned memory) until commit(), at the end of every call
  // that wrote records. commit() writes the whole kAlign blocks through `dfd` (O_DIRECT: no copy
  // into the page cache, whose cost per byte was most of the writer's CPU) and the last partial
  // block through `fd` (the page cache), so that the file holds every byte up to pos, as without
  // direct I/O; the next commit() writes that block again, whole, through `dfd`.
  static constexpr std::size_t kAlign = 4096;
  bool direct = false;
  int dfd = -1;
  std::uint8_t* stage = nullptr;
  std::size_t stage_size = 0, stage_capacity = 0;
  std::uint64_t stage_start = 0;

  void stage_append(std::span<const std::uint8_t> bytes) {
    if (stage_size + bytes.size() > stage_capacity) {
      std::size_t capacity = std::max<std::size_t>(stage_capacity * 2, 8u << 20);
      while (capacity < stage_size + bytes.size()) capacity *= 2;
      void* grown = nullptr;
      if (::posix_memalign(&grown, kAlign, capacity) != 0) throw std::bad_alloc();
      if (stage_size > 0) std::memcpy(grown, stage, stage_size);
      std::free(stage);
      stage = static_cast<std::uint8_t*>(grown);
      stage_capacity = capacity;
    }
    if (!bytes.empty()) std::memcpy(stage + stage_size, bytes.data(), bytes.size());
    stage_size += bytes.size();
  }

  McapStatus commit() {
    if (!direct || !status.ok() || stage_size == 0) return status;
    const std::size_t whole = stage_size / kAlign * kAlign;
    std::size_t done = 0;
    while (done < whole) {
      const ssize_t n = ::pwrite(dfd, stage + done, whole - done, static_cast<off_t>(stage_start + done));
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno == EINVAL) break;  // this file system takes no direct I/O after all
      if (n < 0) return fail(McapError::io, std::string("write failed: ") + std::strerror(errno));
      if (n == 0 || static_cast<std::size_t>(n) % kAlign != 0) {
        done += static_cast<std::size_t>(n);
        break;  // a short write of a partial block: the rest goes through the page cache
      }
      done += static_cast<std::size_t>(n);
    }
    if (done < whole) {
      // From here on without direct I/O: what is staged goes through the page cache.
      const std::uint64_t at = stage_start + done;
      if (!write_all(fd, stage + done, stage_size - done, &at).ok()) return status;
      end_direct();
      return status;
    }
    const std::uint64_t tail_at = stage_start + whole;
    if (!write_all(fd, stage + whole, stage_size - whole, &tail_at).ok()) return status;
    std::memmove(stage, stage + whole, stage_size - whole);
    stage_size -= whole;
    stage_start = tail_at;
    return status;
  }

  void end_direct() {
    direct = false;
    if (dfd >= 0) ::close(dfd);
    dfd = -1;
    std::free(stage);
    stage = nullptr;
    stage_size = stage_capacity = 0;
    // The buffered descriptor writes on at the end of the file.
    ::lseek(fd, static_cast<off_t>(pos), SEEK_SET);
  }

  ~State() {
    if (dfd >= 0) ::close(dfd);
    std::free(stage);
  }

  /// drop_behind: every 8 MiB, writeback of the new bytes starts and the pages before the last
  /// 16 MiB leave the page cache (advice only: errors are ignored, data is never lost by it).
  std::uint64_t dropped_to = 0, flushed_to = 0;
  void drop_behind() {
    constexpr std::uint64_t kStep = 8u << 20, kKeep = 16u << 20;
    if (direct || !options.drop_behind || pos - flushed_to < kStep) return;
    ::sync_file_range(fd, static_cast<off64_t>(flushed_to), static_cast<off64_t>(pos - flushed_to),
                      SYNC_FILE_RANGE_WRITE);
    flushed_to = pos;
    if (pos > kKeep + dropped_to) {
      const std::uint64_t to = pos - kKeep;
      ::posix_fadvise(fd, static_cast<off_t>(dropped_to), static_cast<off_t>(to - dropped_to), POSIX_FADV_DONTNEED);
      dropped_to = to;
    }
  }

  McapStatus sync() {
    if (status.ok() && ::fsync(fd) != 0)
      return fail(McapError::io, std::string("fsync failed: ") + std::strerror(errno));
    return status;
  }

  McapStatus flush_chunk() {
    if (chunk_messages == 0 && chunk.empty()) return status;
    std::vector<std::uint8_t> out;
    out.reserve(chunk.size() + 64 + chunk_index.size() * 64);
    Encoder e(out);
    const std::uint64_t chunk_offset = pos;
    const auto at = e.begin_record(mcap::kChunk);
    e.u64(chunk_start);
    e.u64(chunk_end);
    e.u64(chunk.size());
    const std::uint32_t records_crc = mcap::crc32_update(0, chunk);
    e.u32(records_crc);
    e.str("");
    e.u64(chunk.size());
    const std::size_t head = out.size();
    const std::uint64_t content = head - mcap::kRecordPrefix + chunk.size();
    for (int i = 0; i < 8; ++i) out[at + i] = static_cast<std::uint8_t>(content >> (8 * i));
    // The records themselves are written straight from the chunk buffer (no copy).
    std::vector<std::uint8_t> indexes;
    Encoder ie(indexes);
    ChunkIndexEntry ci{chunk_start, chunk_end, chunk_offset, head + chunk.size(), {}, 0,
                       chunk.size()};
    for (auto& [channel, entries] : chunk_index) {
      std::stable_sort(entries.begin(), entries.end(),
                       [](const auto& a, const auto& b) { return a.first < b.first; });
      ci.index_offsets[channel] = chunk_offset + ci.length + indexes.size();
      const auto iat = ie.begin_record(mcap::kMessageIndex);
      ie.u16(channel);
      ie.u32(static_cast<std::uint32_t>(entries.size() * 16));
      for (const auto& [t, off] : entries) {
        ie.u64(t);
        ie.u64(off);
      }
      ie.end_record(iat);
    }
    ci.index_length = indexes.size();
    put(std::span<const std::uint8_t>(out).first(head));
    put(chunk, &records_crc);
    put(indexes);
    commit();
    if (!status.ok()) return status;
    chunk_indexes.push_back(std::move(ci));
    chunk.clear();
    chunk_index.clear();
    chunk_messages = 0;
    if (options.fsync == FsyncPolicy::every_chunk) sync();
    drop_behind();
    return status;
  }
};

McapWriter::McapWriter() = default;

McapWriter::~McapWriter() {
  if (s_ && s_->fd >= 0) close();
}

McapStatus McapWriter::open(const std::string& path, const McapWriterOptions& options) {
  if (s_ && s_->fd >= 0) {
    return {McapError::invalid_argument, 0, path + ": writer already open on " + s_->path};
  }
  s_ = std::make_unique<State>();
  s_->path = path;
  s_->options = options;
  std::string error;
  if (!options.validate(&error)) {
    s_->status = {McapError::invalid_argument, 0, path + ": " + error};
    return s_->status;
  }
  if (s_->options.library.empty()) s_->options.library = std::string("flatsight ") + FLATSIGHT_VERSION;
  s_->fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (s_->fd < 0) {
    s_->status = {McapError::io, 0, path + ": cannot create: " + std::strerror(errno)};
    return s_->status;
  }
  if (s_->options.direct_io) {
    // A file system without direct I/O (tmpfs before Linux 6.6, some network ones) refuses the
    // flag here (or at the first write): the file is then written through the page cache.
    s_->dfd = ::open(path.c_str(), O_WRONLY | O_DIRECT | O_CLOEXEC);
    s_->direct = s_->dfd >= 0;
  }
  std::vector<std::uint8_t> out(mcap::kMagic.begin(), mcap::kMagic.end());
  Encoder e(out);
  const auto at = e.begin_record(mcap::kHeader);
  e.str(s_->options.profile);
  e.str(s_->options.library);
  e.end_record(at);
  s_->put(out);
  return s_->commit();
}

McapStatus McapWriter::add_schema_with_id(std::uint16_t id, std::string_view name,
                                          std::string_view encoding,
                                          std::span<const std::uint8_t> data) {
  if (!is_open()) return {McapError::invalid_argument, 0, "add_schema: writer not open"};
  if (!s_->status.ok()) return s_->status;
  if (id == 0 || s_->schema_by_id.count(id))
    return {McapError::invalid_argument, s_->pos,
            s_->path + ": add_schema: id " + std::to_string(id) + " is 0 or already used"};
  s_->schemas.push_back({id, std::string(name), std::string(encoding),
                         std::vector<std::uint8_t>(data.begin(), data.end())});
  s_->schema_by_id[id] = s_->schemas.size() - 1;
  if (id >= s_->next_schema_id) s_->next_schema_id = static_cast<std::uint16_t>(id + 1);
  std::vector<std::uint8_t> out;
  Encoder e(out);
  encode_schema(e, s_->schemas.back());
  s_->put(out);
  return s_->commit();
}

std::uint16_t McapWriter::add_schema(std::string_view name, std::string_view encoding,
                                     std::span<const std::uint8_t> data) {
  if (!is_open() || s_->next_schema_id == 0) return 0;
  const std::uint16_t id = s_->next_schema_id;
  return add_schema_with_id(id, name, encoding, data).ok() ? id : 0;
}

McapStatus McapWriter::add_channel_with_id(std::uint16_t id, std::uint16_t schema_id,
                                           std::string_view topic,
                                           std::string_view message_encoding,
                                           const std::map<std::string, std::string>& metadata) {
  if (!is_open()) return {McapError::invalid_argument, 0, "add_channel: writer not open"};
  if (!s_->status.ok()) return s_->status;
  if (s_->channel_by_id.count(id))
    return {McapError::invalid_argument, s_->pos,
            s_->path + ": add_channel: id " + std::to_string(id) + " already used"};
  if (schema_id != 0 && !s_->schema_by_id.count(schema_id))
    return {McapError::invalid_argument, s_->pos,
            s_->path + ": add_channel: unknown schema id " + std::to_string(schema_id)};
  s_->channels.push_back(
      {id, schema_id, std::string(topic), std::string(message_encoding), metadata});
  s_->channel_by_id[id] = s_->channels.size() - 1;
  if (id >= s_->next_channel_id) s_->next_channel_id = static_cast<std::uint16_t>(id + 1);
  std::vector<std::uint8_t> out;
  Encoder e(out);
  encode_channel(e, s_->channels.back());
  s_->put(out);
  return s_->commit();
}

std::uint16_t McapWriter::add_channel(std::uint16_t schema_id, std::string_view topic,
                                      std::string_view message_encoding,
                                      const std::map<std::string, std::string>& metadata) {
  if (!is_open() || s_->next_channel_id == 0) return 0;
  const std::uint16_t id = s_->next_channel_id;
  return add_channel_with_id(id, schema_id, topic, message_encoding, metadata).ok() ? id : 0;
}

McapStatus McapWriter::write(std::uint16_t channel_id, std::uint32_t sequence,
                             std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                             std::span<const std::uint8_t> data) {
  if (!is_open()) return {McapError::invalid_argument, 0, "write: writer not open"};
  State& s = *s_;
  if (!s.status.ok()) return s.status;
  if (!s.channel_by_id.count(channel_id))
    return {McapError::invalid_argument, s.pos,
            s.path + ": write: unknown channel id " + std::to_string(channel_id)};
  std::vector<std::uint8_t> loose;
  std::vector<std::uint8_t>& out = s.options.use_chunks ? s.chunk : loose;
  const std::uint64_t offset = out.size();
  Encoder e(out);
  const auto at = e.begin_record(mcap::kMessage);
  e.u16(channel_id);
  e.u32(sequence);
  e.u64(log_time_ns);
  e.u64(publish_time_ns);
  e.bytes(data);
  e.end_record(at);
  if (s.message_count == 0 || log_time_ns < s.start_time) s.start_time = log_time_ns;
  if (s.message_count == 0 || log_time_ns > s.end_time) s.end_time = log_time_ns;
  ++s.message_count;
  ++s.channel_counts[channel_id];
  if (!s.options.use_chunks) {
    s.put(loose);
    return s.commit();
  }
  if (s.chunk_messages == 0 || log_time_ns < s.chunk_start) s.chunk_start = log_time_ns;
  if (s.chunk_messages == 0 || log_time_ns > s.chunk_end) s.chunk_end = log_time_ns;
  ++s.chunk_messages;
  s.chunk_index[channel_id].emplace_back(log_time_ns, offset);
  if (s.chunk.size() >= s.options.chunk_size_bytes) return s.flush_chunk();
  return s.status;
}

McapStatus McapWriter::add_metadata(std::string_view name,
                                    const std::map<std::string, std::string>& entries) {
  if (!is_open()) return {McapError::invalid_argument, 0, "add_metadata: writer not open"};
  if (!s_->status.ok()) return s_->status;
  std::vector<std::uint8_t> out;
  Encoder e(out);
  const auto at = e.begin_record(mcap::kMetadata);
  e.str(name);
  e.string_map(entries);
  e.end_record(at);
  s_->metadata_indexes.push_back({s_->pos, out.size(), std::string(name)});
  s_->put(out);
  return s_->commit();
}

McapStatus McapWriter::close() {
  if (!is_open()) return s_ ? s_->status : McapStatus{};
  State& s = *s_;
  s.flush_chunk();
  std::vector<std::uint8_t> out;
  Encoder e(out);
  // DataEnd carries the CRC of every byte before it.
  auto at = e.begin_record(mcap::kDataEnd);
  e.u32(s.crc);
  e.end_record(at);
  s.put(out);
  out.clear();

  const std::uint64_t summary_start = s.pos;
  s.crc = 0;  // from here: the summary CRC
  struct Group {
    std::uint8_t op;
    std::uint64_t start, length;
  };
  std::vector<Group> groups;
  auto group = [&](std::uint8_t op, auto&& encode) {
    const std::size_t before = out.size();
    encode();
    if (out.size() > before) groups.push_back({op, summary_start + before, out.size() - before});
  };
  group(mcap::kSchema, [&] {
    for (const auto& schema : s.schemas) encode_schema(e, schema);
  });
  group(mcap::kChannel, [&] {
    for (const auto& channel : s.channels) encode_channel(e, channel);
  });
  group(mcap::kStatistics, [&] {
    const auto sat = e.begin_record(mcap::kStatistics);
    e.u64(s.message_count);
    e.u16(static_cast<std::uint16_t>(s.schemas.size()));
    e.u32(static_cast<std::uint32_t>(s.channels.size()));
    e.u32(0);  // attachments
    e.u32(static_cast<std::uint32_t>(s.metadata_indexes.size()));
    e.u32(static_cast<std::uint32_t>(s.chunk_indexes.size()));
    e.u64(s.start_time);
    e.u64(s.end_time);
    e.u32(static_cast<std::uint32_t>(s.channel_counts.size() * 10));
    for (const auto& [channel, n] : s.channel_counts) {
      e.u16(channel);
      e.u64(n);
    }
    e.end_record(sat);
  });
  group(mcap::kChunkIndex, [&] {
    for (const auto& ci : s.chunk_indexes) {
      const auto cat = e.begin_record(mcap::kChunkIndex);
      e.u64(ci.start_time);
      e.u64(ci.end_time);
      e.u64(ci.offset);
      e.u64(ci.length);
      e.u32(static_cast<std::uint32_t>(ci.index_offsets.size() * 10));
      for (const auto& [channel, off] : ci.index_offsets) {
        e.u16(channel);
        e.u64(off);
      }
      e.u64(ci.index_length);
      e.str("");
      e.u64(ci.size);  // compressed size: no compression
      e.u64(ci.size);
      e.end_record(cat);
    }
  });
  group(mcap::kMetadataIndex, [&] {
    for (const auto& mi : s.metadata_indexes) {
      const auto mat = e.begin_record(mcap::kMetadataIndex);
      e.u64(mi.offset);
      e.u64(mi.length);
      e.str(mi.name);
      e.end_record(mat);
    }
  });
  const std::uint64_t summary_offset_start = summary_start + out.size();
  for (const auto& g : groups) {
    const auto oat = e.begin_record(mcap::kSummaryOffset);
    e.u8(g.op);
    e.u64(g.start);
    e.u64(g.length);
    e.end_record(oat);
  }
  at = e.begin_record(mcap::kFooter);
  e.u64(summary_start);
  e.u64(summary_offset_start);
  e.u32(0);
  e.end_record(at);
  // The summary CRC covers the summary and the Footer up to (not including) its CRC field.
  const std::uint32_t summary_crc =
      mcap::crc32_update(0, std::span<const std::uint8_t>(out).first(out.size() - 4));
  for (int i = 0; i < 4; ++i)
    out[out.size() - 4 + i] = static_cast<std::uint8_t>(summary_crc >> (8 * i));
  e.bytes(mcap::kMagic);
  s.put(out);
  s.commit();
  if (s.options.fsync == FsyncPolicy::every_chunk) s.sync();
  if (s.direct) s.end_direct();
  if (::close(s.fd) != 0 && s.status.ok())
    s.fail(McapError::io, std::string("close failed: ") + std::strerror(errno));
  s.fd = -1;
  return s.status;
}

const McapStatus& McapWriter::status() const {
  static const McapStatus kNotOpen{McapError::invalid_argument, 0, "writer never opened"};
  return s_ ? s_->status : kNotOpen;
}

std::uint64_t McapWriter::bytes_written() const { return s_ ? s_->pos : 0; }

bool McapWriter::is_open() const { return s_ && s_->fd >= 0; }

}  // namespace flatsight::recording
