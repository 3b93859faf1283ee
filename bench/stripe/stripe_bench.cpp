// Stripe extraction: accuracy against the emulator's truth and time per frame, for the method and
// the baselines side by side, per adverse condition; memcpy of the same frame in the same run.
//
// Each benchmark "extract/<scenario>/<method>" runs over the scenario's frame set and reports
// counters: rms_px (inliers, |error| <= 3 px), over_1px_pct, false_points (reported where there is
// no stripe or > 3 px off), missing_pct (visible columns not reported), frames; the method also
// reports cpu_us (thread CPU time per frame), memcpy_us (CPU time of one memcpy of a frame of the
// same set, in the same rotation, measured in the same benchmark) and x_memcpy (their ratio). FLATSIGHT_BENCH_FRAMES sets the frames per scenario
// (default 24). JSON: --benchmark_format=json or --benchmark_out=FILE.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "flatsight/sim/emulator.hpp"
#include "flatsight/sim/scenario.hpp"
#include "flatsight/stripe/baselines.hpp"
#include "flatsight/stripe/evaluation.hpp"
#include "flatsight/stripe/extractor.hpp"

namespace fs = flatsight;
using namespace flatsight::stripe;

namespace {

struct Corpus {
  std::string name;
  std::vector<cv::Mat> frames;
  std::vector<std::vector<double>> truth;
  std::vector<std::vector<bool>> visible;
  ExtractionParams params;  // with the roll path characterised on an empty-roll-path frame
  int white = 255;
};

int frames_per_scenario() {
  const char* e = std::getenv("FLATSIGHT_BENCH_FRAMES");
  return e ? std::max(1, std::atoi(e)) : 24;
}

// The roll path, characterised off line as the paper does: a frame of the same installation with
// no strip and no adverse condition.
std::optional<RollPath> characterise(const fs::sim::Scenario& sc, const ExtractionParams& p) {
  fs::sim::Scenario empty = sc;
  empty.adverse = fs::sim::AdverseSettings{};
  empty.strip.head_gap_m = 1000.0;
  fs::sim::StripEmulator em(empty, 1);
  const RollPathFit fit = fit_roll_path({em.render_at(0.0).image}, p);
  if (!fit.ok) return std::nullopt;
  return fit.roll_path;
}

Corpus load(const std::string& name) {
  Corpus c;
  c.name = name;
  const std::string path = std::string(FLATSIGHT_SCENARIO_DIR) + "/" + name + ".yaml";
  const fs::sim::ScenarioLoad ld = fs::sim::load_scenario_file(path);
  if (!ld.ok()) {
    std::fprintf(stderr, "bench_stripe: %s: %s\n", path.c_str(), ld.errors.front().c_str());
    std::exit(2);
  }
  fs::sim::StripEmulator em(ld.scenario, ld.scenario.seed);
  c.white = em.max_value();
  c.params.white_level = c.white;
  c.params.roll_path = characterise(ld.scenario, c.params);
  const int n = frames_per_scenario();
  double t = 0.05;
  for (int k = 0; k < n && t < 600.0; t += 0.41) {
    if (!em.strip_present_at(t)) continue;
    fs::sim::EmulatedFrame f = em.render_at(t);
    std::vector<double> rows = f.truth.row;
    std::vector<bool> vis(rows.size());
    for (std::size_t col = 0; col < rows.size(); ++col) vis[col] = f.truth.visible(static_cast<int>(col));
    c.frames.push_back(f.image);
    c.truth.push_back(std::move(rows));
    c.visible.push_back(std::move(vis));
    ++k;
  }
  std::fprintf(stderr, "bench_stripe: %s: %zu frames, roll path %s\n", name.c_str(), c.frames.size(),
               c.params.roll_path ? "characterised" : "NOT characterised");
  return c;
}

std::map<std::string, std::shared_ptr<Corpus>>& corpora() {
  static std::map<std::string, std::shared_ptr<Corpus>> m;
  return m;
}

const Corpus& corpus(const std::string& name) {
  auto& m = corpora();
  auto it = m.find(name);
  if (it == m.end()) it = m.emplace(name, std::make_shared<Corpus>(load(name))).first;
  return *it->second;
}

enum class Method { kMethod, kWholeImage, kMaxParabolic, kMaxGaussian, kCentreOfMass, kSteger };

const char* method_name(Method m) {
  switch (m) {
    case Method::kMethod: return "method";
    case Method::kWholeImage: return "method_whole_image";
    case Method::kMaxParabolic: return "max_parabolic";
    case Method::kMaxGaussian: return "max_gaussian";
    case Method::kCentreOfMass: return "centre_of_mass";
    case Method::kSteger: return "steger";
  }
  return "?";
}

void report_accuracy(benchmark::State& state, const AccuracyStats& a, std::size_t frames) {
  state.counters["rms_px"] = a.rms_px();
  state.counters["over_1px_pct"] = a.over_1px_percent();
  state.counters["false_points"] = static_cast<double>(a.false_points);
  state.counters["missing_pct"] = a.missing_percent();
  state.counters["max_inlier_px"] = a.max_abs_inlier;
  state.counters["frames"] = static_cast<double>(frames);
}

// CPU time of this thread (us): the machines are shared, so ratios use CPU time on both sides.
double thread_cpu_us() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e6 + static_cast<double>(t.tv_nsec) * 1e-3;
}

// Mean CPU time of one memcpy of a frame (us), over 250 copies taking the corpus frames in the
// same rotation as the extraction loop, so that both see the same cache conditions.
double memcpy_us(const std::vector<cv::Mat>& frames) {
  const std::size_t bytes = frames[0].total() * frames[0].elemSize();
  std::vector<unsigned char> dst(bytes);
  std::memcpy(dst.data(), frames[0].data, bytes);  // fault the pages in first
  const double t0 = thread_cpu_us();
  for (int i = 0; i < 250; ++i) {
    std::memcpy(dst.data(), frames[static_cast<std::size_t>(i) % frames.size()].data, bytes);
    benchmark::DoNotOptimize(dst.data());
    benchmark::ClobberMemory();
  }
  return (thread_cpu_us() - t0) / 250;
}

void bench_extract(benchmark::State& state, const std::string& scenario, Method m) {
  const Corpus& c = corpus(scenario);
  if (c.frames.empty()) {
    state.SkipWithError("no frames");
    return;
  }
  ExtractionParams p = c.params;
  if (m == Method::kWholeImage) p.roll_path.reset();
  StripeExtractor ex(p);
  ExtractionResult r;
  BaselineParams bp;
  bp.white_level = c.white;
  std::vector<float> rows;
  auto run = [&](std::size_t i) {
    if (m == Method::kMethod || m == Method::kWholeImage) {
      ex.extract(c.frames[i], r);
    } else {
      const Baseline b = m == Method::kMaxParabolic ? Baseline::kMaxParabolic
                         : m == Method::kMaxGaussian ? Baseline::kMaxGaussian
                         : m == Method::kCentreOfMass ? Baseline::kCentreOfMass
                                                      : Baseline::kSteger;
      extract_baseline(b, c.frames[i], bp, rows);
    }
  };
  // Accuracy over the whole set (outside the timing).
  AccuracyStats acc;
  for (std::size_t i = 0; i < c.frames.size(); ++i) {
    run(i);
    acc.add((m == Method::kMethod || m == Method::kWholeImage) ? rows_of(r) : rows, c.truth[i], c.visible[i]);
  }
  const double copy_us = memcpy_us(c.frames);
  std::size_t i = 0;
  double total_us = 0.0;
  long long n = 0;
  for (auto _ : state) {
    const double t0 = thread_cpu_us();
    run(i);
    total_us += thread_cpu_us() - t0;
    ++n;
    benchmark::DoNotOptimize(r.points.data());
    benchmark::DoNotOptimize(rows.data());
    i = (i + 1) % c.frames.size();
  }
  report_accuracy(state, acc, c.frames.size());
  state.counters["cpu_us"] = n > 0 ? total_us / n : 0.0;
  state.counters["memcpy_us"] = copy_us;
  state.counters["x_memcpy"] = n > 0 ? (total_us / n) / copy_us : 0.0;
  state.SetItemsProcessed(state.iterations());
}

void bench_memcpy(benchmark::State& state) {
  const Corpus& c = corpus("clean");
  const cv::Mat& f = c.frames.at(0);
  const std::size_t bytes = f.total() * f.elemSize();
  std::vector<unsigned char> dst(bytes);
  for (auto _ : state) {
    std::memcpy(dst.data(), f.data, bytes);
    benchmark::DoNotOptimize(dst.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<long long>(state.iterations()) * static_cast<long long>(bytes));
}

const char* const kScenarios[] = {"clean",         "adverse_ambient",  "adverse_noise",
                                  "adverse_saturation", "adverse_specular", "adverse_spots",
                                  "adverse_haze",  "adverse_laser_degradation",
                                  "adverse_motion_blur", "adverse_all"};

}  // namespace

int main(int argc, char** argv) {
  benchmark::RegisterBenchmark("memcpy/frame", bench_memcpy)->Unit(benchmark::kMicrosecond);
  for (const char* s : kScenarios) {
    for (Method m : {Method::kMethod, Method::kWholeImage, Method::kMaxParabolic, Method::kMaxGaussian,
                     Method::kCentreOfMass, Method::kSteger}) {
      const std::string name = std::string("extract/") + s + "/" + method_name(m);
      auto* b = benchmark::RegisterBenchmark(name.c_str(), [s, m](benchmark::State& st) { bench_extract(st, s, m); });
      b->Unit(benchmark::kMicrosecond);
      if (m == Method::kSteger) b->Iterations(10);
    }
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
