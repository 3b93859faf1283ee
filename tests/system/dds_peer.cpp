// dds_peer: a DDS participant in a process of its own, for the multi-process tests.
//   dds_peer publish TYPE [--count N] [--timeout S]
//                                       publishes N deterministic samples of TYPE on its topic once
//                                       a reader matched; 3 if none did within S seconds (default 30)
//   dds_peer expect TYPE [--count N] [--timeout S]
//                                       exits 0 once N samples equal to the deterministic ones
//                                       arrived intact, 1 on a mismatch, 3 on timeout (S seconds,
//                                       default 30); prints how many arrived
//   4 when the writer or reader cannot be created (e.g. the permissions refuse it)
// TYPE: Frame SpeedSample StripProfile FlatnessProfile StripEvent StripData RecorderCommand RecorderStatus Health
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>
#include <thread>

#include "flatsight/dds/frame_type.hpp"
#include "sample_makers.hpp"

namespace idl = flatsight::idl;
namespace testing = flatsight::testing;
namespace fsdds = flatsight::dds;

namespace {

template <typename PubSubT>
int publish(fsdds::Participant& participant, const std::string& topic, int count, int timeout_s) {
  fsdds::Writer<PubSubT> writer(participant, topic);
  if (!writer.wait_for_readers(1, std::chrono::seconds(timeout_s))) {
    std::fprintf(stderr, "dds_peer: no reader matched on %s\n", topic.c_str());
    return 3;
  }
  // Give every matched reader time to match too (several may be starting).
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  for (int i = 0; i < count; ++i) {
    typename PubSubT::type sample;
    testing::make_sample(sample, i);
    writer.write(sample);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  // Let best-effort and reliable traffic drain before the participant goes.
  std::this_thread::sleep_for(std::chrono::seconds(2));
  return 0;
}

template <typename PubSubT>
int expect(fsdds::Participant& participant, const std::string& topic, int count, int timeout_s) {
  fsdds::Reader<PubSubT> reader(participant, topic, 64);
  int good = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
  while (good < count && std::chrono::steady_clock::now() < until) {
    auto item = reader.pop_for(std::chrono::milliseconds(100));
    if (!item) continue;
    const auto index = testing::index_of(item->sample);
    typename PubSubT::type wanted;
    testing::make_sample(wanted, index);
    if (!(item->sample == wanted)) {
      std::fprintf(stderr, "dds_peer: sample %d on %s differs from what was written\n", index, topic.c_str());
      return 1;
    }
    ++good;
  }
  std::printf("%d\n", good);
  return good >= count ? 0 : 3;
}

// A writer or reader the permissions refuse throws; the peer says so and exits 4 with its
// participant closed, as a service does, instead of aborting with the participant still announced.
template <typename PubSubT>
int run(fsdds::Participant& p, const std::string& mode, const std::string& topic, int count,
        int timeout_s) {
  try {
    return mode == "publish" ? publish<PubSubT>(p, topic, count, timeout_s)
                             : expect<PubSubT>(p, topic, count, timeout_s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dds_peer: %s\n", e.what());
    return 4;
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: dds_peer publish|expect TYPE [--count N] [--timeout S]\n");
    return 2;
  }
  const std::string mode = argv[1];
  const std::string type = argv[2];
  int count = 3;
  int timeout_s = 30;
  for (int i = 3; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--count") == 0) {
      count = std::atoi(argv[i + 1]);
    } else if (std::strcmp(argv[i], "--timeout") == 0) {
      timeout_s = std::atoi(argv[i + 1]);
    } else {
      std::fprintf(stderr, "dds_peer: unknown option %s\n", argv[i]);
      return 2;
    }
  }
  std::string error;
  fsdds::ParticipantOptions options;
  options.name = "dds_peer";
  auto participant = fsdds::Participant::create(options, &error);
  if (!participant) {
    std::fprintf(stderr, "dds_peer: %s\n", error.c_str());
    return 2;
  }
  if (type == "Frame") return run<fsdds::FrameTypeSupport>(*participant, mode, fsdds::kFramesTopic, count, timeout_s);
  if (type == "SpeedSample") return run<idl::SpeedSamplePubSubType>(*participant, mode, fsdds::kSpeedTopic, count, timeout_s);
  if (type == "StripProfile") return run<idl::StripProfilePubSubType>(*participant, mode, fsdds::kStripProfilesTopic, count, timeout_s);
  if (type == "FlatnessProfile") return run<idl::FlatnessProfilePubSubType>(*participant, mode, fsdds::kFlatnessProfilesTopic, count, timeout_s);
  if (type == "StripData") return run<idl::StripDataPubSubType>(*participant, mode, fsdds::kStripDataTopic, count, timeout_s);
  if (type == "StripEvent") return run<idl::StripEventPubSubType>(*participant, mode, fsdds::kStripEventsTopic, count, timeout_s);
  if (type == "RecorderCommand") return run<idl::RecorderCommandPubSubType>(*participant, mode, fsdds::kRecorderCommandTopic, count, timeout_s);
  if (type == "RecorderStatus") return run<idl::RecorderStatusPubSubType>(*participant, mode, fsdds::kRecorderStatusTopic, count, timeout_s);
  if (type == "Health") return run<idl::HealthPubSubType>(*participant, mode, "flatsight/test/health", count, timeout_s);
  std::fprintf(stderr, "dds_peer: unknown type %s\n", type.c_str());
  return 2;
}
