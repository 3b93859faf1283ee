#pragma once
// Options shared by the verbs that join the live DDS system.

#include <CLI/CLI.hpp>

#include <memory>
#include <string>

#include "flatsight/dds/participant.hpp"

namespace flatsight::tools {

struct DdsOptions {
  int domain = -1;
  std::string profiles;
  std::string profile;
};

/// Adds --domain, --dds-profiles and --dds-profile to a verb.
void add_dds_options(CLI::App& verb, DdsOptions& options);

/// Creates the participant or prints the reason on stderr and returns null.
std::unique_ptr<dds::Participant> join(const DdsOptions& options, const std::string& name,
                                      eprosima::fastdds::dds::DomainParticipantListener* listener = nullptr);

}  // namespace flatsight::tools
