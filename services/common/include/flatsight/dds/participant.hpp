#pragma once
/// A DDS participant created from a Fast DDS XML profile, owning every entity made through it.

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/common/PortParameters.h>

#include <map>
#include <memory>
#include <mutex>
#include <string>

namespace flatsight::dds {

/// Where the participant's transport settings come from.
struct ParticipantOptions {
  /// Fast DDS XML file; empty: $FLATSIGHT_DDS_PROFILES, else Fast DDS defaults (UDP + SHM).
  std::string profiles_file;
  /// Participant profile name in that file; empty: the file's default participant profile.
  std::string profile;
  /// DDS domain; -1: $FLATSIGHT_DOMAIN, else 0.
  int domain = -1;
  /// Participant name shown by DDS tools, e.g. "flatsight-extraction".
  std::string name = "flatsight";
  /// Whether discovery advertises the XTypes TypeInformation of each type (PID 0x0075) besides its
  /// TypeObject. Fast DDS 2.9's TypeInformation is not what XTypes 1.3 implementations accept:
  /// Cyclone DDS, for one, drops every endpoint that sends it, so no other vendor's tool could
  /// read or write a flatsight topic. Off by default; the TypeObject alone still lets Fast DDS's
  /// dynamic tools discover the types (docs/topics.md). -1: $FLATSIGHT_DDS_TYPE_INFORMATION
  /// ("1" on), else off.
  int type_information = -1;
  /// Optional listener for discovery callbacks (owned by the caller, outlives the participant).
  eprosima::fastdds::dds::DomainParticipantListener* listener = nullptr;
};

/// The domain given by `requested`, or $FLATSIGHT_DOMAIN, or 0. Out-of-range values give -1.
int resolve_domain(int requested);

/// Participant ids of a domain (ports stay within the domain's 250).
inline constexpr int kMaxParticipantIds = 120;

/// The participant id a new participant of `domain` takes: the lowest whose unicast ports no
/// process has bound and whose shared-memory port files (/dev/shm/fastrtps_port<N>) do not exist,
/// neither a live participant's nor one a killed participant left; -1 (Fast DDS's own choice)
/// when there is none. `ports`: the participant's port mapping (its QoS's, the RTPS defaults
/// unless a profile changes them). $FLATSIGHT_DDS_PARTICIPANT_ID: "auto" for Fast DDS's choice,
/// or an id.
int fresh_participant_id(int domain, const eprosima::fastrtps::rtps::PortParameters& ports = {});

class Participant {
 public:
  /// Creates the participant. On failure returns null and sets `error` to one line naming the
  /// file or profile that failed.
  static std::unique_ptr<Participant> create(const ParticipantOptions& options, std::string* error);
  ~Participant();

  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  eprosima::fastdds::dds::DomainParticipant* get() const { return participant_; }
  eprosima::fastdds::dds::Publisher* publisher() const { return publisher_; }
  eprosima::fastdds::dds::Subscriber* subscriber() const { return subscriber_; }
  int domain() const { return domain_; }
  /// Whether this participant's types advertise their TypeInformation (see ParticipantOptions).
  bool type_information() const { return type_information_; }

  /// The topic `name` of type `PubSubT`, registering the type and creating the topic once.
  template <typename PubSubT>
  eprosima::fastdds::dds::Topic* topic(const std::string& name) {
    eprosima::fastdds::dds::TypeSupport type(new PubSubT());
    return topic_of(name, type);
  }

 private:
  Participant() = default;
  eprosima::fastdds::dds::Topic* topic_of(const std::string& name,
                                          eprosima::fastdds::dds::TypeSupport type);

  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  int domain_ = 0;
  bool type_information_ = false;
  std::mutex mutex_;
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
};

}  // namespace flatsight::dds
