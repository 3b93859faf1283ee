#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "flatsight/pipeline/integration_settings.hpp"
#include "flatsight/pipeline/strip_integrator.hpp"

using namespace flatsight;
using namespace flatsight::pipeline;

namespace {

// A frame of a flat strip between the given edges (mm), 2 mm columns over the roll path.
StripProfileData frame(std::uint64_t seq, double left, double right) {
  StripProfileData p;
  p.frame_seq = seq;
  p.stamp_ns = 1'000'000'000LL + static_cast<std::int64_t>(seq) * 20'000'000LL;  // 50 fps
  for (double x = -900.0; x <= 900.0; x += 2.0) {
    const bool on = x >= left && x <= right;
    p.x_mm.push_back(static_cast<float>(x));
    p.z_mm.push_back(on ? 1.0F : 0.0F);
    p.valid.push_back(on ? 1 : 0);
  }
  p.strip_present = true;
  p.left_edge_mm = static_cast<float>(left);
  p.right_edge_mm = static_cast<float>(right);
  p.status = stripe::ExtractionStatus::kOk;
  return p;
}

}  // namespace

TEST_CASE("a strip begins where its width has settled, not while its head is seen growing",
          "[pipeline]") {
  StripIntegratorParams params;
  params.head_frames = 3;
  params.head_width_tolerance_mm = 10.0;
  StripIntegrator integ(params);
  std::uint64_t seq = 0;
  for (int k = 0; k < 20; ++k) integ.add_speed(1'000'000'000LL + k * 20'000'000LL, 1.0, true);
  // The head: 900, 1100, 1300, 1450 mm seen, then the full 1500 mm.
  for (double w : {900.0, 1100.0, 1300.0, 1450.0}) integ.add_profile(frame(seq++, -w / 2, w / 2));
  StripEventData e;
  CHECK_FALSE(integ.pop_event(e));
  const std::uint64_t settled = seq;
  for (int k = 0; k < 5; ++k) integ.add_profile(frame(seq++, -750.0, 750.0));
  REQUIRE(integ.pop_event(e));
  CHECK(e.kind == StripEventData::Kind::kHeadIn);
  // The strip starts at the first frame of full width.
  CHECK(e.stamp_ns == frame(settled, -750.0, 750.0).stamp_ns);
  // A head that grows slowly (8 mm a frame) is compared with the first frame of its run, not the
  // previous one: it begins only once three frames lie within 10 mm of each other.
  StripIntegrator slow(params);
  std::uint64_t q = 100;
  std::int64_t begun = 0;
  for (double w : {1460.0, 1468.0, 1476.0, 1484.0, 1492.0, 1500.0, 1500.0}) {
    if (w == 1492.0) begun = frame(q, -w / 2, w / 2).stamp_ns;
    slow.add_speed(frame(q, 0, 1).stamp_ns, 1.0, true);
    slow.add_profile(frame(q++, -w / 2, w / 2));
  }
  REQUIRE(slow.pop_event(e));
  CHECK(e.stamp_ns == begun);
  std::string why;
  params.head_width_tolerance_mm = 0.0;
  CHECK_FALSE(params.validate(&why));
  CHECK(why.find("head_width_tolerance_mm") != std::string::npos);
}

TEST_CASE("a strip whose width jumps before its first profile starts its integration again",
          "[pipeline]") {
  // 500 mm of roll path taken for product (its stripe broken by a reflection) for 20 frames, then
  // the real 1500 mm strip: the first profile must come from the real strip only.
  StripIntegratorParams params;
  params.integration.interval_m = 0.5;
  StripIntegrator integ(params);
  std::uint64_t seq = 0;
  auto add = [&](double left, double right) {
    const StripProfileData f = frame(seq++, left, right);
    integ.add_speed(f.stamp_ns, 1.0, true);
    integ.add_profile(f);
  };
  for (int k = 0; k < 20; ++k) add(-40.0, 460.0);
  const std::int64_t real_head = frame(seq, -750.0, 750.0).stamp_ns;
  for (int k = 0; k < 40; ++k) add(-750.0, 750.0);
  CHECK(integ.head_restarts() == 1);
  flatness::FlatnessProfile p;
  REQUIRE(integ.pop_profile(p));
  CHECK(p.start_stamp_ns >= real_head);
  // Every fibre lies on the real strip: fibre 0 near its left edge.
  REQUIRE_FALSE(p.fibre_x_mm.empty());
  CHECK(p.fibre_x_mm.front() < -600.0F);
  // Once a profile is out, a width change is the tracker's business, not a new head.
  for (int k = 0; k < 5; ++k) add(-600.0, 600.0);
  CHECK(integ.head_restarts() == 1);
}

namespace {
// Feeds frames [from, to) of a 1 m/s strip (50 fps, 2 cm apart) present from `head` on, with
// speed; collects profiles and events.
void feed(StripIntegrator& integ, std::uint64_t from, std::uint64_t to, std::uint64_t head,
          std::vector<flatness::FlatnessProfile>& profiles, std::vector<StripEventData>& events) {
  for (std::uint64_t seq = from; seq < to; ++seq) {
    StripProfileData p = frame(seq, -750.0, 750.0);
    integ.add_speed(p.stamp_ns, 1.0, true);
    if (seq < head) p.strip_present = false;
    integ.add_profile(p);
    flatness::FlatnessProfile out;
    while (integ.pop_profile(out)) profiles.push_back(out);
    StripEventData e;
    while (integ.pop_event(e)) events.push_back(e);
  }
}
}  // namespace

TEST_CASE("a strip already under the laser at the first frame is joined under way and flagged so",
          "[pipeline]") {
  StripIntegratorParams params;
  params.integration.interval_m = 1.0;
  std::vector<flatness::FlatnessProfile> profiles;
  std::vector<StripEventData> events;
  SECTION("started in the middle of a strip: head missed, every profile flagged") {
    StripIntegrator integ(params);
    // A restarted integration numbers on after the strips it finds on disk.
    integ.continue_numbering(7);
    feed(integ, 500, 800, 0, profiles, events);
    integ.finish(frame(800, 0, 1).stamp_ns);
    StripEventData tail;
    while (integ.pop_event(tail)) events.push_back(tail);
    REQUIRE(events.size() == 2);
    CHECK(events[0].strip_id == "strip-8");
    CHECK(events[0].head_missed);
    CHECK(events[1].head_missed);
    CHECK(integ.strips_joined() == 1);
    REQUIRE(profiles.size() >= 4);
    for (const auto& p : profiles) {
      CHECK((p.quality.flags & flatness::quality_flags::kHeadMissed) != 0);
      CHECK(p.quality.usable);  // the flatness itself is measured; only the position is relative
    }
  }
  SECTION("the roll path first, then the head: a strip of its own, not flagged") {
    StripIntegrator integ(params);
    feed(integ, 0, 300, 20, profiles, events);
    REQUIRE(events.size() == 1);
    CHECK(events[0].strip_id == "strip-1");
    CHECK_FALSE(events[0].head_missed);
    CHECK(integ.strips_joined() == 0);
    REQUIRE(profiles.size() >= 4);
    for (const auto& p : profiles) CHECK((p.quality.flags & flatness::quality_flags::kHeadMissed) == 0);
  }
}

TEST_CASE("a restarted integration numbers on after the strips on disk and appends to a joined strip's file",
          "[pipeline]") {
  char tmpl[] = "/tmp/flatsight-strip-files-XXXXXX";
  REQUIRE(mkdtemp(tmpl) != nullptr);
  const std::string dir = tmpl;
  CHECK(highest_strip_number(dir, "strip") == 0);
  CHECK(highest_strip_number(dir + "/absent", "strip") == 0);
  for (const char* d : {"strip-2", "strip-12", "strip-x3", "strip-", "coil-40", "strip-9"}) {
    std::filesystem::create_directories(std::filesystem::path(dir) / d);
  }
  CHECK(highest_strip_number(dir, "strip") == 12);
  CHECK(highest_strip_number(dir, "coil") == 40);

  flatness::FlatnessProfile p;
  p.strip_id = "C1";
  p.iunits.assign(3, 1.0);
  p.steepness_pct.assign(3, 0.0);
  p.fibre_valid.assign(3, 1);
  p.quality.usable = true;
  std::string error;
  {
    StripFiles files(dir);
    REQUIRE(files.profile(p, &error));
  }
  const auto path = std::filesystem::path(dir) / "C1" / "profiles.csv";
  auto read = [&] {
    std::ifstream in(path);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  };
  const std::string before = read();
  REQUIRE(!before.empty());
  {
    // The same strip joined after a restart: its rows follow the earlier ones, without a header.
    StripFiles files(dir);
    p.quality.flags = flatness::quality_flags::kHeadMissed;
    REQUIRE(files.profile(p, &error));
  }
  const std::string after = read();
  CHECK(after.size() > before.size());
  CHECK(after.compare(0, before.size(), before) == 0);
  const std::string header = before.substr(0, before.find('\n') + 1);
  CHECK(after.find(header, 1) == std::string::npos);
  {
    // A strip that was not joined under way starts its file again.
    StripFiles files(dir);
    p.quality.flags = 0;
    REQUIRE(files.profile(p, &error));
  }
  CHECK(read() == before);
  std::filesystem::remove_all(dir);
}

TEST_CASE("frames and speed on a new clock end the strip under way and start a joined one, not rejected for ever",
          "[pipeline]") {
  // A frame source restarted on another machine (or a recording played again): frames numbered
  // from 0 again, stamps 100 s before the last.
  StripIntegratorParams params;
  params.integration.interval_m = 1.0;
  StripIntegrator integ(params);
  std::vector<flatness::FlatnessProfile> profiles;
  std::vector<StripEventData> events;
  feed(integ, 0, 200, 20, profiles, events);
  const std::size_t before = profiles.size();
  REQUIRE(before >= 2);
  constexpr std::int64_t kBack = 100'000'000'000LL;
  for (std::uint64_t seq = 0; seq < 300; ++seq) {
    StripProfileData p = frame(seq, -750.0, 750.0);
    p.stamp_ns -= kBack;
    integ.add_speed(p.stamp_ns, 1.0, true);
    integ.add_profile(p);
    flatness::FlatnessProfile out;
    while (integ.pop_profile(out)) profiles.push_back(out);
    StripEventData e;
    while (integ.pop_event(e)) events.push_back(e);
  }
  CHECK(integ.clock_resets() == 1);
  REQUIRE(events.size() == 3);  // strip-1 head, strip-1 tail at the jump, strip-2 head
  CHECK(events[1].kind == StripEventData::Kind::kTailOut);
  CHECK(events[2].strip_id == "strip-2");
  CHECK(events[2].head_missed);
  // strip-2 is measured: its frames and speed are taken, not rejected as going backwards.
  REQUIRE(profiles.size() >= before + 4);
  for (std::size_t i = before; i < profiles.size(); ++i) {
    if (profiles[i].strip_id != "strip-2") continue;
    CHECK(profiles[i].quality.usable);
    CHECK((profiles[i].quality.flags & flatness::quality_flags::kHeadMissed) != 0);
  }
  CHECK(integ.integrator().speed_clock_resets() == 1);
}
