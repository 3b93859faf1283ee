// libFuzzer target: the configuration loaders on arbitrary file contents. The YAML loader every
// service reads its file through (libs/common Config, with typed reads of every kind), and the
// recorder's and the PLC bridge's own loaders (their keys, ranges, paths and register map checks).
// Promises checked: nothing crashes, throws out of a loader, or leaks (ASan/UBSan); a refused file
// has at least one error line, each naming the file; an accepted one has none.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "config.hpp"  // services/hmi-bridge/src
#include "flatsight/common/config.hpp"
#include "flatsight/recorder/config.hpp"

namespace {

const std::string& scratch_file() {
  static const std::string path = [] {
    char name[] = "/tmp/flatsight-config-fuzz-XXXXXX";
    const int fd = mkstemp(name);
    if (fd >= 0) close(fd);
    return std::string(name);
  }();
  return path;
}

void check_errors(bool ok, const std::vector<std::string>& errors, const std::string& path) {
  if (ok && !errors.empty()) std::abort();
  if (!ok && errors.empty()) std::abort();
  for (const auto& e : errors) {
    if (e.find(path) == std::string::npos) std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  // The generic loader (which promises never to throw), with every kind of typed read on every
  // key present and one level of sections.
  try {
    const auto config = flatsight::common::Config::load_string(text, "fuzz.yaml");
    for (const std::string& key : config.keys()) {
      (void)config.number(key, 1.0, -1e9, 1e9);
      (void)config.integer(key, 1, -1000000, 1000000);
      (void)config.boolean(key, false);
      (void)config.string(key, "");
      (void)config.choice(key, "a", {"a", "b"});
      (void)config.numbers(key, {}, -1e9, 1e9);
      (void)config.strings(key, {});
      const auto section = config.section(key);
      for (const std::string& inner : section.keys()) (void)section.string(inner, "");
    }
    config.reject_unknown_keys();
    for (const auto& e : config.errors()) {
      if (e.find("fuzz.yaml") == std::string::npos) std::abort();
    }
  } catch (...) {
    std::abort();
  }
  const std::string& path = scratch_file();
  if (FILE* f = std::fopen(path.c_str(), "wb")) {
    std::fwrite(data, 1, size, f);
    std::fclose(f);
  } else {
    return 0;
  }
  try {
    flatsight::recorder::RecorderConfig recorder;
    std::vector<std::string> errors;
    const bool ok = flatsight::recorder::load_config(path, {"flatsight/frames", "flatsight/speed"}, recorder, &errors);
    check_errors(ok, errors, path);
    flatsight::bridge::BridgeConfig bridge;
    errors.clear();
    check_errors(flatsight::bridge::load_config(path, bridge, &errors), errors, path);
  } catch (...) {
    std::abort();
  }
  return 0;
}
