// DDS Security (deploy/security/make-site): the site's identities, governance and permissions with
// real participants in other processes. Authenticated identities exchange samples as their grants
// allow; a participant without an identity, or with one from another site's CA, receives nothing;
// an operator may read but not command the recorder; the whole chain runs secured and the PLC
// bridge gets its profiles.
#include <catch2/catch.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <regex>
#include <string>
#include <thread>

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>

#include "chain_setup.hpp"
#include "flatsight/dds/endpoints.hpp"
#include "process.hpp"

namespace fs = flatsight;
using fs::testing::Process;
using fs::testing::source_dir;
namespace fsys = std::filesystem;

namespace {

/// A site made with deploy/security/make-site in a directory of its own (once per test process).
const std::string& site(const std::string& name) {
  static std::map<std::string, std::string> sites;
  auto& dir = sites[name];
  if (!dir.empty()) return dir;
  dir = fs::testing::temp_dir("flatsight-security-" + name) + "/site";
  Process make({"/bin/bash", source_dir() + "/deploy/security/make-site", "--out", dir, "--site", name,
                "--days", "30"});
  INFO("make-site: " << make.err() << make.out());
  REQUIRE(make.wait(60) == 0);
  return dir;
}

std::map<std::string, std::string> identity(const std::string& site_name, const std::string& who) {
  return {{"FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain())},
          {"FLATSIGHT_DDS_PROFILES", site(site_name) + "/" + who + "/profile.xml"}};
}

std::map<std::string, std::string> anonymous() {
  return {{"FLATSIGHT_DOMAIN", std::to_string(fs::testing::test_domain())},
          {"FLATSIGHT_DDS_PROFILES", source_dir() + "/deploy/fastdds/one_host.xml"}};
}

Process peer(const std::string& mode, const std::string& type, const std::map<std::string, std::string>& env,
             int timeout_s = 30) {
  return Process({DDS_PEER, mode, type, "--count", "3", "--timeout", std::to_string(timeout_s)}, env);
}

}  // namespace

TEST_CASE("make-site refuses bad arguments and will not replace a site's CA", "[system][security]") {
  const std::string dir = site("plant-a");
  Process again({"/bin/bash", source_dir() + "/deploy/security/make-site", "--out", dir});
  CHECK(again.wait(30) == 1);
  CHECK(again.err().find("refusing to replace a site's CA") != std::string::npos);
  Process days({"/bin/bash", source_dir() + "/deploy/security/make-site", "--out", dir + "-x", "--days", "ten"});
  CHECK(days.wait(30) == 2);
  CHECK(days.err().find("--days: expected a number of days, got 'ten'") != std::string::npos);
  Process domains({"/bin/bash", source_dir() + "/deploy/security/make-site", "--out", dir + "-y", "--domains", "5-300"});
  CHECK(domains.wait(30) == 2);
  CHECK(domains.err().find("--domains") != std::string::npos);
  // What was made verifies against the site's CA.
  for (const char* doc : {"governance", "permissions"}) {
    Process verify({"/usr/bin/openssl", "smime", "-verify", "-in", dir + "/" + doc + ".p7s", "-CAfile",
                    dir + "/ca.pem", "-text", "-out", "/dev/null"});
    CHECK(verify.wait(30) == 0);
  }
  Process cert({"/usr/bin/openssl", "verify", "-CAfile", dir + "/ca.pem", dir + "/operator/cert.pem"});
  CHECK(cert.wait(30) == 0);
}

TEST_CASE("every XML file make-site writes is well formed for a strict parser, for one host and two",
          "[system][security]") {
  // Fast DDS' own parser forgives what others do not (a "--" inside a comment of the governance
  // once); another vendor's tools read the same files, so they are checked with Python's expat.
  for (const char* transport : {"one_host", "two_hosts"}) {
    INFO("transport " << transport);
    const std::string dir = fs::testing::temp_dir(std::string("flatsight-security-xml-") + transport) + "/site";
    Process make({"/bin/bash", source_dir() + "/deploy/security/make-site", "--out", dir, "--transport", transport,
                  "--days", "30"});
    INFO("make-site: " << make.err() << make.out());
    REQUIRE(make.wait(60) == 0);
    Process parse({"/usr/bin/python3", "-c",
                   "import glob, sys, xml.dom.minidom\n"
                   "files = sorted(glob.glob(sys.argv[1] + '/**/*.xml', recursive=True))\n"
                   "for f in files:\n"
                   "    try: xml.dom.minidom.parse(f)\n"
                   "    except Exception as e: print(f, e); sys.exit(1)\n"
                   "print(len(files), 'parsed')\n"
                   "sys.exit(0 if len(files) >= 3 else 2)\n",
                   dir});
    const int rc = parse.wait(60);
    INFO("parser: " << parse.out() << parse.err());
    CHECK(rc == 0);
    if (std::string(transport) == "two_hosts") {
      std::ifstream in(dir + "/operator/profile.xml");
      const std::string xml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      CHECK(xml.find("<maxMessageSize>1472</maxMessageSize>") != std::string::npos);
    }
    fsys::remove_all(fsys::path(dir).parent_path());
  }
}

TEST_CASE("an operator reads the profiles; no identity or another site's identity receives nothing",
          "[system][security]") {
  Process operator_reader = peer("expect", "FlatnessProfile", identity("plant-a", "operator"));
  Process anonymous_reader = peer("expect", "FlatnessProfile", anonymous(), 20);
  Process foreign_reader = peer("expect", "FlatnessProfile", identity("plant-b", "operator"), 20);
  std::this_thread::sleep_for(std::chrono::seconds(1));
  Process integration = peer("publish", "FlatnessProfile", identity("plant-a", "integration"));
  CHECK(integration.wait(60) == 0);
  INFO("publisher: " << integration.err());
  CHECK(operator_reader.wait(40) == 0);
  CHECK(operator_reader.out() == "3\n");
  // Both stay unauthenticated: not one sample in 20 s, while the operator got all three.
  CHECK(anonymous_reader.wait(40) == 3);
  CHECK(anonymous_reader.out() == "0\n");
  CHECK(foreign_reader.wait(40) == 3);
  CHECK(foreign_reader.out() == "0\n");
}

TEST_CASE("an operator cannot command the recorder; an engineer can", "[system][security]") {
  // The recorder waits for as long as both writers may take: each secured participant's
  // authentication and the operator's refusal take seconds each on a loaded machine (CI once
  // spent more than 25 s before the engineer had matched).
  Process recorder = peer("expect", "RecorderCommand", identity("plant-a", "recorder"), 120);
  std::this_thread::sleep_for(std::chrono::seconds(1));
  Process operator_writer = peer("publish", "RecorderCommand", identity("plant-a", "operator"));
  const int refused = operator_writer.wait(30);
  CHECK(refused != 0);
  CHECK(operator_writer.err().find("cannot create DDS writer on flatsight/recorder/command") != std::string::npos);
  // Nothing reached the recorder from the operator; an engineer's commands do.
  Process engineer = peer("publish", "RecorderCommand", identity("plant-a", "engineer"), 60);
  const int engineer_rc = engineer.wait(90);
  const int recorder_rc = recorder.wait(60);
  INFO("engineer: " << engineer.err() << "\nrecorder: " << recorder.err());
  CHECK(engineer_rc == 0);
  CHECK(recorder_rc == 0);
  CHECK(recorder.out() == "3\n");
}

TEST_CASE("secured, the whole chain runs and the PLC bridge serves the integration's profiles",
          "[system][security][chain]") {
  const fs::testing::ChainFiles chain = fs::testing::prepare_chain("flatsight-security-chain", "zones: 8\n");
  const std::string bridge_config = chain.dir + "/bridge.yaml";
  std::ofstream(bridge_config) << "server:\n  bind: 127.0.0.1\n  port: 0\nregisters:\n  zones: 8\n";
  // This process reads as the operator (its only participant: the profile is its default).
  for (const auto& [k, v] : identity("plant-a", "operator")) setenv(k.c_str(), v.c_str(), 1);
  std::string error;
  auto participant = fs::dds::Participant::create({}, &error);
  REQUIRE(participant);
  fs::dds::Reader<fs::idl::FlatnessProfilePubSubType> profiles(*participant, fs::dds::kFlatnessProfilesTopic, 256);
  fs::dds::Reader<fs::idl::StripEventPubSubType> events(*participant, fs::dds::kStripEventsTopic, 16);
  Process bridge({fs::testing::bin("flatsight-hmi-bridge"), "--config", bridge_config}, identity("plant-a", "hmi-bridge"));
  Process integration({fs::testing::bin("flatsight-integration"), "--config", chain.integration_config},
                      identity("plant-a", "integration"));
  Process extraction({fs::testing::bin("flatsight-extraction"), "--config", chain.extraction_config},
                     identity("plant-a", "extraction"));
  REQUIRE(profiles.wait_for_writers(1, std::chrono::seconds(40)));
  std::this_thread::sleep_for(std::chrono::seconds(3));  // extraction -> integration matched too
  Process acquisition({fs::testing::bin("flatsight-acquisition"), "--config", chain.acquisition_config,
                       "--wait-for-readers", "30", "--speed-readers", "2"},
                      identity("plant-a", "acquisition"));
  int received = 0;
  bool tail = false;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (!tail && std::chrono::steady_clock::now() < until) {
    if (profiles.pop_for(std::chrono::milliseconds(50))) ++received;
    while (auto e = events.pop_for(std::chrono::milliseconds(0))) {
      if (e->sample.kind() == fs::idl::StripEventKind::TAIL_OUT) tail = true;
    }
  }
  INFO("extraction: " << extraction.err().substr(0, 2000) << "\nintegration: " << integration.err().substr(0, 2000));
  REQUIRE(tail);
  CHECK(received >= 2);
  // The bridge got them too: a PLC reads the profile block's sequence_begin (register 100, 4x00101),
  // which is nonzero once a profile was mapped.
  std::smatch m;
  const std::string log = bridge.err();
  REQUIRE(std::regex_search(log, m, std::regex("Modbus server on tcp [0-9.]+:([0-9]+)")));
  Process mbpoll({"/usr/bin/mbpoll", "-m", "tcp", "-a", "1", "-r", "101", "-c", "1", "-t", "4", "-1", "-o", "1",
                  "-p", m[1].str(), "127.0.0.1"});
  REQUIRE(mbpoll.wait(20) == 0);
  INFO("mbpoll: " << mbpoll.out());
  std::smatch value;
  const std::string polled = mbpoll.out();
  REQUIRE(std::regex_search(polled, value, std::regex("\\[101\\]:\\s*(-?[0-9]+)")));
  CHECK(std::stoi(value[1].str()) != 0);
  for (Process* s : {&acquisition, &extraction, &integration, &bridge}) {
    s->signal(SIGTERM);
    CHECK(s->wait(20) == 0);
  }
}

TEST_CASE("a service whose identity may not publish says which writer was refused and exits 1, not aborting",
          "[system][security]") {
  // The operator's identity may read every topic and publish none: the extraction's and the
  // integration's first writer is refused. Each must say so and close its participant (an
  // aborted secured participant once kept the next one from authenticating), exit code 1.
  const fs::testing::ChainFiles chain = fs::testing::prepare_chain("flatsight-security-refused", "");
  Process extraction({fs::testing::bin("flatsight-extraction"), "--config", chain.extraction_config},
                     identity("plant-a", "operator"));
  Process integration({fs::testing::bin("flatsight-integration"), "--config", chain.integration_config},
                      identity("plant-a", "operator"));
  const int extraction_rc = extraction.wait(60);
  const int integration_rc = integration.wait(60);
  INFO("extraction: " << extraction.err() << "\nintegration: " << integration.err());
  CHECK(extraction_rc == 1);
  CHECK(integration_rc == 1);
  for (const std::string& err : {extraction.err(), integration.err()}) {
    CHECK(err.find("cannot create DDS writer on flatsight/") != std::string::npos);
    CHECK(err.find("terminate") == std::string::npos);
  }
}
