// The QoS of the topics (services/common/src/topics.cpp): data sharing for frames only. Fast DDS'
// default (AUTO) would put every topic of a bounded type through a data-sharing pool; with Fast DDS
// 2.9 a reliable writer's pool can stop giving payloads after a reader process is killed and
// another matches, and every write() is refused from then on (the speed lost by the integration
// after a restart, system_faults_kill; docs/deployment.md "Faults").
#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>

#include <fastdds/dds/publisher/DataWriter.hpp>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/frame_type.hpp"
#include "process.hpp"

namespace fsdds = flatsight::dds;
using eprosima::fastdds::dds::DataSharingKind;

namespace {

/// The file of a writer's data-sharing pool, as Fast DDS 2.9 names it in /dev/shm
/// (DataSharingPayloadPool::generate_segment_name).
std::string pool_file(const eprosima::fastdds::dds::DataWriter& writer) {
  std::ostringstream name;
  name << "/dev/shm/fast_datasharing_" << writer.guid().guidPrefix << "_" << writer.guid().entityId;
  return name.str();
}

}  // namespace

TEST_CASE("data sharing is on for frames only, in the QoS of every topic class", "[service][topics]") {
  for (const auto kind : {fsdds::TopicQos::kSpeed, fsdds::TopicQos::kStream, fsdds::TopicQos::kLatched,
                          fsdds::TopicQos::kCommand, fsdds::TopicQos::kStatus, fsdds::TopicQos::kHealth}) {
    INFO("topic class " << static_cast<int>(kind));
    CHECK(fsdds::writer_qos(kind).data_sharing().kind() == DataSharingKind::OFF);
    CHECK(fsdds::reader_qos(kind).data_sharing().kind() == DataSharingKind::OFF);
  }
  // Frames: data sharing unless $FLATSIGHT_FRAMES_DATA_SHARING is "off".
  const auto frames = fsdds::frames_data_sharing() ? DataSharingKind::AUTO : DataSharingKind::OFF;
  CHECK(fsdds::writer_qos(fsdds::TopicQos::kFrames).data_sharing().kind() == frames);
  CHECK(fsdds::reader_qos(fsdds::TopicQos::kFrames).data_sharing().kind() == frames);
}

TEST_CASE("writers of bounded types other than frames map no data-sharing pool; the frame writer does",
          "[service][topics]") {
  if (!std::filesystem::is_directory("/dev/shm")) {
    WARN("no /dev/shm on this machine: Fast DDS has no data sharing here, nothing to check");
    return;
  }
  setenv("FLATSIGHT_DOMAIN", std::to_string(flatsight::testing::test_domain()).c_str(), 1);
  std::string error;
  auto participant = fsdds::Participant::create({}, &error);
  REQUIRE(participant);
  // Speed samples, strip profiles, flatness profiles and health reports are bounded types: with
  // Fast DDS' default QoS each of these writers would create its pool file.
  fsdds::Writer<flatsight::idl::SpeedSamplePubSubType> speed(*participant, fsdds::kSpeedTopic);
  fsdds::Writer<flatsight::idl::StripProfilePubSubType> strip_profiles(*participant, fsdds::kStripProfilesTopic);
  fsdds::Writer<flatsight::idl::FlatnessProfilePubSubType> flatness(*participant, fsdds::kFlatnessProfilesTopic);
  fsdds::Writer<flatsight::idl::HealthPubSubType> health(*participant, fsdds::kHealthTopic);
  for (const auto* w : {speed.get(), strip_profiles.get(), flatness.get(), health.get()}) {
    INFO(w->get_topic()->get_name() << ": " << pool_file(*w));
    CHECK_FALSE(std::filesystem::exists(pool_file(*w)));
    CHECK(w->get_qos().data_sharing().kind() == DataSharingKind::OFF);
  }
  // The check above can fail: the frame writer, which keeps data sharing, has its pool (none when
  // $FLATSIGHT_FRAMES_DATA_SHARING is "off").
  fsdds::Writer<fsdds::FrameTypeSupport> frames(*participant, fsdds::kFramesTopic);
  INFO(pool_file(*frames.get()));
  CHECK(std::filesystem::exists(pool_file(*frames.get())) == fsdds::frames_data_sharing());
}

TEST_CASE("a refused write is named by its Fast DDS return code", "[service][topics]") {
  CHECK(std::string(fsdds::return_code_name(eprosima::fastrtps::types::ReturnCode_t::RETCODE_OUT_OF_RESOURCES)) ==
        "RETCODE_OUT_OF_RESOURCES");
  CHECK(std::string(fsdds::return_code_name(eprosima::fastrtps::types::ReturnCode_t::RETCODE_TIMEOUT)) ==
        "RETCODE_TIMEOUT");
  CHECK(std::string(fsdds::return_code_name(99)) == "an unknown return code");
}
