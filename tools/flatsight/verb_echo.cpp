// flatsight echo TOPIC: one JSON object per sample received on a flatsight topic.
#include <cstdio>
#include <string>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/FramePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripDataPubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "dds_options.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "flatsight/dds/json.hpp"
#include "flatsight/dds/signals.hpp"
#include "verbs.hpp"

namespace flatsight::tools {
namespace {

struct EchoOptions {
  DdsOptions dds;
  std::string topic;
  long count = 0;
  double timeout_s = 0.0;
};

template <typename PubSubT>
int echo(dds::Participant& participant, const EchoOptions& options, dds::TerminationSignals& signals) {
  dds::Reader<PubSubT> reader(participant, options.topic, 256);
  long printed = 0;
  const auto start = std::chrono::steady_clock::now();
  while (!signals.requested()) {
    if (options.timeout_s > 0 &&
        std::chrono::steady_clock::now() - start > std::chrono::duration<double>(options.timeout_s)) {
      std::fprintf(stderr, "flatsight echo: %ld sample(s) of %s within %.1f s\n", printed,
                   options.topic.c_str(), options.timeout_s);
      return options.count > 0 && printed < options.count ? 1 : 0;
    }
    auto item = reader.pop_for(std::chrono::milliseconds(100));
    if (!item) continue;
    std::printf("%s\n", dds::to_json(item->sample).dump().c_str());
    std::fflush(stdout);
    if (options.count > 0 && ++printed >= options.count) break;
  }
  if (reader.dropped() > 0) {
    std::fprintf(stderr, "flatsight echo: %llu sample(s) dropped (printing too slow)\n",
                 static_cast<unsigned long long>(reader.dropped()));
  }
  return 0;
}

}  // namespace

void add_echo_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand(
      "echo", "Print the samples of a flatsight topic, one JSON object per line (frames summarised)");
  auto options = std::make_shared<EchoOptions>();
  verb->add_option("topic", options->topic,
                   "flatsight/frames, flatsight/speed, flatsight/strip_profiles, "
                   "flatsight/flatness_profiles, flatsight/strip_events, flatsight/strip_data, "
                   "flatsight/recorder/command, flatsight/recorder/status or flatsight/health")
      ->required();
  verb->add_option("--count", options->count, "stop after N samples (default: until Ctrl-C)")
      ->check(CLI::PositiveNumber);
  verb->add_option("--timeout", options->timeout_s,
                   "give up after SECONDS (exit 1 if fewer than --count samples arrived)")
      ->check(CLI::PositiveNumber);
  add_dds_options(*verb, options->dds);
  verb->callback([options, &exit_code] {
    // Before the participant: its threads must inherit the blocked SIGINT/SIGTERM, or a signal
    // lands in one of them and kills the process instead of ending the loop.
    dds::TerminationSignals signals;
    auto participant = join(options->dds, "flatsight-echo");
    if (!participant) {
      exit_code = 1;
      return;
    }
    const std::string& t = options->topic;
    if (t == dds::kFramesTopic) exit_code = echo<dds::FrameTypeSupport>(*participant, *options, signals);
    else if (t == dds::kSpeedTopic) exit_code = echo<idl::SpeedSamplePubSubType>(*participant, *options, signals);
    else if (t == dds::kStripProfilesTopic) exit_code = echo<idl::StripProfilePubSubType>(*participant, *options, signals);
    else if (t == dds::kFlatnessProfilesTopic) exit_code = echo<idl::FlatnessProfilePubSubType>(*participant, *options, signals);
    else if (t == dds::kStripEventsTopic) exit_code = echo<idl::StripEventPubSubType>(*participant, *options, signals);
    else if (t == dds::kRecorderCommandTopic) exit_code = echo<idl::RecorderCommandPubSubType>(*participant, *options, signals);
    else if (t == dds::kRecorderStatusTopic) exit_code = echo<idl::RecorderStatusPubSubType>(*participant, *options, signals);
    else if (t == dds::kStripDataTopic) exit_code = echo<idl::StripDataPubSubType>(*participant, *options, signals);
    else if (t == dds::kHealthTopic) exit_code = echo<idl::HealthPubSubType>(*participant, *options, signals);
    else {
      std::fprintf(stderr, "flatsight echo: unknown topic '%s' (see flatsight echo --help)\n", t.c_str());
      exit_code = 2;
    }
  });
}

}  // namespace flatsight::tools
