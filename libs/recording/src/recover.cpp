#include "flatsight/recording/recover.hpp"

#include "flatsight/recording/mcap_reader.hpp"

namespace flatsight::recording {

RecoverResult recover(const std::string& in, const std::string& out,
                      const McapWriterOptions& options) {
  RecoverResult result;
  McapReader reader;
  result.damage = reader.open(in);
  if (!reader.has_header()) {
    result.status = result.damage;
    if (result.status.ok()) result.status = {McapError::malformed, 0, in + ": no Header"};
    return result;
  }
  McapWriterOptions opts = options;
  opts.profile = reader.profile();
  McapWriter writer;
  if (auto st = writer.open(out, opts); !st.ok()) {
    result.status = st;
    return result;
  }
  for (const auto& [id, schema] : reader.schemas()) {
    if (auto st = writer.add_schema_with_id(id, schema.name, schema.encoding, schema.data); !st.ok()) {
      result.status = st;
      return result;
    }
    ++result.schemas_kept;
  }
  for (const auto& [id, channel] : reader.channels()) {
    if (auto st = writer.add_channel_with_id(id, channel.schema_id, channel.topic,
                                             channel.message_encoding, channel.metadata);
        !st.ok()) {
      result.status = st;
      return result;
    }
    ++result.channels_kept;
  }
  for (const auto& m : reader.metadata()) {
    writer.add_metadata(m.name, m.entries);
    ++result.metadata_kept;
  }
  McapStatus write_status;
  const McapStatus read_status = reader.for_each_message([&](const McapMessageView& m) {
    if (!write_status.ok()) return;
    write_status = writer.write(m.channel_id, m.sequence, m.log_time_ns, m.publish_time_ns, m.data);
    if (write_status.ok()) ++result.messages_kept;
  });
  const McapStatus close_status = writer.close();
  result.chunks_kept = reader.chunks().size();
  if (!read_status.ok()) result.status = read_status;
  else if (!write_status.ok()) result.status = write_status;
  else result.status = close_status;
  return result;
}

}  // namespace flatsight::recording
