// The participant id a new participant takes (services/common/src/participant.cpp): never a port
// a live process holds, nor a shared-memory port a killed participant left in /dev/shm (its peers
// still write into that segment: the restart delays of system_faults_kill, docs/deployment.md).
#include <catch2/catch.hpp>

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "flatsight/dds/participant.hpp"
#include "process.hpp"

namespace fsdds = flatsight::dds;

namespace {

// RTPS ports of `id` in `domain`: metatraffic unicast (d1 10) and user unicast (d3 11).
int meta_port(int domain, int id) { return 7400 + 250 * domain + 10 + 2 * id; }
int user_port(int domain, int id) { return 7400 + 250 * domain + 11 + 2 * id; }

std::string source_dir() {
  const char* dir = std::getenv("FLATSIGHT_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

std::string shm_file(int port) { return "/dev/shm/fastrtps_port" + std::to_string(port); }

/// A UDP socket bound to `port` for as long as it lives, as a participant of another process.
struct BoundPort {
  explicit BoundPort(int port) : fd(::socket(AF_INET, SOCK_DGRAM, 0)) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_ANY);
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    bound = fd >= 0 && ::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
  }
  ~BoundPort() {
    if (fd >= 0) ::close(fd);
  }
  int fd;
  bool bound = false;
};

/// Removes the files it was given when the test ends, passed or not.
struct Files {
  ~Files() {
    for (const auto& f : paths) std::filesystem::remove(f);
  }
  void add(const std::string& path) {
    std::ofstream(path) << "left by a participant killed with SIGKILL\n";
    paths.push_back(path);
  }
  std::vector<std::string> paths;
};

/// This process's own domain (no other test's participants) and the id a participant would take in
/// it now, Fast DDS's choice not forced. Earlier runs may have left port files in the domain: the
/// checks are relative to that id.
std::pair<int, int> domain_and_first_free_id() {
  unsetenv("FLATSIGHT_DDS_PARTICIPANT_ID");
  const int domain = flatsight::testing::test_domain();
  return {domain, fsdds::fresh_participant_id(domain)};
}

}  // namespace

TEST_CASE("a new participant skips the ids whose ports are held or were left by a killed participant",
          "[service][participant]") {
  const auto [domain, k] = domain_and_first_free_id();
  INFO("domain " << domain << ", first free id " << k);
  REQUIRE(k >= 0);
  REQUIRE(k < fsdds::kMaxParticipantIds - 4);
  CHECK_FALSE(std::filesystem::exists(shm_file(meta_port(domain, k))));
  CHECK_FALSE(std::filesystem::exists(shm_file(user_port(domain, k))));
  CHECK(fsdds::fresh_participant_id(domain) == k);  // nothing changed, the same id

  Files files;
  files.add(shm_file(meta_port(domain, k)));  // a dead participant's metatraffic port
  const int k1 = fsdds::fresh_participant_id(domain);
  CHECK(k1 > k);

  files.add(shm_file(user_port(domain, k1)));  // a dead participant's user-traffic port
  const int k2 = fsdds::fresh_participant_id(domain);
  CHECK(k2 > k1);

  BoundPort live(meta_port(domain, k2));  // a live participant using UDP only
  REQUIRE(live.bound);
  const int k3 = fsdds::fresh_participant_id(domain);
  CHECK(k3 > k2);

  BoundPort user(user_port(domain, k3));
  REQUIRE(user.bound);
  CHECK(fsdds::fresh_participant_id(domain) > k3);
}

TEST_CASE("FLATSIGHT_DDS_PARTICIPANT_ID chooses Fast DDS's own id or a given one", "[service][participant]") {
  const int domain = flatsight::testing::test_domain();
  setenv("FLATSIGHT_DDS_PARTICIPANT_ID", "auto", 1);
  CHECK(fsdds::fresh_participant_id(domain) == -1);
  setenv("FLATSIGHT_DDS_PARTICIPANT_ID", "7", 1);
  CHECK(fsdds::fresh_participant_id(domain) == 7);
  setenv("FLATSIGHT_DDS_PARTICIPANT_ID", "7x", 1);
  CHECK(fsdds::fresh_participant_id(domain) == -1);
  setenv("FLATSIGHT_DDS_PARTICIPANT_ID", "120", 1);  // past the domain's ports
  CHECK(fsdds::fresh_participant_id(domain) == -1);
  unsetenv("FLATSIGHT_DDS_PARTICIPANT_ID");
}

TEST_CASE("a participant with shared memory holds its id's port files, and the next takes another id",
          "[service][participant]") {
  const auto [domain, k] = domain_and_first_free_id();
  INFO("domain " << domain << ", first free id " << k);
  REQUIRE(k >= 0);
  // A participant of this process made the way the services make theirs, with shared memory on.
  fsdds::ParticipantOptions options;
  options.domain = domain;
  options.profiles_file = source_dir() + "/deploy/fastdds/one_host.xml";
  std::string error;
  auto first = fsdds::Participant::create(options, &error);
  REQUIRE(first != nullptr);
  CHECK(std::filesystem::exists(shm_file(meta_port(domain, k))));
  CHECK(std::filesystem::exists(shm_file(user_port(domain, k))));
  // Killed with SIGKILL these files would stay, and the next participant skips them the same way.
  CHECK(fsdds::fresh_participant_id(domain) > k);
}
