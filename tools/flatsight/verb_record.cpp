// flatsight record: drives flatsight-recorder over flatsight/recorder/command from any host of the
// domain, and prints its answer from flatsight/recorder/status.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <random>
#include <string>

#include <flatsight/idl/RecorderPubSubTypes.h>

#include "dds_options.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/json.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

namespace {

struct RecordOptions {
  DdsOptions dds;
  double timeout_s = 10.0;
  std::string origin;
  bool json = false;
  std::string name;
  std::string topics;
  std::string file;
  std::string rate = "1";
  bool stop_playback = false;
};

std::string default_origin() {
  char host[256] = {};
  if (gethostname(host, sizeof host - 1) != 0) host[0] = '\0';
  const char* user = std::getenv("USER");
  return std::string("operator ") + (user != nullptr ? user : "?") + "@" + host;
}

std::string human_bytes(std::uint64_t b) {
  char text[32];
  if (b >= (1ull << 30)) {
    std::snprintf(text, sizeof text, "%.2f GiB", static_cast<double>(b) / (1ull << 30));
  } else {
    std::snprintf(text, sizeof text, "%.1f MiB", static_cast<double>(b) / (1ull << 20));
  }
  return text;
}

void print_status(const idl::RecorderStatus& s, bool json) {
  if (json) {
    std::printf("%s\n", dds::to_json(s).dump().c_str());
    return;
  }
  const char* state = s.state() == idl::RecorderState::IDLE        ? "IDLE"
                      : s.state() == idl::RecorderState::RECORDING ? "RECORDING"
                      : s.state() == idl::RecorderState::PLAYING   ? "PLAYING"
                                                                   : "FAILED";
  if (s.message().size() > 0) std::printf("%s%s\n", s.command_refused() ? "refused: " : "", s.message().c_str());
  std::printf("state      %s (mode %s)\n", state, s.mode().c_str());
  std::printf("file       %s%s\n", (s.file().size() == 0) ? "-" : s.file().c_str(),
              s.part() > 1 ? (" (part " + std::to_string(s.part()) + ")").c_str() : "");
  if (s.name().size() > 0) std::printf("name       %s\n", s.name().c_str());
  std::printf("topics     %s\n", s.topics().c_str());
  std::printf("frames     %llu (since start-up: %llu zlib, %llu raw), %llu messages, %s, %.1f s\n",
              static_cast<unsigned long long>(s.frames()), static_cast<unsigned long long>(s.frames_zlib()),
              static_cast<unsigned long long>(s.frames_raw()), static_cast<unsigned long long>(s.messages()),
              human_bytes(s.bytes()).c_str(), s.duration_s());
  std::printf("ratio      %.2f\n", s.compression_ratio());
  std::printf("dropped    %llu\n", static_cast<unsigned long long>(s.dropped()));
  std::printf("free disk  %s\n", human_bytes(s.free_disk_bytes()).c_str());
  if (s.pre_trigger_s() > 0.0) std::printf("buffered   %.1f s (pre-trigger)\n", s.pre_trigger_s());
  std::printf("files      %llu completed\n", static_cast<unsigned long long>(s.files()));
  if (s.last_error().size() > 0) std::printf("last error %s\n", s.last_error().c_str());
}

/// Sends one command and waits for the status answering it. 0: answered, 1: refused or no answer.
int send(const RecordOptions& o, idl::RecorderAction action, const char* verb_name) {
  auto participant = join(o.dds, "flatsight-record");
  if (!participant) return 1;
  dds::Writer<idl::RecorderCommandPubSubType> writer(*participant, dds::kRecorderCommandTopic);
  dds::Reader<idl::RecorderStatusPubSubType> status(*participant, dds::kRecorderStatusTopic, 64);
  const auto timeout = std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::duration<double>(o.timeout_s));
  const auto until = std::chrono::steady_clock::now() + timeout;
  if (!writer.wait_for_readers(1, timeout)) {
    std::fprintf(stderr, "flatsight record %s: no recorder listens on %s (domain %d) within %.1f s\n", verb_name,
                 dds::kRecorderCommandTopic, participant->domain(), o.timeout_s);
    return 1;
  }
  std::random_device random;
  idl::RecorderCommand c;
  c.command_id(static_cast<std::uint64_t>(getpid()) << 32 | (random() & 0xFFFFFFFFu));
  c.action(action);
  c.file(o.file.substr(0, 256));
  c.name(o.name.substr(0, 64));
  c.topics(o.topics.substr(0, 1024));
  c.origin((o.origin.empty() ? default_origin() : o.origin).substr(0, 64));
  double rate = 1.0;
  if (action == idl::RecorderAction::START_PLAYBACK) {
    if (o.rate == "max") {
      rate = 0.0;
    } else {
      try {
        std::size_t used = 0;
        rate = std::stod(o.rate, &used);
        if (used != o.rate.size() || !(rate > 0.0)) throw std::invalid_argument("rate");
      } catch (const std::exception&) {
        std::fprintf(stderr, "flatsight record play: --rate: expected a factor > 0 or 'max', got '%s'\n", o.rate.c_str());
        return 2;
      }
    }
  }
  c.playback_rate(rate);
  if (!writer.write(c)) {
    std::fprintf(stderr, "flatsight record %s: DDS refused the command on %s\n", verb_name, dds::kRecorderCommandTopic);
    return 1;
  }
  while (std::chrono::steady_clock::now() < until) {
    auto s = status.pop_for(std::chrono::milliseconds(50));
    if (!s || s->sample.command_id() != c.command_id()) continue;
    print_status(s->sample, o.json);
    return s->sample.command_refused() ? 1 : 0;
  }
  std::fprintf(stderr, "flatsight record %s: no answer to command %llu on %s within %.1f s\n", verb_name,
               static_cast<unsigned long long>(c.command_id()), dds::kRecorderStatusTopic, o.timeout_s);
  return 1;
}

}  // namespace

void add_record_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand("record",
                                  "Drive the recorder (flatsight-recorder) over flatsight/recorder/command: start, stop, "
                                  "split, status, play. Exit 1 when the command is refused or no recorder answers.");
  verb->require_subcommand(1);
  auto options = std::make_shared<RecordOptions>();
  auto common = [options](CLI::App* sub) {
    add_dds_options(*sub, options->dds);
    sub->add_option("--timeout", options->timeout_s, "seconds to wait for the recorder's answer")
        ->check(CLI::Range(0.1, 600.0))
        ->capture_default_str();
    sub->add_option("--origin", options->origin, "who asks, written into the recording (default: operator USER@HOST)");
    sub->add_flag("--json", options->json, "print the recorder's status as one JSON object");
  };
  auto* start = verb->add_subcommand("start", "Start a recording (in the recorder's recordings directory)");
  start->add_option("--name", options->name, "the recording's name: files are called NAME_<UTC time>.mcap");
  start->add_option("--topics", options->topics,
                    "comma-separated topics to record (default: the recorder's configured ones, e.g. "
                    "flatsight/frames,flatsight/speed)");
  start->add_option("--file", options->file, "a file name inside the recordings directory instead of NAME_<time>.mcap");
  common(start);
  start->callback([options, &exit_code] { exit_code = send(*options, idl::RecorderAction::START_RECORDING, "start"); });

  auto* stop = verb->add_subcommand("stop", "Stop the recording (the file is closed whole)");
  common(stop);
  stop->callback([options, &exit_code] { exit_code = send(*options, idl::RecorderAction::STOP_RECORDING, "stop"); });

  auto* split = verb->add_subcommand("split", "Close the file being written and go on in a new part (_partN)");
  common(split);
  split->callback([options, &exit_code] { exit_code = send(*options, idl::RecorderAction::SPLIT_RECORDING, "split"); });

  auto* status = verb->add_subcommand("status", "Ask the recorder for its status and print it");
  common(status);
  status->callback([options, &exit_code] { exit_code = send(*options, idl::RecorderAction::QUERY, "status"); });

  auto* play = verb->add_subcommand("play", "Play a recording of the recordings directory as camera and velocimeter "
                                            "(flatsight/frames, flatsight/speed)");
  play->add_option("file", options->file, "the recording (a file name in the recorder's recordings directory)");
  play->add_option("--rate", options->rate, "a factor on the recorded timing, or 'max': as fast as possible")
      ->capture_default_str();
  play->add_flag("--stop", options->stop_playback, "stop the playback instead");
  common(play);
  play->callback([options, &exit_code] {
    if (options->stop_playback) {
      exit_code = send(*options, idl::RecorderAction::STOP_PLAYBACK, "play --stop");
    } else if (options->file.empty()) {
      std::fprintf(stderr, "flatsight record play: expected the recording to play (or --stop)\n");
      exit_code = 2;
    } else {
      exit_code = send(*options, idl::RecorderAction::START_PLAYBACK, "play");
    }
  });
}

}  // namespace flatsight::tools
