// flatsight topics: the topics seen on the domain, with their type and their writers and readers.
#include <cstdio>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <nlohmann/json.hpp>

#include "dds_options.hpp"
#include "verbs.hpp"

namespace flatsight::tools {
namespace {

struct TopicSeen {
  std::set<std::string> types;
  std::set<std::string> writers;  // GUIDs
  std::set<std::string> readers;
};

template <typename Guid>
std::string guid_text(const Guid& guid) {
  std::string out;
  char buf[4];
  for (auto b : guid.guidPrefix.value) {
    std::snprintf(buf, sizeof(buf), "%02x", b);
    out += buf;
  }
  out += ".";
  for (auto b : guid.entityId.value) {
    std::snprintf(buf, sizeof(buf), "%02x", b);
    out += buf;
  }
  return out;
}

class DiscoveryListener : public eprosima::fastdds::dds::DomainParticipantListener {
 public:
  void on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant*,
                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    using Status = eprosima::fastrtps::rtps::WriterDiscoveryInfo::DISCOVERY_STATUS;
    std::lock_guard lock(mutex_);
    auto& topic = topics_[info.info.topicName().to_string()];
    const std::string guid = guid_text(info.info.guid());
    if (info.status == Status::REMOVED_WRITER) {
      topic.writers.erase(guid);
    } else {
      topic.types.insert(info.info.typeName().to_string());
      topic.writers.insert(guid);
    }
  }
  void on_subscriber_discovery(eprosima::fastdds::dds::DomainParticipant*,
                               eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) override {
    using Status = eprosima::fastrtps::rtps::ReaderDiscoveryInfo::DISCOVERY_STATUS;
    std::lock_guard lock(mutex_);
    auto& topic = topics_[info.info.topicName().to_string()];
    const std::string guid = guid_text(info.info.guid());
    if (info.status == Status::REMOVED_READER) {
      topic.readers.erase(guid);
    } else {
      topic.types.insert(info.info.typeName().to_string());
      topic.readers.insert(guid);
    }
  }
  std::map<std::string, TopicSeen> snapshot() {
    std::lock_guard lock(mutex_);
    return topics_;
  }

 private:
  std::mutex mutex_;
  std::map<std::string, TopicSeen> topics_;
};

std::string join_types(const std::set<std::string>& types) {
  std::string out;
  for (const auto& t : types) out += (out.empty() ? "" : ",") + t;
  return out;
}

}  // namespace

void add_topics_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand("topics", "List the topics seen on the DDS domain: type, writers, readers");
  struct Options {
    DdsOptions dds;
    double wait_s = 2.0;
    bool json = false;
  };
  auto options = std::make_shared<Options>();
  add_dds_options(*verb, options->dds);
  verb->add_option("--wait", options->wait_s, "seconds of discovery before printing")
      ->check(CLI::Range(0.1, 600.0))
      ->capture_default_str();
  verb->add_flag("--json", options->json, "one JSON object per topic instead of a table");
  verb->callback([options, &exit_code] {
    DiscoveryListener listener;
    auto participant = join(options->dds, "flatsight-topics", &listener);
    if (!participant) {
      exit_code = 1;
      return;
    }
    const int domain = participant->domain();
    std::this_thread::sleep_for(std::chrono::duration<double>(options->wait_s));
    const auto topics = listener.snapshot();
    participant.reset();
    if (options->json) {
      for (const auto& [name, seen] : topics) {
        nlohmann::json line = {{"topic", name},
                               {"type", join_types(seen.types)},
                               {"writers", seen.writers.size()},
                               {"readers", seen.readers.size()}};
        std::printf("%s\n", line.dump().c_str());
      }
    } else {
      std::printf("%-34s %-36s %7s %7s\n", "TOPIC", "TYPE", "WRITERS", "READERS");
      for (const auto& [name, seen] : topics) {
        std::printf("%-34s %-36s %7zu %7zu\n", name.c_str(), join_types(seen.types).c_str(),
                    seen.writers.size(), seen.readers.size());
      }
      if (topics.empty()) std::fprintf(stderr, "flatsight: no topics seen on domain %d\n", domain);
    }
    exit_code = 0;
  });
}

}  // namespace flatsight::tools
