#include "flatsight/dds/topics.hpp"

#include <fastdds/dds/core/policy/QosPolicies.hpp>

#include <cstdlib>
#include <string>

namespace flatsight::dds {

using namespace eprosima::fastdds::dds;

TopicQos qos_of(const std::string& name) {
  if (name == kFramesTopic) return TopicQos::kFrames;
  if (name == kSpeedTopic) return TopicQos::kSpeed;
  if (name == kStripProfilesTopic) return TopicQos::kStream;
  if (name == kFlatnessProfilesTopic || name == kStripEventsTopic) return TopicQos::kLatched;
  if (name == kRecorderCommandTopic) return TopicQos::kCommand;
  if (name == kRecorderStatusTopic || name == kStripDataTopic) return TopicQos::kStatus;
  if (name == kHealthTopic) return TopicQos::kHealth;
  return TopicQos::kStream;
}

namespace {

struct Common {
  ReliabilityQosPolicyKind reliability;
  DurabilityQosPolicyKind durability;
  int depth;
};

// Depths are time: a reader that does not run for a while (a stall of the machine, a busy core)
// finds what was written meanwhile only while it is in the history. At 250 frames/s, 32 frames are
// 128 ms (at 1000 frames/s 32 ms); 256 strip profiles are 256 ms at 1000 frames/s. With 4 and 32
// the chain lost frames after 5-12 ms stalls of this 2-core machine, with 16 frames a 150 s run
// at 250 frames/s lost 33 frames in DDS after a 193 ms stall, and a reader of strip profiles
// with the integration's QoS lost them (a keep-last writer overwrites what a reader has not yet
// taken; docs/performance.md). Data sharing maps depth + 1 samples of the type's bound (33 x 8 MiB
// for frames), but only the pages written are resident: 33 x 1.3 MB for 1280 x 1024 8-bit frames.
Common common_of(TopicQos kind) {
  switch (kind) {
    case TopicQos::kFrames: return {BEST_EFFORT_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 32};
    case TopicQos::kSpeed: return {RELIABLE_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 50};
    case TopicQos::kStream: return {RELIABLE_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 256};
    case TopicQos::kLatched: return {RELIABLE_RELIABILITY_QOS, TRANSIENT_LOCAL_DURABILITY_QOS, 64};
    case TopicQos::kCommand: return {RELIABLE_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 16};
    case TopicQos::kStatus: return {RELIABLE_RELIABILITY_QOS, TRANSIENT_LOCAL_DURABILITY_QOS, 1};
    case TopicQos::kHealth: return {BEST_EFFORT_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 8};
  }
  return {RELIABLE_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 32};
}

// Data sharing for frames only. Fast DDS' default (DataSharingQosPolicy AUTO) put every topic of a
// bounded type through it as well: speed, strip profiles, flatness profiles, health, commands.
// With Fast DDS 2.9 the data-sharing pool of the acquisition's reliable speed writer ran dry now
// and then, a few seconds after it started or after a peer's restart: from then on every write()
// answered RETCODE_OUT_OF_RESOURCES (all 50 samples a second, counted in the acquisition's
// write_failures), the integration got no speed and flagged every profile speed missing until the
// acquisition was restarted (system_faults_kill, 3 of 28 runs; docs/deployment.md "Faults"). These
// samples are small; the shared-memory transport carries them from a pool of the writer's own.
}  // namespace

bool frames_data_sharing() {
  static const bool on = [] {
    const char* v = std::getenv("FLATSIGHT_FRAMES_DATA_SHARING");
    return v == nullptr || std::string(v) != "off";
  }();
  return on;
}

DataWriterQos writer_qos(TopicQos kind) {
  DataWriterQos qos = DATAWRITER_QOS_DEFAULT;
  const Common c = common_of(kind);
  qos.reliability().kind = c.reliability;
  qos.durability().kind = c.durability;
  qos.history().kind = KEEP_LAST_HISTORY_QOS;
  qos.history().depth = c.depth;
  if (c.reliability == RELIABLE_RELIABILITY_QOS) {
    // Repairs start at a heartbeat: Fast DDS' default period (3 s) is longer than the history
    // lasts (32 strip profiles are 0.13 s at 250 frames/s), so a sample lost on a link was
    // overwritten before it was asked for again. 50 ms: a few repair rounds within the history
    // (5 % packet loss between two hosts, docs/deployment.md).
    qos.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(0, 50'000'000);
  }
  if (kind == TopicQos::kFrames) {
    // Frames are up to 8 MiB: fragmented asynchronously over UDP, through data sharing on one
    // host when the type allows it.
    qos.publish_mode().kind = ASYNCHRONOUS_PUBLISH_MODE;
    if (frames_data_sharing()) {
      qos.data_sharing().automatic();
    } else {
      qos.data_sharing().off();
    }
    qos.endpoint().history_memory_policy =
        eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  } else {
    qos.data_sharing().off();  // frames only: see the note above writer_qos
  }
  if (kind == TopicQos::kHealth) {
    qos.liveliness().kind = AUTOMATIC_LIVELINESS_QOS;
    qos.liveliness().lease_duration = eprosima::fastrtps::Duration_t(3, 0);
    qos.liveliness().announcement_period = eprosima::fastrtps::Duration_t(1, 0);
  }
  return qos;
}

DataReaderQos reader_qos(TopicQos kind) {
  DataReaderQos qos = DATAREADER_QOS_DEFAULT;
  const Common c = common_of(kind);
  qos.reliability().kind = c.reliability;
  qos.durability().kind = c.durability;
  qos.history().kind = KEEP_LAST_HISTORY_QOS;
  qos.history().depth = c.depth;
  if (kind == TopicQos::kFrames) {
    if (frames_data_sharing()) {
      qos.data_sharing().automatic();
    } else {
      qos.data_sharing().off();
    }
    qos.endpoint().history_memory_policy =
        eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  } else {
    qos.data_sharing().off();
  }
  if (kind == TopicQos::kHealth) {
    qos.liveliness().kind = AUTOMATIC_LIVELINESS_QOS;
    qos.liveliness().lease_duration = eprosima::fastrtps::Duration_t(3, 0);
  }
  return qos;
}

}  // namespace flatsight::dds
