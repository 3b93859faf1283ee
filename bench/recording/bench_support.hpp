#pragma once
// What the recorder benches share: emulator frames rendered once (and, from ../common, what
// /proc tells of the machine and of the recorder).
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <flatsight/idl/FramePubSubTypes.h>

#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/scenario.hpp"
#include "../common/proc_stats.hpp"

namespace flatsight::bench {

/// `count` distinct RAW frames of `scenario` with the strip in view (MONO8, as the camera gives
/// them); exits with status 2 naming the file when the scenario cannot be loaded.
inline std::vector<idl::Frame> render_frames(const std::string& scenario, int count, const char* who) {
  const auto load = sim::load_scenario_file(scenario);
  if (!load.ok()) {
    std::fprintf(stderr, "%s: %s: %s\n", who, scenario.c_str(), load.errors.front().c_str());
    std::exit(2);
  }
  const sim::StripEmulator emulator(load.scenario, load.scenario.seed);
  std::vector<idl::Frame> frames;
  for (double t = 0.05; static_cast<int>(frames.size()) < count && t < 600.0; t += 0.37) {
    if (!emulator.strip_present_at(t)) continue;
    const auto e = emulator.render_at(t);
    idl::Frame f;
    f.width(static_cast<std::uint32_t>(e.image.cols));
    f.height(static_cast<std::uint32_t>(e.image.rows));
    f.step(static_cast<std::uint32_t>(e.image.cols * e.image.elemSize()));
    f.bits_per_pixel(8);
    f.pixel_format(idl::PixelFormat::MONO8);
    f.encoding(idl::FrameEncoding::RAW);
    f.exposure_us(100.0);
    f.source("emulator:bench");
    f.pixels(std::vector<std::uint8_t>(e.image.data, e.image.data + e.image.total() * e.image.elemSize()));
    frames.push_back(std::move(f));
  }
  if (frames.empty()) {
    std::fprintf(stderr, "%s: %s: no frame with the strip in view in its first 600 s\n", who, scenario.c_str());
    std::exit(2);
  }
  return frames;
}

/// CPU seconds (this thread's clock, so that a preemption does not count) of one memcpy of `bytes`
/// bytes: the median of 64, into a buffer touched before. The reference of the ratios "x memcpy".
inline double memcpy_seconds(std::size_t bytes) {
  std::vector<std::uint8_t> from(bytes, 1), to(bytes, 0);
  std::vector<double> times;
  for (int i = 0; i < 64; ++i) {
    timespec a{}, b{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    std::memcpy(to.data(), from.data(), bytes);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
    from[static_cast<std::size_t>(i) % bytes] = to[bytes - 1];  // keeps the copies from being elided
    times.push_back(static_cast<double>(b.tv_sec - a.tv_sec) + 1e-9 * static_cast<double>(b.tv_nsec - a.tv_nsec));
  }
  std::nth_element(times.begin(), times.begin() + 32, times.end());
  return times[32];
}

}  // namespace flatsight::bench
