// flatsight health: a table of the live services, from flatsight/health.
#include <algorithm>
#include <cstdio>
#include <map>
#include <string>

#include <flatsight/idl/HealthPubSubTypes.h>

#include "dds_options.hpp"
#include "flatsight/common/clock.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "flatsight/dds/json.hpp"
#include "verbs.hpp"

namespace flatsight::tools {

void add_health_verb(CLI::App& app, int& exit_code) {
  auto* verb = app.add_subcommand("health", "Show a table of the live services and their health");
  struct Options {
    DdsOptions dds;
    double wait_s = 2.5;
    bool json = false;
  };
  auto options = std::make_shared<Options>();
  add_dds_options(*verb, options->dds);
  verb->add_option("--wait", options->wait_s, "seconds to listen before printing")
      ->check(CLI::Range(0.5, 600.0))
      ->capture_default_str();
  verb->add_flag("--json", options->json, "print the last report of each service as JSON lines");
  verb->callback([options, &exit_code] {
    auto participant = join(options->dds, "flatsight-health");
    if (!participant) {
      exit_code = 1;
      return;
    }
    dds::Reader<idl::HealthPubSubType> reader(*participant, dds::kHealthTopic, 1024);
    std::map<std::string, idl::Health> last;  // by service@host:pid
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(options->wait_s);
    while (std::chrono::steady_clock::now() < until) {
      auto item = reader.pop_for(std::chrono::milliseconds(50));
      if (!item) continue;
      const auto& h = item->sample;
      last[h.service().to_string() + "@" + h.host().to_string() + ":" + std::to_string(h.pid())] = h;
    }
    if (options->json) {
      for (const auto& [key, h] : last) std::printf("%s\n", dds::to_json(h).dump().c_str());
    } else {
      std::printf("%-14s %-16s %7s %-8s %10s %10s %10s %10s  %s\n", "SERVICE", "HOST", "PID", "STATE",
                  "PROC p50", "PROC p99", "LAT p50", "LAT p99", "COUNTERS / MESSAGE");
      for (const auto& [key, h] : last) {
        std::string counters;
        const auto n = std::min(h.counter_names().size(), h.counter_values().size());
        for (std::size_t i = 0; i < n; ++i) {
          counters += (counters.empty() ? "" : " ") + h.counter_names()[i].to_string() + "=" +
                      std::to_string(h.counter_values()[i]);
        }
        if (h.message().size() > 0) counters += "  [" + h.message().to_string() + "]";
        std::printf("%-14s %-16s %7u %-8s %8.0fus %8.0fus %8.0fus %8.0fus  %s\n", h.service().c_str(),
                    h.host().c_str(), h.pid(), dds::name_of(h.state()), h.processing_p50_us(),
                    h.processing_p99_us(), h.latency_p50_us(), h.latency_p99_us(), counters.c_str());
      }
      if (last.empty()) std::fprintf(stderr, "flatsight health: no service reported within %.1f s\n", options->wait_s);
    }
    exit_code = last.empty() ? 1 : 0;
  });
}

}  // namespace flatsight::tools
