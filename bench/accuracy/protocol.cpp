// The reference paper's quantitative protocol on the full chain (emulator images -> extraction ->
// calibration -> integration, through the library code the services run), against the
// emulator's numerical truth. Reports, per range of defect magnitude, the mean error and the 90 %
// dispersion of the per-fibre error, as the paper's Table 2, as JSON on stdout.
//
//   bench_accuracy [--runs N] [--threads T] [--strip-m L] SCENARIO.yaml...
//
// Each scenario is one experiment; each run renders a new strip of L metres (default 5: two 2 m
// intervals) whose head is 0.1 m before the laser line, with a different noise seed. The range of an experiment is read from its file name
// (range_<lo>_<hi>_expNN.yaml). Measured and true profiles are both taken relative to their mean
// over the compared fibres (the default reference fibre), so the signed mean error is zero by
// construction; the mean absolute error is reported beside it.
//
// Scenarios named defect_*.yaml (deploy/scenarios/) also count how many usable profiles get the
// defect class the scenario put on the strip ("defect_classes" in the JSON): no defect -> flat,
// one kind -> its class, several kinds -> herringbone/mixed.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "flatsight/common/latency_stats.hpp"

#include "flatsight/pipeline/emulated_run.hpp"
#include "flatsight/sim/emulator.hpp"

namespace fs = flatsight;

namespace {

struct RangeStats {
  std::vector<double> errors;
  int profiles = 0;
  int experiments = 0;
  int runs = 0;
};

// 90 % dispersion: the 90th percentile of |error|.
double p90_abs(std::vector<double> v) {
  for (auto& x : v) x = std::abs(x);
  return flatsight::common::percentile(std::move(v), 90.0);
}

// The class a scenario's defects should be given; kUnknown if the file is not a defect scenario.
fs::flatness::DefectClass expected_class(const std::string& path, const fs::sim::Scenario& s) {
  if (std::filesystem::path(path).filename().string().rfind("defect_", 0) != 0)
    return fs::flatness::DefectClass::kUnknown;
  return fs::pipeline::scenario_defect_class(s);
}

struct ClassStats {
  std::string expected;
  int profiles = 0;
  int right = 0;
  std::map<std::string, int> given;
};

std::string range_of(const std::string& path) {
  const std::string name = std::filesystem::path(path).filename().string();
  const auto a = name.find("range_");
  const auto b = name.find("_exp");
  if (a == std::string::npos || b == std::string::npos || b <= a + 6) return "other";
  std::string r = name.substr(a + 6, b - a - 6);
  std::replace(r.begin(), r.end(), '_', '-');
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 30, threads = 2;
  double strip_m = 5.0;
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) runs = std::atoi(argv[++i]);
    else if (a == "--threads" && i + 1 < argc) threads = std::atoi(argv[++i]);
    else if (a == "--strip-m" && i + 1 < argc) strip_m = std::atof(argv[++i]);
    else if (a == "--help" || a == "-h") {
      std::printf("usage: bench_accuracy [--runs N] [--threads T] [--strip-m L] SCENARIO.yaml...\n");
      return 0;
    } else files.push_back(a);
  }
  if (files.empty() || runs < 1 || threads < 1 || strip_m < 2.5) {
    std::fprintf(stderr, "bench_accuracy: give scenario files (and --runs >= 1, --strip-m >= 2.5)\n");
    return 2;
  }
  std::sort(files.begin(), files.end());

  std::vector<fs::sim::Scenario> scenarios;
  for (const auto& f : files) {
    const auto load = fs::sim::load_scenario_file(f);
    if (!load.ok()) {
      std::fprintf(stderr, "bench_accuracy: %s\n", load.errors.front().c_str());
      return 2;
    }
    scenarios.push_back(load.scenario);
  }
  // One look-up table for the installation (the protocol's scenarios share it).
  const fs::sim::StripEmulator first(scenarios.front(), 1);
  const auto lut = fs::geometry::LaserPlaneLut::build(first.camera());

  std::map<std::string, RangeStats> ranges;
  std::map<std::string, ClassStats> classes;  // by scenario file name
  std::mutex mutex;
  std::atomic<int> next{0}, done{0};
  const int jobs = static_cast<int>(scenarios.size()) * runs;
  double extraction_us_sum = 0.0, integration_us_sum = 0.0, extraction_us_max = 0.0;
  long frames_total = 0;
  auto worker = [&] {
    while (true) {
      const int job = next.fetch_add(1);
      if (job >= jobs) return;
      const int e = job / runs, r = job % runs;
      fs::sim::Scenario s = scenarios[static_cast<std::size_t>(e)];
      s.strip.length_m = strip_m;
      s.strip.head_gap_m = 0.1;  // the head 0.1 m before the laser line, as in the protocol files
      fs::pipeline::EmulatedRunParams params;
      params.lut = &lut;
      const auto result = fs::pipeline::run_emulated(s, s.seed * 1000 + static_cast<std::uint64_t>(r), params);
      std::lock_guard lock(mutex);
      auto& st = ranges[range_of(files[static_cast<std::size_t>(e)])];
      if (r == 0) ++st.experiments;
      ++st.runs;
      if (!result.ok) {
        std::fprintf(stderr, "bench_accuracy: %s run %d: %s\n", files[static_cast<std::size_t>(e)].c_str(), r,
                     result.message.c_str());
        continue;
      }
      for (const auto& fe : result.errors) st.errors.push_back(fe.error_iu);
      const auto expected = expected_class(files[static_cast<std::size_t>(e)], scenarios[static_cast<std::size_t>(e)]);
      for (const auto& p : result.profiles) {
        if (!p.quality.usable) continue;
        ++st.profiles;
        if (expected == fs::flatness::DefectClass::kUnknown) continue;
        auto& cs = classes[std::filesystem::path(files[static_cast<std::size_t>(e)]).filename().string()];
        cs.expected = fs::flatness::to_string(expected);
        ++cs.profiles;
        cs.right += p.defect == expected ? 1 : 0;
        ++cs.given[fs::flatness::to_string(p.defect)];
      }
      extraction_us_sum += result.mean_extraction_us * result.frames;
      integration_us_sum += result.mean_integration_us * result.frames;
      extraction_us_max = std::max(extraction_us_max, result.max_extraction_us);
      frames_total += result.frames;
      const int d = ++done;
      if (d % 20 == 0 || d == jobs) std::fprintf(stderr, "bench_accuracy: %d of %d runs\n", d, jobs);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();

  // The paper's Table 2: mean error and 90 % dispersion (I-units) per range.
  const std::map<std::string, std::pair<double, double>> paper = {
      {"0-10", {0.076, 0.7}}, {"10-50", {0.098, 0.9}}, {"50-100", {0.132, 2.5}}, {"100-500", {1.753, 7.3}}};
  nlohmann::json out;
  out["runs_per_experiment"] = runs;
  out["strip_m"] = strip_m;
  out["frames"] = frames_total;
  out["mean_extraction_us"] = frames_total > 0 ? extraction_us_sum / static_cast<double>(frames_total) : 0.0;
  out["max_extraction_us"] = extraction_us_max;
  out["mean_integration_us_per_frame"] = frames_total > 0 ? integration_us_sum / static_cast<double>(frames_total) : 0.0;
  for (const auto& [name, st] : ranges) {
    double sum = 0.0, sum_abs = 0.0, max_abs = 0.0;
    for (double v : st.errors) {
      sum += v;
      sum_abs += std::abs(v);
      max_abs = std::max(max_abs, std::abs(v));
    }
    nlohmann::json r = {{"experiments", st.experiments},
                        {"runs", st.runs},
                        {"profiles", st.profiles},
                        {"fibres_compared", st.errors.size()},
                        {"mean_error_iu", st.errors.empty() ? 0.0 : sum / static_cast<double>(st.errors.size())},
                        {"mean_abs_error_iu", st.errors.empty() ? 0.0 : sum_abs / static_cast<double>(st.errors.size())},
                        {"dispersion90_iu", p90_abs(st.errors)},
                        {"max_abs_error_iu", max_abs}};
    if (paper.count(name) > 0) {
      r["paper_mean_error_iu"] = paper.at(name).first;
      r["paper_dispersion90_iu"] = paper.at(name).second;
    }
    out["ranges"][name] = r;
  }
  int class_profiles = 0, class_right = 0;
  for (const auto& [name, cs] : classes) {
    out["defect_classes"]["scenarios"][name] = {{"expected", cs.expected},
                                                {"profiles", cs.profiles},
                                                {"right", cs.right},
                                                {"fraction_right", cs.profiles > 0 ? static_cast<double>(cs.right) / cs.profiles : 0.0},
                                                {"given", cs.given}};
    class_profiles += cs.profiles;
    class_right += cs.right;
  }
  if (class_profiles > 0) {
    out["defect_classes"]["profiles"] = class_profiles;
    out["defect_classes"]["right"] = class_right;
    out["defect_classes"]["fraction_right"] = static_cast<double>(class_right) / class_profiles;
  }
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}
