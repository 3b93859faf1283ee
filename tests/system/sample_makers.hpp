#pragma once
// Deterministic samples of every topic type: sample i of a type is always the same, and carries
// i in a field that index_of() reads back, so a receiver can rebuild what was sent and compare.

#include <flatsight/idl/FlatnessProfilePubSubTypes.h>
#include <flatsight/idl/FramePubSubTypes.h>
#include <flatsight/idl/HealthPubSubTypes.h>
#include <flatsight/idl/RecorderPubSubTypes.h>
#include <flatsight/idl/SpeedSamplePubSubTypes.h>
#include <flatsight/idl/StripDataPubSubTypes.h>
#include <flatsight/idl/StripEventPubSubTypes.h>
#include <flatsight/idl/StripProfilePubSubTypes.h>

#include "flatsight/dds/endpoints.hpp"

namespace flatsight::testing {

inline void make_sample(idl::Frame& f, int i) {
  f.seq(static_cast<std::uint64_t>(i));
  f.stamp_ns(1'000'000'000LL + i * 25'000'000LL);
  f.width(1280);
  f.height(1024);
  f.step(1280 * 2);
  f.bits_per_pixel(12);
  f.pixel_format(idl::PixelFormat::MONO16);
  f.encoding(idl::FrameEncoding::RAW);
  f.exposure_us(200.0 + i);
  f.rate_hz(40.0);
  f.source("test-peer");
  std::vector<std::uint8_t> pixels(1280 * 1024 * 2);
  std::uint32_t x = 12345u + static_cast<std::uint32_t>(i);
  for (auto& p : pixels) {  // xorshift: every byte matters, none is zero by construction
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    p = static_cast<std::uint8_t>(x);
  }
  f.pixels(std::move(pixels));
}
inline int index_of(const idl::Frame& f) { return static_cast<int>(f.seq()); }

inline void make_sample(idl::SpeedSample& s, int i) {
  s.seq(static_cast<std::uint64_t>(i));
  s.stamp_ns(5'000'000LL * i);
  s.speed_mps(1.5 + 0.25 * i);
  s.valid(i % 2 == 0);
  s.source("modbus:127.0.0.1:1502/40001");
}
inline int index_of(const idl::SpeedSample& s) { return static_cast<int>(s.seq()); }

inline void make_sample(idl::StripProfile& p, int i) {
  p.frame_seq(static_cast<std::uint64_t>(i));
  p.stamp_ns(7 + i);
  for (int c = 0; c < 2048; ++c) {
    p.x_mm().push_back(-1000.0f + c * 0.97f);
    p.z_mm().push_back(0.01f * static_cast<float>((c * 7 + i) % 300));
    p.valid().push_back(static_cast<std::uint8_t>((c + i) % 3));
  }
  p.strip_present(true);
  p.left_edge_mm(-800.5f);
  p.right_edge_mm(799.25f);
  p.quality(0.987f);
  p.columns_found(1900);
  p.gaps_filled(12);
  p.splines_removed(3);
  p.residual_px(0.031f);
  p.processing_us(180.5f);
}
inline int index_of(const idl::StripProfile& p) { return static_cast<int>(p.frame_seq()); }

inline void make_sample(idl::FlatnessProfile& p, int i) {
  p.strip_id("COIL-" + std::to_string(1000 + i));
  p.interval(static_cast<std::uint32_t>(i));
  p.start_m(i * 1.0);
  p.end_m(i * 1.0 + 2.0);
  p.start_stamp_ns(100LL * i);
  p.end_stamp_ns(100LL * i + 50);
  p.frames(40);
  for (int f = 0; f < 200; ++f) {
    p.fibre_x_mm().push_back(-750.0f + 7.5f * f);
    p.iunits().push_back(0.5f * static_cast<float>((f + i) % 40));
    p.steepness_pct().push_back(0.01f * f);
    p.fibre_valid().push_back(f % 17 == 0 ? 0 : 1);
  }
  for (int z = 0; z < 20; ++z) p.zone_iunits().push_back(z * 1.5f);
  for (int k = 0; k < 5; ++k) p.shape_coefficients().push_back(k - 2.0f);
  p.defect(idl::DefectClass::QUARTER_BUCKLE);
  p.max_iunits(19.5f);
  p.quality_flags(idl::QUALITY_FRAME_GAP | idl::QUALITY_FIBRES_INTERPOLATED);
  p.quality(0.94f);
  p.coverage(0.98f);
  p.points_interpolated(static_cast<std::uint32_t>(3 + i));
  p.points_despiked(static_cast<std::uint32_t>(i % 5));
  p.fibres_invalid(12);
  p.rigid_motion_mm(0.35f);
  p.rigid_reference_fibres(40);
  p.defect_score(0.7f);
}
inline int index_of(const idl::FlatnessProfile& p) { return static_cast<int>(p.interval()); }

inline void make_sample(idl::StripEvent& e, int i) {
  e.kind(i % 2 == 0 ? idl::StripEventKind::HEAD_IN : idl::StripEventKind::TAIL_OUT);
  e.strip_id("COIL-" + std::to_string(i));
  e.stamp_ns(i);
  e.length_m(1600.0 - i);
  e.width_mm(1500.0);
  e.intervals(static_cast<std::uint32_t>(800 + i));
  e.mean_abs_iunits(3.5f);
  e.max_iunits(22.0f);
  e.map_rows(100);
  e.map_cols(200);
  for (int c = 0; c < 100 * 200; ++c) e.map_iunits().push_back(static_cast<float>((c + i) % 50));
}
inline int index_of(const idl::StripEvent& e) { return static_cast<int>(e.stamp_ns()); }

inline void make_sample(idl::RecorderCommand& c, int i) {
  c.command_id(static_cast<std::uint64_t>(i));
  c.action(i % 2 == 0 ? idl::RecorderAction::START_RECORDING : idl::RecorderAction::STOP_RECORDING);
  c.file("/var/lib/flatsight/rec-" + std::to_string(i) + ".fsrec");
  c.playback_rate(1.0 + i);
  c.origin("plc 10.0.0.20:" + std::to_string(49152 + i));
}
inline int index_of(const idl::RecorderCommand& c) { return static_cast<int>(c.command_id()); }

inline void make_sample(idl::RecorderStatus& s, int i) {
  s.command_id(static_cast<std::uint64_t>(i));
  s.stamp_ns(99 + i);
  s.state(idl::RecorderState::RECORDING);
  s.file("rec.fsrec");
  s.frames(1000ull + static_cast<unsigned>(i));
  s.bytes(1ull << 33);
  s.dropped(0);
  s.message("ok");
}
inline int index_of(const idl::RecorderStatus& s) { return static_cast<int>(s.command_id()); }

inline void make_sample(idl::StripData& d, int i) {
  d.seq(static_cast<std::uint64_t>(i));
  d.stamp_ns(1000 + i);
  d.strip_id("COIL-" + std::to_string(4711 + i));
  d.width_mm(1250.5);
  d.thickness_mm(0.85);
  d.origin("plc 10.0.0.20:49152");
}
inline int index_of(const idl::StripData& d) { return static_cast<int>(d.seq()); }

inline void make_sample(idl::Health& h, int i) {
  h.service("test");
  h.host("localhost");
  h.pid(static_cast<std::uint32_t>(i));
  h.stamp_ns(i);
  h.state(idl::HealthState::WARNING);
  h.message("speed source silent for 2.0 s");
  for (int k = 0; k < 5; ++k) {
    h.counter_names().push_back("counter_" + std::to_string(k));
    h.counter_values().push_back(static_cast<std::uint64_t>(k * 1000 + i));
  }
  h.processing_p50_us(120.0);
  h.processing_p99_us(240.0);
  h.latency_p50_us(300.0);
  h.latency_p99_us(900.0);
}
inline int index_of(const idl::Health& h) { return static_cast<int>(h.pid()); }

}  // namespace flatsight::testing
