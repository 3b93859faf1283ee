#include "flatsight/recording/mcap_reader.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <exception>

#include "mcap_format.hpp"

namespace flatsight::recording {

using mcap::Decoder;

namespace {

// A run of valid messages to read again: one chunk's records, or one loose Message record.
struct Item {
  bool chunk = false;
  std::uint64_t offset = 0;  // chunk: of its records; loose: of the Message record's content
  std::uint64_t length = 0;
  std::uint64_t chunk_offset = 0;
};

struct MessageFields {
  std::uint16_t channel = 0;
  std::uint32_t sequence = 0;
  std::uint64_t log_time = 0, publish_time = 0;
  std::span<const std::uint8_t> data;
};

bool parse_message(std::span<const std::uint8_t> content, MessageFields& m) {
  Decoder d(content);
  m.channel = d.u16();
  m.sequence = d.u32();
  m.log_time = d.u64();
  m.publish_time = d.u64();
  m.data = d.take(d.remaining());
  return d.ok();
}

bool parse_schema(std::span<const std::uint8_t> content, McapSchema& s) {
  Decoder d(content);
  s.id = d.u16();
  s.name = d.str();
  s.encoding = d.str();
  s.data = d.bytes32();
  return d.ok();
}

bool parse_channel(std::span<const std::uint8_t> content, McapChannel& c) {
  Decoder d(content);
  c.id = d.u16();
  c.schema_id = d.u16();
  c.topic = d.str();
  c.message_encoding = d.str();
  c.metadata = d.string_map();
  return d.ok();
}

}  // namespace

struct McapReader::State {
  std::string path;
  int fd = -1;
  std::uint64_t size = 0;
  McapStatus status;
  bool has_header = false, complete = false;
  std::string profile, library;
  std::map<std::uint16_t, McapSchema> schemas;
  std::map<std::uint16_t, McapChannel> channels;
  std::vector<McapMetadata> metadata;
  std::vector<McapChunkInfo> chunks;
  McapCounts counts;
  std::optional<McapStatistics> statistics;
  std::vector<Item> items;
  std::uint64_t chunk_indexes = 0;

  ~State() {
    if (fd >= 0) ::close(fd);
  }

  McapStatus fail(McapError error, std::uint64_t offset, const std::string& what) {
    status.error = error;
    status.offset = offset;
    status.message = path + ": offset " + std::to_string(offset) + ": " + what;
    return status;
  }

  bool read_at(std::uint64_t offset, std::uint64_t n, std::vector<std::uint8_t>& buf) const {
    buf.resize(static_cast<std::size_t>(n));
    std::uint64_t done = 0;
    while (done < n) {
      const ssize_t r = ::pread(fd, buf.data() + done, static_cast<std::size_t>(n - done),
                                static_cast<off_t>(offset + done));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) return false;
      done += static_cast<std::uint64_t>(r);
    }
    return true;
  }

  void count_message(const MessageFields& m) {
    if (counts.message_count == 0 || m.log_time < counts.message_start_time_ns)
      counts.message_start_time_ns = m.log_time;
    if (counts.message_count == 0 || m.log_time > counts.message_end_time_ns)
      counts.message_end_time_ns = m.log_time;
    ++counts.message_count;
    ++counts.channel_message_counts[m.channel];
  }

  // Defines a schema or channel met at `offset`; false (with status set) if inconsistent.
  // Two definitions of one id must be identical (spec); a schema with id 0 is ignored (spec).
  bool define_schema(McapSchema s, std::uint64_t offset) {
    if (s.id == 0) return true;
    const auto [it, added] = schemas.try_emplace(s.id, s);
    if (!added && (it->second.name != s.name || it->second.encoding != s.encoding ||
                   it->second.data != s.data)) {
      fail(McapError::malformed, offset,
           "schema " + std::to_string(s.id) + " is defined again, differently");
      return false;
    }
    return true;
  }
  bool define_channel(McapChannel c, std::uint64_t offset) {
    if (c.schema_id != 0 && !schemas.count(c.schema_id)) {
      fail(McapError::malformed, offset,
           "channel " + std::to_string(c.id) + " refers to schema " + std::to_string(c.schema_id) +
               ", not defined before it");
      return false;
    }
    const auto [it, added] = channels.try_emplace(c.id, c);
    if (!added && (it->second.schema_id != c.schema_id || it->second.topic != c.topic ||
                   it->second.message_encoding != c.message_encoding ||
                   it->second.metadata != c.metadata)) {
      fail(McapError::malformed, offset,
           "channel " + std::to_string(c.id) + " is defined again, differently");
      return false;
    }
    return true;
  }

  bool chunk_record(std::uint64_t offset, std::span<const std::uint8_t> content) {
    Decoder d(content);
    McapChunkInfo info;
    info.offset = offset;
    info.length = mcap::kRecordPrefix + content.size();
    info.message_start_time_ns = d.u64();
    info.message_end_time_ns = d.u64();
    const std::uint64_t uncompressed_size = d.u64();
    const std::uint32_t stored_crc = d.u32();
    const std::string compression = d.str();
    const std::uint64_t records_length = d.u64();
    const std::uint64_t records_at = d.pos();
    const auto records = d.take(records_length);
    if (!d.ok()) {
      fail(McapError::malformed, offset, "Chunk record fields overrun the record");
      return false;
    }
    if (!compression.empty()) {
      fail(McapError::unsupported, offset,
           "chunk compression '" + compression + "' is not supported (only uncompressed)");
      return false;
    }
    if (uncompressed_size != records.size()) {
      fail(McapError::malformed, offset,
           "chunk uncompressed size " + std::to_string(uncompressed_size) + " differs from its " +
               std::to_string(records.size()) + " bytes of records");
      return false;
    }
    if (stored_crc != 0) {
      const std::uint32_t computed = mcap::crc32_update(0, records);
      if (computed != stored_crc) {
        fail(McapError::crc_mismatch, offset,
             "chunk CRC mismatch (stored " + mcap::hex32(stored_crc) + ", computed " +
                 mcap::hex32(computed) + ")");
        return false;
      }
    }
    const std::uint64_t records_offset = offset + mcap::kRecordPrefix + records_at;
    // A chunk that fails leaves nothing behind: what it defined and counted is undone.
    std::vector<std::uint16_t> new_schemas, new_channels;
    auto saved_counts = counts;
    Decoder r(records);
    bool good = true;
    while (good && r.remaining() > 0) {
      const std::uint64_t at = records_offset + r.pos();
      const std::uint8_t op = r.u8();
      const std::uint64_t len = r.u64();
      const auto body = r.take(len);
      if (!r.ok()) {
        fail(McapError::malformed, at, "record inside the chunk at " + std::to_string(offset) +
                                           " overruns the chunk");
        good = false;
        break;
      }
      if (op == mcap::kSchema) {
        McapSchema s;
        if (!parse_schema(body, s)) {
          fail(McapError::malformed, at, "Schema fields overrun the record");
          good = false;
        } else {
          const bool known = schemas.count(s.id) != 0;
          const std::uint16_t id = s.id;
          good = define_schema(std::move(s), at);
          if (good && !known && schemas.count(id)) new_schemas.push_back(id);
        }
      } else if (op == mcap::kChannel) {
        McapChannel c;
        if (!parse_channel(body, c)) {
          fail(McapError::malformed, at, "Channel fields overrun the record");
          good = false;
        } else {
          const bool known = channels.count(c.id) != 0;
          const std::uint16_t id = c.id;
          good = define_channel(std::move(c), at);
          if (good && !known) new_channels.push_back(id);
        }
      } else if (op == mcap::kMessage) {
        MessageFields m;
        if (!parse_message(body, m)) {
          fail(McapError::malformed, at, "Message record shorter than its fixed fields");
          good = false;
        } else if (!channels.count(m.channel)) {
          fail(McapError::malformed, at,
               "message on channel " + std::to_string(m.channel) + ", not defined before it");
          good = false;
        } else {
          count_message(m);
          ++info.message_count;
        }
      } else {
        fail(McapError::malformed, at,
             std::string(mcap::op_name(op)) + " record (opcode " + mcap::hex8(op) +
                 ") is not allowed inside a chunk");
        good = false;
      }
    }
    if (!good) {
      for (const auto id : new_schemas) schemas.erase(id);
      for (const auto id : new_channels) channels.erase(id);
      counts = std::move(saved_counts);
      return false;
    }
    ++counts.chunk_count;
    chunks.push_back(info);
    items.push_back({true, records_offset, records.size(), offset});
    return true;
  }

  McapStatus scan() {
    struct stat st{};
    if (::fstat(fd, &st) != 0) return fail(McapError::io, 0, std::string("cannot stat: ") + std::strerror(errno));
    size = static_cast<std::uint64_t>(st.st_size);
    if (size == 0) {
      status = {McapError::empty, 0, path + ": empty file (0 bytes): not an MCAP file"};
      return status;
    }
    std::vector<std::uint8_t> buf;
    const std::uint64_t head = std::min<std::uint64_t>(size, mcap::kMagic.size());
    if (!read_at(0, head, buf)) return fail(McapError::io, 0, std::string("read failed: ") + std::strerror(errno));
    for (std::size_t i = 0; i < head; ++i) {
      if (buf[i] == mcap::kMagic[i]) continue;
      if (i == 5 && buf[i] >= '1' && buf[i] <= '9')
        return fail(McapError::unsupported_version, 5,
                    std::string("MCAP major version '") + static_cast<char>(buf[i]) +
                        "' is not supported (this reader reads version '0')");
      return fail(McapError::not_mcap, i, "not an MCAP file: bad magic");
    }
    if (head < mcap::kMagic.size())
      return fail(McapError::truncated, size, "file ends inside the magic (truncated)");

    std::uint32_t crc = mcap::crc32_update(0, buf);
    std::uint32_t summary_crc = 0;
    bool data_phase = true;
    std::uint64_t summary_start = 0;
    std::uint64_t pos = mcap::kMagic.size();
    std::vector<std::uint8_t> prefix, content;
    while (true) {
      if (pos == size)
        return fail(McapError::truncated, pos,
                    std::string("file ends without ") + (data_phase ? "DataEnd, summary and " : "") +
                        "Footer (truncated: the writer did not close it)");
      if (size - pos < mcap::kRecordPrefix)
        return fail(McapError::truncated, pos, "file ends inside a record's opcode and length (truncated)");
      if (!read_at(pos, mcap::kRecordPrefix, prefix))
        return fail(McapError::io, pos, std::string("read failed: ") + std::strerror(errno));
      Decoder pd(prefix);
      const std::uint8_t op = pd.u8();
      const std::uint64_t len = pd.u64();
      const std::uint64_t room = size - pos - mcap::kRecordPrefix;
      if (op == 0)
        return fail(McapError::malformed, pos, "invalid opcode 0x00 (zeroed or corrupt bytes)");
      if (len > room)
        return fail(McapError::truncated, pos,
                    std::string(mcap::op_name(op)) + " record (opcode " + mcap::hex8(op) + ") of " +
                        std::to_string(len) + " bytes extends past the end of the file (" +
                        std::to_string(room) + " bytes left)");
      if (!read_at(pos + mcap::kRecordPrefix, len, content))
        return fail(McapError::io, pos, std::string("read failed: ") + std::strerror(errno));
      const std::uint64_t next = pos + mcap::kRecordPrefix + len;
      const std::uint32_t crc_before = crc;
      if (data_phase) {
        crc = mcap::crc32_update(crc, prefix);
        crc = mcap::crc32_update(crc, content);
      } else if (op != mcap::kFooter) {
        summary_crc = mcap::crc32_update(summary_crc, prefix);
        summary_crc = mcap::crc32_update(summary_crc, content);
      }
      Decoder d(content);
      if (!has_header && op != mcap::kHeader)
        return fail(McapError::malformed, pos,
                    std::string("first record is ") + mcap::op_name(op) + ", expected Header");
      switch (op) {
        case mcap::kHeader: {
          if (has_header) return fail(McapError::malformed, pos, "a second Header record");
          profile = d.str();
          library = d.str();
          if (!d.ok()) return fail(McapError::malformed, pos, "Header fields overrun the record");
          has_header = true;
          break;
        }
        case mcap::kSchema: {
          McapSchema s;
          if (!parse_schema(content, s)) return fail(McapError::malformed, pos, "Schema fields overrun the record");
          if (!define_schema(std::move(s), pos)) return status;
          break;
        }
        case mcap::kChannel: {
          McapChannel c;
          if (!parse_channel(content, c)) return fail(McapError::malformed, pos, "Channel fields overrun the record");
          if (!define_channel(std::move(c), pos)) return status;
          break;
        }
        case mcap::kMessage: {
          if (!data_phase) return fail(McapError::malformed, pos, "Message record after DataEnd");
          MessageFields m;
          if (!parse_message(content, m))
            return fail(McapError::malformed, pos, "Message record shorter than its fixed fields");
          if (!channels.count(m.channel))
            return fail(McapError::malformed, pos,
                        "message on channel " + std::to_string(m.channel) + ", not defined before it");
          count_message(m);
          items.push_back({false, pos + mcap::kRecordPrefix, len, 0});
          break;
        }
        case mcap::kChunk:
          if (!data_phase) return fail(McapError::malformed, pos, "Chunk record after DataEnd");
          if (!chunk_record(pos, content)) return status;
          break;
        case mcap::kMessageIndex: {
          d.u16();
          const std::uint32_t n = d.u32();
          d.take(n);
          if (!d.ok() || n % 16 != 0)
            return fail(McapError::malformed, pos, "MessageIndex fields overrun the record");
          break;
        }
        case mcap::kMetadata: {
          McapMetadata m;
          m.name = d.str();
          m.entries = d.string_map();
          if (!d.ok()) return fail(McapError::malformed, pos, "Metadata fields overrun the record");
          if (data_phase) metadata.push_back(std::move(m));
          break;
        }
        case mcap::kDataEnd: {
          if (!data_phase) return fail(McapError::malformed, pos, "a second DataEnd record");
          const std::uint32_t stored = d.u32();
          if (!d.ok()) return fail(McapError::malformed, pos, "DataEnd record too short");
          if (stored != 0 && stored != crc_before)
            return fail(McapError::crc_mismatch, pos,
                        "data section CRC mismatch (stored " + mcap::hex32(stored) + ", computed " +
                            mcap::hex32(crc_before) + ")");
          data_phase = false;
          summary_start = next;
          break;
        }
        case mcap::kStatistics: {
          McapStatistics s;
          s.message_count = d.u64();
          s.schema_count = d.u16();
          s.channel_count = d.u32();
          s.attachment_count = d.u32();
          s.metadata_count = d.u32();
          s.chunk_count = d.u32();
          s.message_start_time_ns = d.u64();
          s.message_end_time_ns = d.u64();
          Decoder md(d.take(d.u32()));
          while (d.ok() && md.ok() && md.remaining() > 0) {
            const std::uint16_t channel = md.u16();
            const std::uint64_t n = md.u64();
            if (md.ok()) s.channel_message_counts[channel] = n;
          }
          if (!d.ok() || !md.ok()) return fail(McapError::malformed, pos, "Statistics fields overrun the record");
          statistics = std::move(s);
          break;
        }
        case mcap::kChunkIndex:
          ++chunk_indexes;
          break;
        case mcap::kFooter: {
          const std::uint64_t footer_summary_start = d.u64();
          d.u64();  // summary offset start
          const std::uint32_t stored = d.u32();
          if (!d.ok()) return fail(McapError::malformed, pos, "Footer record too short");
          summary_crc = mcap::crc32_update(summary_crc, prefix);
          summary_crc = mcap::crc32_update(summary_crc, std::span<const std::uint8_t>(content).first(16));
          if (size - next < mcap::kMagic.size())
            return fail(McapError::truncated, next, "file ends inside the closing magic (truncated)");
          if (size - next > mcap::kMagic.size())
            return fail(McapError::malformed, next,
                        std::to_string(size - next - mcap::kMagic.size()) + " bytes after the closing magic");
          std::vector<std::uint8_t> tail;
          if (!read_at(next, mcap::kMagic.size(), tail))
            return fail(McapError::io, next, std::string("read failed: ") + std::strerror(errno));
          if (!std::equal(tail.begin(), tail.end(), mcap::kMagic.begin()))
            return fail(McapError::malformed, next, "bad closing magic after the Footer");
          if (footer_summary_start != 0 && (data_phase || footer_summary_start != summary_start))
            return fail(McapError::malformed, pos,
                        "Footer summary start " + std::to_string(footer_summary_start) +
                            " is not where the summary begins (" + std::to_string(summary_start) + ")");
          if (footer_summary_start != 0 && stored != 0 && stored != summary_crc)
            return fail(McapError::crc_mismatch, pos,
                        "summary CRC mismatch (stored " + mcap::hex32(stored) + ", computed " +
                            mcap::hex32(summary_crc) + ")");
          if (statistics) {
            // An empty per-channel map means "not available"; channels listed with 0 are fine.
            std::map<std::uint16_t, std::uint64_t> listed;
            for (const auto& [channel, n] : statistics->channel_message_counts)
              if (n != 0) listed[channel] = n;
            if (statistics->message_count != counts.message_count)
              return fail(McapError::malformed, pos,
                          "Statistics count " + std::to_string(statistics->message_count) +
                              " messages, the data section holds " +
                              std::to_string(counts.message_count));
            if (!statistics->channel_message_counts.empty() && listed != counts.channel_message_counts)
              return fail(McapError::malformed, pos,
                          "Statistics' messages per channel differ from the data section's");
            if (statistics->chunk_count != counts.chunk_count)
              return fail(McapError::malformed, pos,
                          "Statistics count " + std::to_string(statistics->chunk_count) +
                              " chunks, the data section holds " + std::to_string(counts.chunk_count));
          }
          if (chunk_indexes != 0 && chunk_indexes != counts.chunk_count)
            return fail(McapError::malformed, pos,
                        std::to_string(chunk_indexes) + " ChunkIndex records for " +
                            std::to_string(counts.chunk_count) + " chunks");
          complete = true;
          status = {};
          return status;
        }
        default:
          break;  // Attachment, AttachmentIndex, MetadataIndex, SummaryOffset, unknown: skipped
      }
      pos = next;
    }
  }
};

McapReader::McapReader() : s_(std::make_unique<State>()) {}
McapReader::~McapReader() = default;

McapStatus McapReader::open(const std::string& path) {
  s_ = std::make_unique<State>();
  s_->path = path;
  try {
    s_->fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (s_->fd < 0) {
      s_->status = {McapError::io, 0, path + ": cannot open: " + std::strerror(errno)};
      return s_->status;
    }
    return s_->scan();
  } catch (const std::exception& e) {  // bad_alloc on a huge record, mostly
    return s_->fail(McapError::io, 0, std::string("cannot read: ") + e.what());
  }
}

const McapStatus& McapReader::status() const { return s_->status; }
bool McapReader::has_header() const { return s_->has_header; }
const std::string& McapReader::profile() const { return s_->profile; }
const std::string& McapReader::library() const { return s_->library; }
bool McapReader::complete() const { return s_->complete; }
const std::map<std::uint16_t, McapSchema>& McapReader::schemas() const { return s_->schemas; }
const std::map<std::uint16_t, McapChannel>& McapReader::channels() const { return s_->channels; }
const std::vector<McapMetadata>& McapReader::metadata() const { return s_->metadata; }
const std::vector<McapChunkInfo>& McapReader::chunks() const { return s_->chunks; }
const McapCounts& McapReader::counts() const { return s_->counts; }
const std::optional<McapStatistics>& McapReader::statistics() const { return s_->statistics; }

McapStatus McapReader::for_each_message(
    const std::function<void(const McapMessageView&)>& on_message) const {
  const State& s = *s_;
  std::vector<std::uint8_t> buf;
  auto fail = [&](std::uint64_t offset, const std::string& what) {
    return McapStatus{McapError::io, offset, s.path + ": offset " + std::to_string(offset) + ": " + what};
  };
  try {
    for (const Item& item : s.items) {
      if (!s.read_at(item.offset, item.length, buf)) return fail(item.offset, "read failed (file changed?)");
      McapMessageView view;
      MessageFields m;
      auto deliver = [&](std::span<const std::uint8_t> content, std::uint64_t at) {
        if (!parse_message(content, m)) return false;
        view.channel_id = m.channel;
        view.sequence = m.sequence;
        view.log_time_ns = m.log_time;
        view.publish_time_ns = m.publish_time;
        view.data = m.data;
        view.record_offset = at;
        view.chunk_offset = item.chunk_offset;
        on_message(view);
        return true;
      };
      if (!item.chunk) {
        if (!deliver(buf, item.offset - mcap::kRecordPrefix)) return fail(item.offset, "message changed");
        continue;
      }
      Decoder r(buf);
      while (r.remaining() > 0) {
        const std::uint64_t at = r.pos();
        const std::uint8_t op = r.u8();
        const auto body = r.take(r.u64());
        if (!r.ok()) return fail(item.offset + at, "chunk changed since open()");
        if (op == mcap::kMessage && !deliver(body, at)) return fail(item.offset + at, "message changed");
      }
    }
  } catch (const std::bad_alloc&) {
    return fail(0, "out of memory");
  }
  return {};
}

}  // namespace flatsight::recording
