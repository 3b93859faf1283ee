// flatsight recording info | check | recover: what a recording holds, whether it is whole, and a
// damaged one rewritten whole up to its damage (libs/recording, no DDS).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "flatsight/recording/recover.hpp"
#include "recording_file.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {

std::string human_bytes(std::uint64_t b) {
  char buf[32];
  if (b >= (1ull << 30)) {
    std::snprintf(buf, sizeof(buf), "%.2f GiB", static_cast<double>(b) / (1ull << 30));
  } else if (b >= (1ull << 20)) {
    std::snprintf(buf, sizeof(buf), "%.1f MiB", static_cast<double>(b) / (1ull << 20));
  } else if (b >= 1024) {
    std::snprintf(buf, sizeof(buf), "%.1f KiB", static_cast<double>(b) / 1024.0);
  } else {
    std::snprintf(buf, sizeof(buf), "%llu B", static_cast<unsigned long long>(b));
  }
  return buf;
}

void print_info(const RecordingSummary& s) {
  std::printf("file:        %s (%s)\n", s.path.c_str(), human_bytes(s.file_bytes).c_str());
  std::printf("state:       %s\n", s.status.ok() ? "complete" : recording::to_string(s.status.error));
  std::printf("library:     %s (profile %s)\n", s.library.c_str(), s.profile.c_str());
  std::printf("duration:    %.3f s, %llu messages in %llu chunks\n", s.duration_s(),
              static_cast<unsigned long long>(s.messages), static_cast<unsigned long long>(s.chunks));
  std::printf("channels:\n");
  for (const auto& c : s.channels) {
    std::printf("  %-28s %-34s %8llu messages %12s\n", c.topic.c_str(),
                (c.schema_name.empty() ? std::string("(no schema)") : c.schema_name).c_str(),
                static_cast<unsigned long long>(c.messages), human_bytes(c.bytes).c_str());
  }
  const FrameSummary& f = s.frames;
  if (f.frames > 0) {
    std::printf("frames:      %llu of %ux%u, %u bits, %.2f frames/s; %llu zlib, %llu raw",
                static_cast<unsigned long long>(f.frames), f.width, f.height, f.bits_per_pixel, s.frame_rate_hz,
                static_cast<unsigned long long>(f.zlib), static_cast<unsigned long long>(f.raw));
    if (f.undecodable > 0) std::printf(", %llu undecodable", static_cast<unsigned long long>(f.undecodable));
    std::printf("; compression %.3f (%s -> %s)\n", f.compression_ratio(), human_bytes(f.raw_bytes).c_str(),
                human_bytes(f.stored_bytes).c_str());
  }
  std::string strips;
  for (const auto& id : s.strips) strips += (strips.empty() ? "" : ", ") + id;
  std::printf("strips:      %s\n", strips.empty() ? "(none recorded)" : strips.c_str());
  for (const auto& m : s.metadata) {
    std::string line;
    for (const auto& [k, v] : m.entries) {
      const std::string value = k == "text" ? "(" + std::to_string(v.size()) + " bytes)" : v;
      line += (line.empty() ? "" : ", ") + k + "=" + value;
    }
    std::printf("metadata:    %s: %s\n", m.name.c_str(), line.c_str());
  }
  if (!s.status.ok()) {
    std::printf("damage:      %s\n", s.status.message.c_str());
  }
}

int run_info(const std::string& file, bool json) {
  const RecordingSummary s = summarize_recording(file, false);
  if (!s.has_header) {
    std::fprintf(stderr, "flatsight recording info: %s\n", s.status.message.c_str());
    return 1;
  }
  if (json) {
    std::printf("%s\n", to_json(s).dump(2).c_str());
  } else {
    print_info(s);
  }
  if (!s.status.ok()) {
    std::fprintf(stderr, "flatsight recording info: %s (what came before is shown; `flatsight recording "
                 "recover` rewrites it whole)\n", s.status.message.c_str());
  }
  return 0;
}

int run_check(const std::string& file) {
  const RecordingSummary s = summarize_recording(file, true);
  if (!s.has_header) {
    std::fprintf(stderr, "flatsight recording check: %s\n", s.status.message.c_str());
    return 1;
  }
  for (const auto& p : s.problems) std::fprintf(stderr, "flatsight recording check: %s\n", p.what.c_str());
  if (s.problem_count > s.problems.size()) {
    std::fprintf(stderr, "flatsight recording check: %s: %llu more frame(s) that do not decode\n", file.c_str(),
                 static_cast<unsigned long long>(s.problem_count - s.problems.size()));
  }
  if (!s.status.ok()) {
    std::fprintf(stderr, "flatsight recording check: %s\n", s.status.message.c_str());
    std::fprintf(stderr,
                 "flatsight recording check: %s: %llu messages in %llu chunks are good before the damage; "
                 "`flatsight recording recover` keeps them\n",
                 file.c_str(), static_cast<unsigned long long>(s.messages),
                 static_cast<unsigned long long>(s.chunks));
    return 1;
  }
  if (s.problem_count > 0) return 1;
  std::printf("%s: ok: %llu messages in %llu chunks, every CRC and every one of %llu frames good\n", file.c_str(),
              static_cast<unsigned long long>(s.messages), static_cast<unsigned long long>(s.chunks),
              static_cast<unsigned long long>(s.frames.frames));
  return 0;
}

int run_recover(const std::string& in, const std::string& out, bool force) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(out, ec)) {
    if (fs::equivalent(in, out, ec)) {
      std::fprintf(stderr, "flatsight recording recover: %s: OUT is the input file; give another name\n",
                   out.c_str());
      return 2;
    }
    if (!force) {
      std::fprintf(stderr, "flatsight recording recover: %s: exists; give --force to overwrite it\n", out.c_str());
      return 2;
    }
  }
  const recording::RecoverResult r = recording::recover(in, out);
  if (!r.status.ok()) {
    std::fprintf(stderr, "flatsight recording recover: %s\n", r.status.message.c_str());
    return 1;
  }
  if (r.damage.ok()) {
    std::printf("%s: the input was whole; ", in.c_str());
  } else {
    std::printf("%s: damage begins at offset %llu (%s): %s\n", in.c_str(),
                static_cast<unsigned long long>(r.damage.offset), recording::to_string(r.damage.error),
                r.damage.message.c_str());
  }
  std::printf("%s: kept %llu messages from %llu chunks, %llu schemas, %llu channels, %llu metadata records\n",
              out.c_str(), static_cast<unsigned long long>(r.messages_kept),
              static_cast<unsigned long long>(r.chunks_kept), static_cast<unsigned long long>(r.schemas_kept),
              static_cast<unsigned long long>(r.channels_kept), static_cast<unsigned long long>(r.metadata_kept));
  return 0;
}

}  // namespace

void add_recording_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand("recording", "Recordings (MCAP files, docs/recording.md): info, check, recover");
  verb->require_subcommand(1);

  auto info_file = std::make_shared<std::string>();
  auto info_json = std::make_shared<bool>(false);
  auto* info = verb->add_subcommand(
      "info",
      "Channels with their types, message counts and bytes, duration, frame rate, the frames' compression\n"
      "(raw size / stored size, zlib and raw counts), strips, metadata, complete or truncated.\n"
      "Exit 0 when the file is MCAP (a damaged one is described up to its damage), 1 otherwise.");
  info->add_option("FILE", *info_file, "recording (.mcap)")->required();
  info->add_flag("--json", *info_json, "print one JSON object (docs/recording.md)");
  info->callback([info_file, info_json, &exit_code] { exit_code = run_info(*info_file, *info_json); });

  auto check_file = std::make_shared<std::string>();
  auto* check = verb->add_subcommand(
      "check",
      "Reads the whole file: every record, every CRC, every frame inflated to its declared size.\n"
      "Exit 0 when all is good, 1 on damage, saying where (file and offset).");
  check->add_option("FILE", *check_file, "recording (.mcap)")->required();
  check->callback([check_file, &exit_code] { exit_code = run_check(*check_file); });

  auto in = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto force = std::make_shared<bool>(false);
  auto* rec = verb->add_subcommand(
      "recover",
      "Rewrites a truncated or damaged recording whole: every schema, channel, metadata record and\n"
      "message before the damage, with a fresh summary and footer. Says what was kept and where the\n"
      "damage began. Exit 0 when OUT was written, 1 when IN is not MCAP or OUT cannot be written.");
  rec->add_option("IN", *in, "the damaged recording")->required()->check(CLI::ExistingFile);
  rec->add_option("OUT", *out, "the recording to write (not IN)")->required();
  rec->add_flag("--force", *force, "overwrite OUT if it exists");
  rec->callback([in, out, force, &exit_code] { exit_code = run_recover(*in, *out, *force); });
}

}  // namespace flatsight::tools
