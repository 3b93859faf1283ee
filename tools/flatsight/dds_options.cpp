#include "dds_options.hpp"

#include <cstdio>

namespace flatsight::tools {

void add_dds_options(CLI::App& verb, DdsOptions& options) {
  verb.add_option("--domain", options.domain,
                  "DDS domain (default: $FLATSIGHT_DOMAIN, else 0)")
      ->check(CLI::Range(0, 232));
  verb.add_option("--dds-profiles", options.profiles,
                  "Fast DDS XML profile file (default: $FLATSIGHT_DDS_PROFILES, else Fast DDS defaults)");
  verb.add_option("--dds-profile", options.profile, "participant profile name in that file");
}

std::unique_ptr<dds::Participant> join(const DdsOptions& options, const std::string& name,
                                      eprosima::fastdds::dds::DomainParticipantListener* listener) {
  dds::ParticipantOptions p;
  p.domain = options.domain;
  p.profiles_file = options.profiles;
  p.profile = options.profile;
  p.name = name;
  p.listener = listener;
  std::string error;
  auto participant = dds::Participant::create(p, &error);
  if (!participant) std::fprintf(stderr, "flatsight: %s\n", error.c_str());
  return participant;
}

}  // namespace flatsight::tools
