#pragma once
/// Topic names and the QoS of every topic, in one place (docs/topics.md describes the same table).
/// Transport settings come from the Fast DDS XML profile; QoS that both ends must agree on is here.

#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>

#include <string>

namespace flatsight::dds {

inline constexpr const char* kFramesTopic = "flatsight/frames";
inline constexpr const char* kSpeedTopic = "flatsight/speed";
inline constexpr const char* kStripProfilesTopic = "flatsight/strip_profiles";
inline constexpr const char* kFlatnessProfilesTopic = "flatsight/flatness_profiles";
inline constexpr const char* kStripEventsTopic = "flatsight/strip_events";
inline constexpr const char* kStripDataTopic = "flatsight/strip_data";
inline constexpr const char* kRecorderCommandTopic = "flatsight/recorder/command";
inline constexpr const char* kRecorderStatusTopic = "flatsight/recorder/status";
inline constexpr const char* kHealthTopic = "flatsight/health";

/// The QoS class of a topic (see docs/topics.md).
enum class TopicQos {
  kFrames,        ///< best effort, keep last 16, data sharing when possible, asynchronous writer
  kSpeed,         ///< reliable, keep last 50, volatile
  kStream,        ///< reliable, keep last 256, volatile (strip profiles)
  kLatched,       ///< reliable, keep last 64, transient local (flatness profiles, strip events)
  kCommand,       ///< reliable, keep last 16, volatile (recorder commands)
  kStatus,        ///< reliable, keep last 1, transient local (recorder status, strip data)
  kHealth,        ///< best effort, keep last 8, automatic liveliness 3 s
};

/// The QoS class of a flatsight topic name; kStream for unknown names.
TopicQos qos_of(const std::string& topic_name);

/// Whether frames go through Fast DDS data sharing on one host: yes unless
/// $FLATSIGHT_FRAMES_DATA_SHARING is "off" (read once). Every other topic never does.
bool frames_data_sharing();

eprosima::fastdds::dds::DataWriterQos writer_qos(TopicQos kind);
eprosima::fastdds::dds::DataReaderQos reader_qos(TopicQos kind);

}  // namespace flatsight::dds
