#pragma once
// What the recorder benches share: emulator frames rendered once, the load average and a
// process's CPU time from /proc.
#include <unistd.h>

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

namespace flatsight::bench {

inline std::string read_text(const std::string& path) {
  std::ifstream in(path);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// The 1, 5 and 15 minute load averages.
inline nlohmann::json load_average() {
  double a = 0, b = 0, c = 0;
  if (std::sscanf(read_text("/proc/loadavg").c_str(), "%lf %lf %lf", &a, &b, &c) != 3) return nullptr;
  return {a, b, c};
}

/// CPU seconds (user + system) of process `pid` so far; 0 when it cannot be read.
inline double cpu_seconds(int pid) {
  const std::string stat = read_text("/proc/" + std::to_string(pid) + "/stat");
  const auto close = stat.rfind(')');
  if (close == std::string::npos) return 0.0;
  std::vector<std::string> fields;
  std::string field;
  for (std::size_t i = close + 2; i < stat.size(); ++i) {
    if (stat[i] == ' ') {
      fields.push_back(field);
      field.clear();
    } else {
      field += stat[i];
    }
  }
  if (fields.size() < 13) return 0.0;
  return (std::stod(fields[11]) + std::stod(fields[12])) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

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

}  // namespace flatsight::bench
