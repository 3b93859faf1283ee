// Another vendor's DDS on flatsight's topics: a peer written on Eclipse Cyclone DDS's C API
// (peers/cyclone_peer.c, its types compiled from idl/ by Cyclone's idlc) reads what the live
// services publish exactly as `flatsight echo` does, and writes a recorder command a flatsight
// reader receives. Fast DDS 2.9's XTypes TypeInformation made Cyclone drop every flatsight endpoint,
// so flatsight no longer sends it by default; the first two tests show what Fast DDS's own dynamic
// type discovery gets from the TypeObject alone: every type's TypeObject, and a type it can read
// with, except for types with an enumeration (a Fast DDS 2.9 limitation, with TypeInformation too).
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastrtps/types/DynamicData.h>
#include <fastrtps/types/DynamicDataFactory.h>
#include <fastrtps/types/DynamicPubSubType.h>
#include <fastrtps/types/DynamicType.h>
#include <fastrtps/types/DynamicTypeMember.h>
#include <fastrtps/types/TypeObject.h>

#include <flatsight/idl/HealthPubSubTypes.h>

#include "chain_setup.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "process.hpp"
#include "sample_makers.hpp"

namespace fs = flatsight;
using fs::testing::Process;
using fs::testing::source_dir;
using nlohmann::json;

namespace {

/// A Cyclone DDS configuration (CYCLONEDDS_URI) that keeps Cyclone's traffic on this machine and
/// still reaches the Fast DDS participants. Fast DDS (deploy/fastdds/one_host.xml) advertises only
/// this host's non-loopback addresses; Cyclone bound to `lo` alone discards those ("no unicast
/// address") and never matches. So Cyclone uses this host's own address, by unicast only: datagrams
/// to one's own address never leave the machine (the kernel delivers them through lo), and Fast DDS
/// sends to that address, its own, through 127.0.0.1. Without multicast, Cyclone announces itself every second to the
/// discovery ports of participant indices 0..31 at that address, where the Fast DDS participants
/// listen. A host with no non-loopback IPv4 address uses 127.0.0.1 throughout.
std::string cyclone_uri() {
  std::string address = "127.0.0.1";
  ifaddrs* interfaces = nullptr;
  if (getifaddrs(&interfaces) == 0) {
    for (const ifaddrs* i = interfaces; i != nullptr; i = i->ifa_next) {
      if (i->ifa_addr == nullptr || i->ifa_addr->sa_family != AF_INET) continue;
      if ((i->ifa_flags & IFF_UP) == 0 || (i->ifa_flags & IFF_LOOPBACK) != 0) continue;
      char text[INET_ADDRSTRLEN] = {};
      inet_ntop(AF_INET, &reinterpret_cast<const sockaddr_in*>(i->ifa_addr)->sin_addr, text, sizeof text);
      address = text;
      break;
    }
    freeifaddrs(interfaces);
  }
  return "<CycloneDDS><Domain Id=\"any\">"
         "<General><Interfaces><NetworkInterface address=\"" + address + "\"/></Interfaces>"
         "<AllowMulticast>false</AllowMulticast></General>"
         "<Discovery><Peers><Peer address=\"" + address + "\"/></Peers>"
         "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex><SPDPInterval>1s</SPDPInterval></Discovery>"
         "</Domain></CycloneDDS>";
}

/// The environment of every DDS process of these tests, Fast DDS and Cyclone DDS alike.
std::map<std::string, std::string> dds_env() {
  return {{"FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain())},
          {"FLATSIGHT_DDS_PROFILES", source_dir() + "/deploy/fastdds/one_host.xml"},
          {"CYCLONEDDS_URI", cyclone_uri()}};
}

fs::dds::ParticipantOptions participant_options(const std::string& name) {
  fs::dds::ParticipantOptions options;
  options.domain = fs::testing::test_domain();
  options.profiles_file = source_dir() + "/deploy/fastdds/one_host.xml";
  options.name = name;
  return options;
}

/// Waits up to `seconds` for `done()`.
template <typename F>
bool eventually(double seconds, F done) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (!done()) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return true;
}

/// The JSON objects a process printed, one a line; lines that are not JSON are counted in `bad`.
std::vector<json> json_lines(const std::string& text, int* bad) {
  std::vector<json> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    json j = json::parse(line, nullptr, false);
    if (j.is_object()) {
      out.push_back(std::move(j));
    } else {
      ++*bad;
    }
  }
  return out;
}

/// The first difference between what the Cyclone peer and `flatsight echo` printed for one
/// sample, as "path: cyclone != echo", or empty when they agree. Integers compare exactly;
/// other numbers as doubles, exactly (a float printed as 1 by one and as 1.0 by the other is
/// the same number).
std::string difference(const json& cyclone, const json& echo, const std::string& path = "") {
  const std::string where = (path.empty() ? std::string("(sample)") : path) + ": ";
  if (cyclone.is_number() && echo.is_number()) {
    const bool same = cyclone.is_number_integer() && echo.is_number_integer()
                          ? cyclone == echo
                          : cyclone.get<double>() == echo.get<double>();
    return same ? "" : where + cyclone.dump() + " != " + echo.dump();
  }
  if (cyclone.type() != echo.type()) return where + cyclone.dump() + " != " + echo.dump();
  if (cyclone.is_object()) {
    for (const auto& [key, value] : echo.items()) {
      if (!cyclone.contains(key)) return path + "." + key + ": missing from the Cyclone peer's sample";
    }
    for (const auto& [key, value] : cyclone.items()) {
      if (!echo.contains(key)) return path + "." + key + ": not a field flatsight echo prints";
      const std::string d = difference(value, echo[key], path + "." + key);
      if (!d.empty()) return d;
    }
    return "";
  }
  if (cyclone.is_array()) {
    if (cyclone.size() != echo.size()) {
      return where + std::to_string(cyclone.size()) + " entries != " + std::to_string(echo.size());
    }
    for (std::size_t i = 0; i < cyclone.size(); ++i) {
      const std::string d = difference(cyclone[i], echo[i], path + "[" + std::to_string(i) + "]");
      if (!d.empty()) return d;
    }
    return "";
  }
  return cyclone == echo ? "" : where + cyclone.dump() + " != " + echo.dump();
}

/// What identifies one sample of `topic` among those both readers received.
std::string key_of(const std::string& topic, const json& s) {
  auto field = [&](const char* name) { return s.contains(name) ? s[name].dump() : std::string("?"); };
  if (topic == fs::dds::kFlatnessProfilesTopic) return field("interval");
  if (topic == fs::dds::kStripProfilesTopic) return field("frame_seq");
  if (topic == fs::dds::kStripEventsTopic) return field("kind");
  return field("service") + "@" + field("stamp_ns");
}

/// Health reports received by the Cyclone reader, by flatsight echo and by both, counting only
/// those of a service from the time both had its first report to the time both had its last.
struct HealthOverlap {
  std::size_t cyclone = 0, echo = 0, both = 0;
};
using StampWindow = std::pair<std::int64_t, std::int64_t>;  ///< first and last stamp_ns

/// Widens the window of the service of health report `h` to its stamp.
void widen(std::map<std::string, StampWindow>& windows, const json& h) {
  const auto stamp = h.value("stamp_ns", std::int64_t{0});
  auto [it, added] = windows.emplace(h.value("service", std::string()), StampWindow{stamp, stamp});
  if (!added) it->second = {std::min(it->second.first, stamp), std::max(it->second.second, stamp)};
}

HealthOverlap health_overlap(const std::vector<json>& cyclone, const std::map<std::string, json>& echo) {
  std::map<std::string, StampWindow> cyclone_windows, echo_windows;
  for (const auto& h : cyclone) widen(cyclone_windows, h);
  for (const auto& [key, h] : echo) widen(echo_windows, h);
  auto inside = [&](const json& h) {
    const auto service = h.value("service", std::string());
    const auto stamp = h.value("stamp_ns", std::int64_t{0});
    const auto c = cyclone_windows.find(service);
    const auto e = echo_windows.find(service);
    if (c == cyclone_windows.end() || e == echo_windows.end()) return false;
    return stamp >= std::max(c->second.first, e->second.first) && stamp <= std::min(c->second.second, e->second.second);
  };
  HealthOverlap o;
  for (const auto& h : cyclone) {
    if (!inside(h)) continue;
    ++o.cyclone;
    if (echo.count(key_of(fs::dds::kHealthTopic, h)) != 0) ++o.both;
  }
  for (const auto& [key, h] : echo) o.echo += inside(h) ? 1 : 0;
  return o;
}

/// The number of writers the Cyclone peer last said it matched (0 before it said anything).
int matched_writers(const Process& peer) {
  static const std::regex line("matched ([0-9]+) writer");
  const std::string err = peer.err();
  int matched = 0;
  for (auto it = std::sregex_iterator(err.begin(), err.end(), line); it != std::sregex_iterator(); ++it) {
    matched = std::stoi((*it)[1]);
  }
  return matched;
}

/// Every health counter seen so far, by "service/counter".
void read_health(fs::dds::Reader<fs::idl::HealthPubSubType>& health, std::map<std::string, std::int64_t>& latest) {
  while (auto h = health.pop_for(std::chrono::milliseconds(0))) {
    for (std::size_t i = 0; i < h->sample.counter_names().size(); ++i) {
      latest[h->sample.service().to_string() + "/" + h->sample.counter_names()[i].to_string()] =
          static_cast<std::int64_t>(h->sample.counter_values()[i]);
    }
  }
}

namespace types = eprosima::fastrtps::types;
using eprosima::fastrtps::types::ReturnCode_t;

/// A Fast DDS participant that knows no flatsight type and learns them from discovery, as a
/// dynamic tool does: Fast DDS 2.9 calls on_type_discovery when a remote endpoint's complete
/// TypeObject (PID 0x0072) names a type the participant has not registered; no TypeLookup service
/// is involved. A plain participant: flatsight::dds::Participant would first register every
/// flatsight TypeObject in this process, and the types must come from the wire alone.
class TypeDiscovery : public eprosima::fastdds::dds::DomainParticipantListener {
 public:
  struct Found {
    types::DynamicType_ptr type;            ///< built by Fast DDS from the TypeObject
    std::vector<std::string> wire_members;  ///< the member names the TypeObject itself lists
  };

  /// `type_lookup`: also a TypeLookup client, to resolve a TypeInformation into the whole type.
  explicit TypeDiscovery(bool type_lookup = false) {
    auto* factory = eprosima::fastdds::dds::DomainParticipantFactory::get_instance();
    if (factory->load_XML_profiles_file(source_dir() + "/deploy/fastdds/one_host.xml") != ReturnCode_t::RETCODE_OK) return;
    eprosima::fastdds::dds::DomainParticipantQos qos;
    factory->get_default_participant_qos(qos);
    qos.name("flatsight-type-discovery");
    qos.wire_protocol().builtin.typelookup_config.use_client = type_lookup;
    participant_ = factory->create_participant(fs::testing::test_domain(), qos, this,
                                               eprosima::fastdds::dds::StatusMask::all());
    if (participant_ != nullptr) {
      subscriber_ = participant_->create_subscriber(eprosima::fastdds::dds::SUBSCRIBER_QOS_DEFAULT);
    }
  }
  ~TypeDiscovery() override {
    if (participant_ == nullptr) return;
    participant_->delete_contained_entities();
    eprosima::fastdds::dds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
  }
  TypeDiscovery(const TypeDiscovery&) = delete;
  TypeDiscovery& operator=(const TypeDiscovery&) = delete;

  eprosima::fastdds::dds::DomainParticipant* participant() const { return participant_; }

  /// What was discovered on `topic`, if anything yet.
  std::optional<Found> found(const std::string& topic) {
    std::lock_guard lock(mutex_);
    const auto it = found_.find(topic);
    if (it == found_.end()) return std::nullopt;
    return it->second;
  }
  /// How many TypeInformations discovery brought for `topic`.
  int type_information(const std::string& topic) {
    std::lock_guard lock(mutex_);
    return type_information_[topic];
  }

  /// A reader of `topic` with the discovered `type` and flatsight's QoS for it. The type's own
  /// TypeObject is not sent: Fast DDS would compare it with the writer's, generated by fastddsgen
  /// rather than built from a dynamic type; the type names match.
  eprosima::fastdds::dds::DataReader* reader(const std::string& topic, const types::DynamicType_ptr& type,
                                             fs::dds::TopicQos qos) {
    eprosima::fastdds::dds::TypeSupport support(new types::DynamicPubSubType(type));
    support->auto_fill_type_object(false);
    support->auto_fill_type_information(false);
    if (support.register_type(participant_) != ReturnCode_t::RETCODE_OK) return nullptr;
    auto* t = participant_->create_topic(topic, support.get_type_name(), eprosima::fastdds::dds::TOPIC_QOS_DEFAULT);
    return t == nullptr ? nullptr : subscriber_->create_datareader(t, fs::dds::reader_qos(qos));
  }

  void on_type_discovery(eprosima::fastdds::dds::DomainParticipant*, const eprosima::fastrtps::rtps::SampleIdentity&,
                         const eprosima::fastrtps::string_255& topic, const types::TypeIdentifier*,
                         const types::TypeObject* object, types::DynamicType_ptr type) override {
    try {  // nothing may leave a DDS callback
      if (type == nullptr || object == nullptr || object->_d() != types::EK_COMPLETE ||
          object->complete()._d() != types::TK_STRUCTURE) {
        return;
      }
      Found f{type, {}};
      for (const auto& m : object->complete().struct_type().member_seq()) f.wire_members.push_back(m.detail().name());
      std::lock_guard lock(mutex_);
      found_.emplace(topic.to_string(), std::move(f));
    } catch (...) {
    }
  }
  void on_type_information_received(eprosima::fastdds::dds::DomainParticipant*, const eprosima::fastrtps::string_255 topic,
                                    const eprosima::fastrtps::string_255 type_name,
                                    const types::TypeInformation& information) override {
    try {
      std::lock_guard lock(mutex_);
      ++type_information_[topic.to_string()];
      informations_.emplace(topic.to_string(), std::make_pair(type_name.to_string(), information));
    } catch (...) {
    }
  }

  /// Asks the TypeLookup service for the whole type of `topic`, from the TypeInformation its
  /// writer advertised; the type once it has come.
  types::DynamicType_ptr resolve(const std::string& topic, double seconds) {
    std::pair<std::string, types::TypeInformation> information;
    {
      std::lock_guard lock(mutex_);
      const auto it = informations_.find(topic);
      if (it == informations_.end()) return types::DynamicType_ptr();
      information = it->second;
    }
    std::function<void(const std::string&, const types::DynamicType_ptr)> done =
        [this](const std::string&, const types::DynamicType_ptr type) {
          std::lock_guard lock(mutex_);
          resolved_ = type;
        };
    participant_->register_remote_type(information.second, information.first, done);
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < until) {
      {
        std::lock_guard lock(mutex_);
        if (resolved_ != nullptr) return resolved_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return types::DynamicType_ptr();
  }

 private:
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::mutex mutex_;
  std::map<std::string, Found> found_;
  std::map<std::string, int> type_information_;
  std::map<std::string, std::pair<std::string, types::TypeInformation>> informations_;
  types::DynamicType_ptr resolved_;
};

/// `type` has every field of FlatnessProfile, and a profile dds_peer published (sample 0) read
/// with it has the defect and the coverage (a field after the enumeration) that were written.
void check_whole_flatness_type(TypeDiscovery& tool, const types::DynamicType_ptr& type);

/// Reads one flatness profile with `type` on `tool`'s participant: its defect and coverage.
bool read_defect_and_coverage(TypeDiscovery& tool, const types::DynamicType_ptr& type, std::string* defect,
                              float* coverage) {
  eprosima::fastdds::dds::DataReader* reader = tool.reader(fs::dds::kFlatnessProfilesTopic, type, fs::dds::TopicQos::kLatched);
  if (reader == nullptr) return false;
  types::DynamicData* data = types::DynamicDataFactory::get_instance()->create_data(type);
  bool got = false;
  eventually(20.0, [&] {
    eprosima::fastdds::dds::SampleInfo info;
    while (!got && reader->take_next_sample(data, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      got = true;
      data->get_enum_value(*defect, data->get_member_id_by_name("defect"));
      *coverage = data->get_float32_value(data->get_member_id_by_name("coverage"));
    }
    return got;
  });
  types::DynamicDataFactory::get_instance()->delete_data(data);
  return got;
}

void check_whole_flatness_type(TypeDiscovery& tool, const types::DynamicType_ptr& type) {
  std::map<std::string, types::DynamicTypeMember*> members;
  type->get_all_members_by_name(members);
  CHECK(members.size() == 24);
  CHECK(members.count("defect") == 1);
  std::string defect;
  float coverage = 0.0f;
  REQUIRE(read_defect_and_coverage(tool, type, &defect, &coverage));
  fs::idl::FlatnessProfile sent;
  fs::testing::make_sample(sent, 0);
  CHECK(defect == "QUARTER_BUCKLE");
  CHECK(coverage == sent.coverage());
}

}  // namespace

// Fast DDS 2.9 builds a dynamic type from a struct's TypeObject alone; an enumeration member refers
// to the enumeration's own TypeObject, which discovery does not carry, and is silently left out:
// the type has 23 of FlatnessProfile's 24 fields and every field after `defect` decodes from the
// wrong offset (StripEvent and Health lose their enumerations the same way). This holds with
// TypeInformation too; only TypeInformation plus a TypeLookup server in the publishing participant,
// which flatsight does not run, gives the whole type.
// Expected to fail until Fast DDS builds the whole type: then drop [!shouldfail] and update
// docs/topics.md. Hidden ([.]): CTest runs it alone in a process of its own
// (system_fastdds_type_object), where no flatsight type was registered before.
TEST_CASE("a Fast DDS participant that knows no flatsight type reads a flatness profile with the type it discovers",
          "[.type_object][xtypes][!shouldfail]") {
  unsetenv("FLATSIGHT_DDS_TYPE_INFORMATION");
  TypeDiscovery tool;
  REQUIRE(tool.participant() != nullptr);
  Process flatness({DDS_PEER, "publish", "FlatnessProfile", "--count", "1"}, dds_env());
  REQUIRE(eventually(20.0, [&] { return tool.found(fs::dds::kFlatnessProfilesTopic).has_value(); }));
  const types::DynamicType_ptr type = tool.found(fs::dds::kFlatnessProfilesTopic)->type;
  check_whole_flatness_type(tool, type);
  CHECK(flatness.wait(20) == 0);
}

// With FLATSIGHT_DDS_TYPE_INFORMATION=1 the publishers advertise the TypeInformation and answer
// TypeLookup requests: a Fast DDS tool resolves the whole type, enumerations included (what the
// TypeObject alone does not give, above). Hidden ([.]): run alone by CTest
// (system_fastdds_type_lookup), in a process where no flatsight type was registered before.
TEST_CASE("with TypeInformation on, a Fast DDS participant that knows no flatsight type resolves the whole type "
          "through the TypeLookup service and reads a flatness profile with it",
          "[.type_lookup][xtypes]") {
  TypeDiscovery tool(true);
  REQUIRE(tool.participant() != nullptr);
  auto env = dds_env();
  env["FLATSIGHT_DDS_TYPE_INFORMATION"] = "1";
  Process flatness({DDS_PEER, "publish", "FlatnessProfile", "--count", "1"}, env);
  REQUIRE(eventually(20.0, [&] { return tool.type_information(fs::dds::kFlatnessProfilesTopic) > 0; }));
  const types::DynamicType_ptr type = tool.resolve(fs::dds::kFlatnessProfilesTopic, 20.0);
  INFO("dds_peer: " << flatness.err());
  REQUIRE(type != nullptr);
  check_whole_flatness_type(tool, type);
  CHECK(flatness.wait(20) == 0);
}

TEST_CASE("without TypeInformation a Fast DDS participant that knows no flatsight type gets every type's TypeObject and reads with it",
          "[system][cyclone][xtypes]") {
  // The default: the publishers advertise the TypeObject, not the TypeInformation.
  unsetenv("FLATSIGHT_DDS_TYPE_INFORMATION");
  TypeDiscovery tool;
  REQUIRE(tool.participant() != nullptr);
  Process flatness({DDS_PEER, "publish", "FlatnessProfile", "--count", "1"}, dds_env());
  Process strip({DDS_PEER, "publish", "StripProfile", "--count", "3"}, dds_env());
  if (!eventually(20.0, [&] {
        return tool.found(fs::dds::kFlatnessProfilesTopic) && tool.found(fs::dds::kStripProfilesTopic);
      })) {
    FAIL("types not discovered; dds_peer FlatnessProfile: " << flatness.err() << "\ndds_peer StripProfile: " << strip.err());
  }
  CHECK(tool.type_information(fs::dds::kFlatnessProfilesTopic) == 0);
  CHECK(tool.type_information(fs::dds::kStripProfilesTopic) == 0);
  // The complete TypeObject names every field of idl/FlatnessProfile.idl, in order.
  const std::vector<std::string> fields = {
      "strip_id", "interval", "start_m", "end_m", "start_stamp_ns", "end_stamp_ns", "frames", "fibre_x_mm",
      "iunits", "steepness_pct", "fibre_valid", "zone_iunits", "shape_coefficients", "defect", "max_iunits",
      "quality_flags", "quality", "coverage", "points_interpolated", "points_despiked", "fibres_invalid",
      "rigid_motion_mm", "rigid_reference_fibres", "defect_score"};
  CHECK(tool.found(fs::dds::kFlatnessProfilesTopic)->wire_members == fields);
  CHECK(tool.found(fs::dds::kFlatnessProfilesTopic)->type->get_name() == "flatsight::idl::FlatnessProfile");

  // A strip profile (no enumeration in it, see the test above) read with the type built from it is
  // the one written, every field.
  const types::DynamicType_ptr type = tool.found(fs::dds::kStripProfilesTopic)->type;
  eprosima::fastdds::dds::DataReader* reader = tool.reader(fs::dds::kStripProfilesTopic, type, fs::dds::TopicQos::kStream);
  REQUIRE(reader != nullptr);
  std::map<std::uint64_t, fs::idl::StripProfile> received;
  types::DynamicData* data = types::DynamicDataFactory::get_instance()->create_data(type);
  auto id = [&](const char* name) { return data->get_member_id_by_name(name); };
  auto floats = [&](const char* name) {
    std::vector<float> out;
    if (types::DynamicData* sequence = data->loan_value(id(name))) {
      for (std::uint32_t i = 0; i < sequence->get_item_count(); ++i) out.push_back(sequence->get_float32_value(i));
      data->return_loaned_value(sequence);
    }
    return out;
  };
  eventually(20.0, [&] {
    eprosima::fastdds::dds::SampleInfo info;
    while (reader->take_next_sample(data, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      fs::idl::StripProfile p;
      p.frame_seq(data->get_uint64_value(id("frame_seq")));
      p.stamp_ns(data->get_int64_value(id("stamp_ns")));
      p.x_mm(floats("x_mm"));
      p.z_mm(floats("z_mm"));
      if (types::DynamicData* valid = data->loan_value(id("valid"))) {
        for (std::uint32_t i = 0; i < valid->get_item_count(); ++i) p.valid().push_back(valid->get_byte_value(i));
        data->return_loaned_value(valid);
      }
      p.strip_present(data->get_bool_value(id("strip_present")));
      p.left_edge_mm(data->get_float32_value(id("left_edge_mm")));
      p.right_edge_mm(data->get_float32_value(id("right_edge_mm")));
      p.quality(data->get_float32_value(id("quality")));
      p.columns_found(data->get_uint32_value(id("columns_found")));
      p.gaps_filled(data->get_uint32_value(id("gaps_filled")));
      p.splines_removed(data->get_uint32_value(id("splines_removed")));
      p.residual_px(data->get_float32_value(id("residual_px")));
      p.processing_us(data->get_float32_value(id("processing_us")));
      received[p.frame_seq()] = p;
    }
    return received.size() >= 3;
  });
  types::DynamicDataFactory::get_instance()->delete_data(data);
  REQUIRE(received.size() == 3);
  for (const auto& [seq, p] : received) {
    INFO("frame_seq " << seq);
    fs::idl::StripProfile sent;
    fs::testing::make_sample(sent, static_cast<int>(seq));
    CHECK(p == sent);
  }
  CHECK(strip.wait(20) == 0);
}

TEST_CASE("under the live chain a Cyclone DDS reader receives every flatsight topic as flatsight echo prints it",
          "[system][cyclone][chain]") {
  const fs::testing::ChainFiles chain = fs::testing::prepare_chain("flatsight-cyclone-chain");
  const auto env = dds_env();
  const std::string domain = env.at("FLATSIGHT_DOMAIN");
  std::string error;
  auto participant = fs::dds::Participant::create(participant_options("flatsight-cyclone-test"), &error);
  INFO(error);
  REQUIRE(participant);
  fs::dds::Reader<fs::idl::HealthPubSubType> health(*participant, fs::dds::kHealthTopic, 256);
  std::map<std::string, std::int64_t> counters;
  auto counter = [&](const std::string& key) {
    read_health(health, counters);
    return counters.count(key) != 0 ? counters[key] : -1;
  };

  Process integration({fs::testing::bin("flatsight-integration"), "--config", chain.integration_config}, env);
  Process extraction({fs::testing::bin("flatsight-extraction"), "--config", chain.extraction_config}, env);
  if (!eventually(30.0, [&] { return counter("integration/strip_profiles_writers") >= 1; })) {
    FAIL("no link extraction -> integration; integration: " << integration.err() << "\nextraction: " << extraction.err());
  }

  // One reader per topic and per vendor, all up before the camera starts.
  const std::vector<std::string> topics = {fs::dds::kFlatnessProfilesTopic, fs::dds::kStripProfilesTopic,
                                           fs::dds::kStripEventsTopic, fs::dds::kHealthTopic};
  const std::map<std::string, int> writers = {{fs::dds::kFlatnessProfilesTopic, 1},
                                              {fs::dds::kStripProfilesTopic, 1},
                                              {fs::dds::kStripEventsTopic, 1},
                                              {fs::dds::kHealthTopic, 2}};  // integration, extraction
  std::map<std::string, std::unique_ptr<Process>> cyclone, echo;
  for (const auto& t : topics) {
    cyclone[t] = std::make_unique<Process>(
        std::vector<std::string>{CYCLONE_PEER, "read", t, "--domain", domain, "--timeout", "150"}, env);
    echo[t] = std::make_unique<Process>(
        std::vector<std::string>{fs::testing::bin("flatsight"), "echo", t, "--timeout", "150"}, env);
  }
  for (const auto& t : topics) {
    if (!eventually(30.0, [&] { return matched_writers(*cyclone[t]) >= writers.at(t); })) {
      FAIL("cyclone_peer read " << t << " did not match " << writers.at(t) << " writer(s): " << cyclone[t]->err());
    }
  }
  // Fast DDS sees the Cyclone reader too: the integration, echo and Cyclone read strip profiles.
  if (!eventually(10.0, [&] { return counter("extraction/strip_profiles_readers") >= 3; })) {
    FAIL("the extraction sees " << counter("extraction/strip_profiles_readers") << " strip profile readers, not 3");
  }

  Process acquisition({fs::testing::bin("flatsight-acquisition"), "--config", chain.acquisition_config,
                       "--wait-for-readers", "30"},
                      env);
  auto tail_out = [](const Process& p) { return p.out().find("\"TAIL_OUT\"") != std::string::npos; };
  CHECK(eventually(90.0, [&] {
    return tail_out(*cyclone[fs::dds::kStripEventsTopic]) && tail_out(*echo[fs::dds::kStripEventsTopic]);
  }));
  // The camera stops first, so that both readers have had the last strip profile when they stop.
  acquisition.signal(SIGTERM);
  CHECK(acquisition.wait(20) == 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the last profiles, a health report
  INFO("acquisition: " << acquisition.err().substr(0, 2000));
  INFO("extraction: " << extraction.err().substr(0, 2000));
  INFO("integration: " << integration.err().substr(0, 3000));
  for (const auto& t : topics) {
    INFO("topic " << t);
    cyclone[t]->signal(SIGTERM);
    echo[t]->signal(SIGTERM);
    CHECK(cyclone[t]->wait(20) == 0);
    CHECK(echo[t]->wait(20) == 0);
  }
  for (Process* s : {&extraction, &integration}) {
    s->signal(SIGTERM);
    CHECK(s->wait(20) == 0);
  }

  std::map<std::string, std::size_t> received, both;
  for (const auto& t : topics) {
    INFO("topic " << t << "; cyclone_peer: " << cyclone[t]->err().substr(0, 1000)
                   << "\nflatsight echo: " << echo[t]->err().substr(0, 1000));
    int bad = 0;
    const std::vector<json> from_cyclone = json_lines(cyclone[t]->out(), &bad);
    CHECK(bad == 0);  // every line the peer printed is a JSON object
    int echo_bad = 0;
    std::map<std::string, json> from_echo;
    for (auto& s : json_lines(echo[t]->out(), &echo_bad)) {
      const std::string key = key_of(t, s);
      from_echo[key] = std::move(s);
    }
    received[t] = from_cyclone.size();
    std::string cyclone_only;
    for (const json& s : from_cyclone) {
      const auto found = from_echo.find(key_of(t, s));
      if (found == from_echo.end()) {
        cyclone_only += " " + key_of(t, s);
        continue;
      }
      ++both[t];
      INFO("sample " << key_of(t, s));
      CHECK(difference(s, found->second) == "");
    }
    // Both readers received the same samples: the latched topics all of them; the stream of
    // strip profiles nearly all (reliable, but a writer keeps only the last 32 for a slow reader);
    // health most of what was published while both were there (best effort and volatile: a
    // reader has no report from before it matched the service's writer, nor its last ones).
    INFO(both[t] << " of " << from_cyclone.size() << " samples also received by flatsight echo (" << from_echo.size()
                 << "); only Cyclone had:" << cyclone_only.substr(0, 300));
    if (t == fs::dds::kHealthTopic) {
      const HealthOverlap o = health_overlap(from_cyclone, from_echo);
      INFO("while both read a service's health: " << o.both << " reports in both, " << o.cyclone << " from Cyclone, "
                                                   << o.echo << " from flatsight echo");
      CHECK(o.both >= 3);
      CHECK(o.both * 10 >= o.cyclone * 8);
      CHECK(o.both * 10 >= o.echo * 8);
    } else if (t == fs::dds::kStripProfilesTopic) {
      CHECK(both[t] * 100 >= from_cyclone.size() * 95);
      CHECK(both[t] * 100 >= from_echo.size() * 95);
    } else {
      CHECK(both[t] == from_cyclone.size());
      CHECK(both[t] == from_echo.size());
    }
  }
  CHECK(received[fs::dds::kFlatnessProfilesTopic] >= 2);
  CHECK(received[fs::dds::kStripProfilesTopic] >= 50);
  CHECK(received[fs::dds::kHealthTopic] >= 3);
  const std::string events = cyclone[fs::dds::kStripEventsTopic]->out();
  CHECK(events.find("\"kind\":\"HEAD_IN\"") != std::string::npos);
  CHECK(events.find("\"kind\":\"TAIL_OUT\"") != std::string::npos);
  CHECK(both[fs::dds::kStripEventsTopic] == 2);
}

TEST_CASE("a recorder command written by a Cyclone DDS writer reaches a flatsight reader", "[system][cyclone][recorder]") {
  const auto env = dds_env();
  Process echo({fs::testing::bin("flatsight"), "echo", fs::dds::kRecorderCommandTopic, "--count", "1", "--timeout", "40"},
               env);
  Process writer({CYCLONE_PEER, "write-command", "--domain", env.at("FLATSIGHT_DOMAIN"), "--id", "4711", "--action",
                  "START_RECORDING", "--file", "/tmp/coil 4711 \"night\".fsr", "--origin", "cyclone-peer"},
                 env);
  const int echo_rc = echo.wait(45);
  INFO("flatsight echo: " << echo.out() << echo.err());
  INFO("cyclone_peer: " << writer.err());
  REQUIRE(echo_rc == 0);
  int bad = 0;
  const auto lines = json_lines(echo.out(), &bad);
  REQUIRE(lines.size() == 1);
  const json& command = lines[0];
  CHECK(command["command_id"] == 4711);
  CHECK(command["action"] == "START_RECORDING");
  CHECK(command["file"] == "/tmp/coil 4711 \"night\".fsr");
  CHECK(command["origin"] == "cyclone-peer");
  CHECK(command["playback_rate"] == 1.0);
  CHECK(writer.wait(30) == 0);
}
