// mcap_sample write FILE: writes a sample recording with McapWriter (three channels, two schemas,
//   messages of 0 bytes to 2 MiB over many chunks, metadata).
// mcap_sample summary FILE: prints, as JSON, what McapReader finds in FILE, in the form
//   tests/system/mcap_npm_check.mjs prints for the MCAP TypeScript library's reader.
// mcap_sample recover IN OUT: recover(IN, OUT), prints what was kept and where the damage was.
#include <cstdio>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "flatsight/recording/mcap_reader.hpp"
#include "flatsight/recording/mcap_writer.hpp"
#include "flatsight/recording/recover.hpp"

using namespace flatsight::recording;

namespace {

std::vector<std::uint8_t> bytes_of(const std::string& s) { return {s.begin(), s.end()}; }

std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

int write_sample(const std::string& path) {
  McapWriter w;
  McapWriterOptions options;
  options.chunk_size_bytes = 256 * 1024;
  if (auto st = w.open(path, options); !st.ok()) {
    std::cerr << st.message << "\n";
    return 1;
  }
  const auto frame_schema = w.add_schema("flatsight::idl::Frame", "omgidl",
                                         bytes_of("module flatsight { module idl { struct Frame { unsigned long seq; sequence<octet> pixels; }; }; };"));
  const auto speed_schema = w.add_schema("flatsight::idl::SpeedSample", "omgidl",
                                         bytes_of("module flatsight { module idl { struct SpeedSample { double speed_mps; }; }; };"));
  const auto frames = w.add_channel(frame_schema, "flatsight/frames", "cdr", {{"qos", "best_effort"}});
  const auto speed = w.add_channel(speed_schema, "flatsight/speed", "cdr");
  const auto raw = w.add_channel(0, "flatsight/raw", "application/octet-stream");
  w.add_metadata("recording", {{"line", "test"}});
  std::uint32_t x = 1;
  for (std::uint32_t i = 0; i < 900; ++i) {
    const std::uint16_t ch = i % 3 == 0 ? frames : (i % 3 == 1 ? speed : raw);
    std::size_t size = i == 0 ? 0 : (i * 7919u) % 30000;
    if (i == 450) size = 2u << 20;
    std::vector<std::uint8_t> data(size);
    for (auto& b : data) b = static_cast<std::uint8_t>((x = x * 1664525u + 1013904223u) >> 24);
    const std::uint64_t t = 1'700'000'000'000'000'000ull + i * 25'000'000ull;
    if (auto st = w.write(ch, i, t, t - 1000, data); !st.ok()) {
      std::cerr << st.message << "\n";
      return 1;
    }
  }
  if (auto st = w.close(); !st.ok()) {
    std::cerr << st.message << "\n";
    return 1;
  }
  return 0;
}

int summary(const std::string& path) {
  McapReader r;
  const McapStatus st = r.open(path);
  std::map<std::uint16_t, std::pair<std::uint64_t, std::uint64_t>> per_channel;  // count, bytes
  std::uint64_t total = 0;
  const McapStatus read_status = r.for_each_message([&](const McapMessageView& m) {
    auto& [n, bytes] = per_channel[m.channel_id];
    ++n;
    bytes += m.data.size();
    ++total;
  });
  std::map<std::string, std::string> channels;  // by topic, as the checker sorts them
  for (const auto& [id, c] : r.channels()) {
    const auto schema = r.schemas().find(c.schema_id);
    const std::string schema_name = schema == r.schemas().end() ? "" : schema->second.name;
    const std::string schema_encoding = schema == r.schemas().end() ? "" : schema->second.encoding;
    channels[c.topic] = "{\"topic\":" + json_string(c.topic) +
                        ",\"message_encoding\":" + json_string(c.message_encoding) +
                        ",\"schema_name\":" + json_string(schema_name) +
                        ",\"schema_encoding\":" + json_string(schema_encoding) +
                        ",\"message_count\":" + std::to_string(per_channel[id].first) +
                        ",\"bytes\":" + std::to_string(per_channel[id].second) + "}";
  }
  std::cout << "{\"channels\":[";
  bool first = true;
  for (const auto& [topic, json] : channels) {
    std::cout << (first ? "" : ",") << json;
    first = false;
  }
  const bool all = st.ok() && read_status.ok() && r.statistics() &&
                   r.statistics()->message_count == total;
  std::cout << "],\"message_count\":" << total << ",\"read_all\":" << (all ? "true" : "false")
            << ",\"crc_validated\":" << (st.ok() ? "true" : "false") << "}\n";
  if (!st.ok()) std::cerr << st.message << "\n";
  return st.ok() ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 3 && std::string(argv[1]) == "write") return write_sample(argv[2]);
  if (argc == 3 && std::string(argv[1]) == "summary") return summary(argv[2]);
  if (argc == 4 && std::string(argv[1]) == "recover") {
    const RecoverResult r = recover(argv[2], argv[3]);
    if (!r.status.ok()) {
      std::cerr << r.status.message << "\n";
      return 1;
    }
    std::cout << "kept " << r.messages_kept << " messages of " << r.chunks_kept
              << " chunks; damage: " << (r.damage.ok() ? "none" : r.damage.message) << "\n";
    return 0;
  }
  std::cerr << "usage: mcap_sample write|summary FILE, mcap_sample recover IN OUT\n";
  return 2;
}
