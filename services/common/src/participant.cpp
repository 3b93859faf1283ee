#include "flatsight/dds/participant.hpp"

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>

#include <flatsight/idl/FlatnessProfile.h>
#include <flatsight/idl/Frame.h>
#include <flatsight/idl/Health.h>
#include <flatsight/idl/Recorder.h>
#include <flatsight/idl/SpeedSample.h>
#include <flatsight/idl/StripEvent.h>
#include <flatsight/idl/StripData.h>
#include <flatsight/idl/StripProfile.h>

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <mutex>
#include <filesystem>
#include <fstream>
#include <string>

namespace flatsight::dds {

using namespace eprosima::fastdds::dds;

int resolve_domain(int requested) {
  int domain = requested;
  if (domain < 0) {
    const char* env = std::getenv("FLATSIGHT_DOMAIN");
    domain = 0;
    if (env != nullptr && *env != '\0') {
      char* end = nullptr;
      const long value = std::strtol(env, &end, 10);
      domain = (*end == '\0') ? static_cast<int>(value) : -1;
    }
  }
  // Fast DDS maps domains to UDP ports; above 232 the ports overflow.
  if (domain < 0 || domain > 232) return -1;
  return domain;
}

namespace {
// Fast DDS 2.9 registers a generated type's TypeObject the first time a sample of it is
// constructed, and two threads doing that at once crash in TypeObjectFactory. Constructing one of
// each here, once, on the thread that creates the participant, keeps workers from racing.
void register_all_types() {
  static std::once_flag once;
  std::call_once(once, [] {
    idl::Frame frame;
    idl::SpeedSample speed;
    idl::StripProfile strip;
    idl::FlatnessProfile flatness;
    idl::StripEvent event;
    idl::RecorderCommand command;
    idl::RecorderStatus status;
    idl::StripData strip_data;
    idl::Health health;
  });
}

bool udp_port_free(int port) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return true;  // cannot tell: Fast DDS will find out
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_ANY);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  const bool free = ::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
  ::close(fd);
  return free;
}

}  // namespace

int fresh_participant_id(int domain, const eprosima::fastrtps::rtps::PortParameters& ports) {
  if (const char* env = std::getenv("FLATSIGHT_DDS_PARTICIPANT_ID"); env != nullptr && *env != '\0') {
    if (std::string(env) == "auto") return -1;
    char* end = nullptr;
    const long id = std::strtol(env, &end, 10);
    return *end == '\0' && id >= 0 && id < kMaxParticipantIds ? static_cast<int>(id) : -1;
  }
  // Metatraffic (d1) and user (d3) unicast ports of each id, which Fast DDS's shared-memory
  // transport uses for its port numbers too.
  const int base = static_cast<int>(ports.portBase + ports.domainIDGain * static_cast<std::uint32_t>(domain));
  const int gain = static_cast<int>(ports.participantIDGain);
  std::error_code ec;
  const bool shm = std::filesystem::is_directory("/dev/shm", ec);
  for (int id = 0; id < kMaxParticipantIds; ++id) {
    const int meta = base + static_cast<int>(ports.offsetd1) + gain * id;
    const int user = base + static_cast<int>(ports.offsetd3) + gain * id;
    if (user > 65535) break;
    if (shm && (std::filesystem::exists("/dev/shm/fastrtps_port" + std::to_string(meta), ec) ||
                std::filesystem::exists("/dev/shm/fastrtps_port" + std::to_string(user), ec))) {
      continue;  // held by a live participant, or left by a dead one
    }
    if (!udp_port_free(meta) || !udp_port_free(user)) continue;
    return id;
  }
  return -1;
}

std::unique_ptr<Participant> Participant::create(const ParticipantOptions& options,
                                                 std::string* error) {
  register_all_types();
  auto fail = [error](const std::string& message) {
    if (error != nullptr) *error = message;
    return std::unique_ptr<Participant>();
  };
  const int domain = resolve_domain(options.domain);
  if (domain < 0) return fail("DDS domain: expected an integer in [0, 232] (--domain or FLATSIGHT_DOMAIN)");

  std::string file = options.profiles_file;
  if (file.empty()) {
    const char* env = std::getenv("FLATSIGHT_DDS_PROFILES");
    if (env != nullptr) file = env;
  }
  DomainParticipantFactory* factory = DomainParticipantFactory::get_instance();
  if (!file.empty()) {
    if (!std::filesystem::is_regular_file(file)) {
      return fail(file + ": Fast DDS profile file not found");
    }
    if (factory->load_XML_profiles_file(file) != ReturnCode_t::RETCODE_OK) {
      return fail(file + ": not a valid Fast DDS XML profile file (see Fast DDS messages above)");
    }
    // Loading a file does not change the factory's default participant QoS: load_profiles() takes
    // the file's default profile (is_default_profile="true") as the default, once per process.
    // Without it the file's transports and security properties would be silently ignored.
    factory->load_profiles();
  }

  std::unique_ptr<Participant> self(new Participant());
  self->domain_ = domain;
  if (options.type_information >= 0) {
    self->type_information_ = options.type_information != 0;
  } else if (const char* env = std::getenv("FLATSIGHT_DDS_TYPE_INFORMATION")) {
    self->type_information_ = std::string(env) == "1";
  }
  DomainParticipantQos qos = PARTICIPANT_QOS_DEFAULT;
  if (!file.empty()) {
    if (!options.profile.empty()) {
      if (factory->get_participant_qos_from_profile(options.profile, qos) != ReturnCode_t::RETCODE_OK) {
        return fail(file + ": no participant profile named '" + options.profile + "'");
      }
    } else {
      factory->get_default_participant_qos(qos);
    }
  }
  qos.name(options.name);
  // A participant restarted after a crash would otherwise take its dead predecessor's ports (Fast
  // DDS picks the lowest free), shared-memory port included, which its peers still hold open on
  // the segment the dead one had: what they send it is lost until their watchdog notices, and
  // discovery waits for the next announcement (docs/deployment.md, Faults).
  if (qos.wire_protocol().participant_id < 0) {
    qos.wire_protocol().participant_id = fresh_participant_id(domain, qos.wire_protocol().port);
  }
  if (self->type_information_) {
    // The TypeInformation is only hashes: a tool resolves the types it names through the TypeLookup
    // service, which must then answer here. (Fast DDS 2.9 builds a type with an enumeration member
    // incompletely from the TypeObject alone: docs/topics.md.)
    qos.wire_protocol().builtin.typelookup_config.use_server = true;
    qos.wire_protocol().builtin.typelookup_config.use_client = true;
  }
  self->participant_ = factory->create_participant(
      domain, qos, options.listener,
      options.listener != nullptr ? StatusMask::all() : StatusMask::none());
  if (self->participant_ == nullptr) {
    return fail("cannot create a DDS participant on domain " + std::to_string(domain) +
                (file.empty() ? std::string() : " with profiles from " + file));
  }
  self->publisher_ = self->participant_->create_publisher(PUBLISHER_QOS_DEFAULT);
  self->subscriber_ = self->participant_->create_subscriber(SUBSCRIBER_QOS_DEFAULT);
  if (self->publisher_ == nullptr || self->subscriber_ == nullptr) {
    return fail("cannot create the DDS publisher/subscriber");
  }
  return self;
}

Topic* Participant::topic_of(const std::string& name, TypeSupport type) {
  std::lock_guard lock(mutex_);
  auto found = topics_.find(name);
  if (found != topics_.end()) return found->second;
  if (participant_->find_type(type.get_type_name()).empty()) {
    // Set before the type is registered: discovery data is filled from it.
    type->auto_fill_type_information(type_information_);
    type->auto_fill_type_object(true);
    if (type.register_type(participant_) != ReturnCode_t::RETCODE_OK) return nullptr;
  }
  Topic* topic = participant_->create_topic(name, type.get_type_name(), TOPIC_QOS_DEFAULT);
  if (topic != nullptr) topics_.emplace(name, topic);
  return topic;
}

Participant::~Participant() {
  if (participant_ == nullptr) return;
  // Writers and readers belong to their owners, who delete them first; what remains is ours.
  participant_->delete_contained_entities();
  DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

}  // namespace flatsight::dds
