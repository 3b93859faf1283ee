#pragma once
// The latest value of every service's health counter seen on flatsight/health, keyed
// "<service>/<counter>", for the system tests that wait on a chain's counters.

#include <cstdint>
#include <map>
#include <string>

#include <flatsight/idl/HealthPubSubTypes.h>

#include "flatsight/dds/endpoints.hpp"

namespace flatsight::testing {

/// Takes every health sample waiting in `health` into `latest`.
inline void read_health(dds::Reader<idl::HealthPubSubType>& health, std::map<std::string, std::int64_t>& latest) {
  while (auto h = health.pop_for(std::chrono::milliseconds(0))) {
    for (std::size_t i = 0; i < h->sample.counter_names().size(); ++i) {
      latest[h->sample.service().to_string() + "/" + h->sample.counter_names()[i].to_string()] =
          static_cast<std::int64_t>(h->sample.counter_values()[i]);
    }
  }
}

}  // namespace flatsight::testing
