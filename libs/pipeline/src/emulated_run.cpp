#include "flatsight/pipeline/emulated_run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "flatsight/sim/emulator.hpp"

namespace flatsight::pipeline {

namespace {

double interpolate(const std::vector<double>& xs, const std::vector<double>& ys, double x) {
  if (xs.empty()) return 0.0;
  if (x <= xs.front()) return ys.front();
  if (x >= xs.back()) return ys.back();
  const auto it = std::upper_bound(xs.begin(), xs.end(), x);
  const std::size_t i = static_cast<std::size_t>(it - xs.begin());
  const double t = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
  return ys[i - 1] + t * (ys[i] - ys[i - 1]);
}

double now_us() {
  return std::chrono::duration<double, std::micro>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

stripe::RollPathFit characterise_roll_path(const sim::Scenario& scenario, std::uint64_t seed,
                                           const stripe::ExtractionParams& params, int frames) {
  sim::Scenario empty = scenario;
  // The strip's head stays far away for the whole characterisation: only the roll path is seen.
  empty.strip.head_gap_m = 1e6;
  try {
    const sim::StripEmulator emulator(empty, seed);
    std::vector<cv::Mat> images;
    for (int i = 0; i < frames; ++i) images.push_back(emulator.render_at(0.1 * i).image);
    return stripe::fit_roll_path(images, params);
  } catch (const std::exception& e) {
    stripe::RollPathFit fit;
    fit.message = e.what();
    return fit;
  }
}

EmulatedRunResult run_emulated(const sim::Scenario& scenario, std::uint64_t seed,
                               const EmulatedRunParams& params,
                               const std::function<void(int, int)>& progress) {
  EmulatedRunResult result;
  try {
    const sim::StripEmulator emulator(scenario, seed);
    FrameProcessorParams processing = params.processing;
    if (!processing.extraction.roll_path && params.characterise_roll_path) {
      const auto fit = characterise_roll_path(scenario, seed, processing.extraction);
      if (!fit.ok) {
        result.message = "roll-path characterisation failed: " + fit.message;
        return result;
      }
      processing.extraction.roll_path = fit.roll_path;
    }
    result.roll_path = processing.extraction.roll_path;
    FrameProcessor processor(processing, params.lut != nullptr
                                             ? *params.lut
                                             : geometry::LaserPlaneLut::build(emulator.camera()));
    // The installation's laser plane, as the calibration file gives it to the integration.
    StripIntegratorParams integration = params.integration;
    integration.integration.laser_tan = emulator.camera().laser_plane().tan_angle();
    StripIntegrator integrator(integration);

    cv::Mat image;
    sim::FrameTruth truth;
    StripProfileData profile;
    std::int64_t last_speed_stamp = -1;
    double t = 0.0;
    bool seen_strip = false;
    double sum_ex = 0.0, sum_in = 0.0;
    const int limit = params.frames > 0 ? params.frames : params.max_frames;
    for (int f = 0; f < limit; ++f) {
      emulator.render_into(t, image, truth);
      const auto stamp = static_cast<std::int64_t>(std::llround(t * 1e9));
      const auto reading = emulator.velocimeter_at(t);
      if (reading.stamp_ns != last_speed_stamp) {
        integrator.add_speed(reading.stamp_ns, reading.speed_mps, reading.valid);
        last_speed_stamp = reading.stamp_ns;
      }
      const double t0 = now_us();
      processor.process(image, static_cast<std::uint64_t>(f), stamp, profile);
      const double t1 = now_us();
      integrator.add_profile(profile);
      const double t2 = now_us();
      sum_ex += t1 - t0;
      sum_in += t2 - t1;
      result.max_extraction_us = std::max(result.max_extraction_us, t1 - t0);
      ++result.frames;
      if (integrator.strips() > 0) seen_strip = true;
      flatness::FlatnessProfile p;
      while (integrator.pop_profile(p)) result.profiles.push_back(std::move(p));
      StripEventData e;
      while (integrator.pop_event(e)) result.events.push_back(std::move(e));
      if (progress && f % 50 == 0) progress(f, params.frames > 0 ? params.frames : -1);
      if (params.frames == 0 && seen_strip && !integrator.strip_active()) break;
      // Next frame: speed-following rate as the acquisition sets it.
      double rate = scenario.camera.frame_rate_hz;
      if (params.frames_per_m > 0) {
        rate = std::clamp(emulator.true_speed_mps(t) * params.frames_per_m, params.min_fps, params.max_fps);
      }
      t += 1.0 / rate;
    }
    integrator.finish(static_cast<std::int64_t>(std::llround(t * 1e9)));
    flatness::FlatnessProfile p;
    while (integrator.pop_profile(p)) result.profiles.push_back(std::move(p));
    StripEventData e;
    while (integrator.pop_event(e)) result.events.push_back(std::move(e));
    result.mean_extraction_us = result.frames > 0 ? sum_ex / result.frames : 0.0;
    result.mean_integration_us = result.frames > 0 ? sum_in / result.frames : 0.0;

    // Compare each profile with the truth of the same stretch of strip -- the material that
    // passed the laser line between the profile's start and end stamps, whose true position the
    // emulator knows (so an error of the measured speed shows in the profile, not as a shifted
    // comparison) -- fibre by fibre at the same position from the centre line, both relative to
    // their mean over the compared fibres.
    const double width = scenario.strip.width_mm;
    const double margin = params.integration.layout.edge_margin_mm;
    const int n = params.integration.layout.fibre_count;
    for (const auto& prof : result.profiles) {
      const double s0 = emulator.s_m(static_cast<double>(prof.start_stamp_ns) * 1e-9);
      const double s1 = emulator.s_m(static_cast<double>(prof.end_stamp_ns) * 1e-9);
      sim::IntervalTruth tr = emulator.interval_truth(s0, s1);
      result.truths.push_back(tr);
      if (!prof.quality.usable || prof.start_m < params.skip_head_m) continue;
      std::vector<double> xs, ms, ts;
      for (int j = 0; j < n && j < static_cast<int>(prof.iunits.size()); ++j) {
        if (prof.fibre_valid[static_cast<std::size_t>(j)] == 0) continue;
        const double x_rel = -width / 2 + margin + (j + 0.5) * (width - 2 * margin) / n;
        xs.push_back(x_rel);
        ms.push_back(prof.iunits[static_cast<std::size_t>(j)]);
        ts.push_back(interpolate(tr.fibre_x_mm, tr.iunits, x_rel));
      }
      if (xs.empty()) continue;
      double mm = 0.0, tm = 0.0;
      for (std::size_t k = 0; k < xs.size(); ++k) {
        mm += ms[k];
        tm += ts[k];
      }
      mm /= static_cast<double>(xs.size());
      tm /= static_cast<double>(xs.size());
      int k = 0;
      for (int j = 0; j < n && j < static_cast<int>(prof.iunits.size()); ++j) {
        if (prof.fibre_valid[static_cast<std::size_t>(j)] == 0) continue;
        FibreError fe;
        fe.interval = prof.interval;
        fe.fibre = j;
        fe.x_rel_mm = xs[static_cast<std::size_t>(k)];
        fe.measured_iu = ms[static_cast<std::size_t>(k)] - mm;
        fe.truth_iu = ts[static_cast<std::size_t>(k)] - tm;
        fe.error_iu = fe.measured_iu - fe.truth_iu;
        result.errors.push_back(fe);
        ++k;
      }
    }
    result.ok = true;
  } catch (const std::exception& e) {
    result.ok = false;
    result.message = e.what();
  }
  return result;
}

flatness::DefectClass scenario_defect_class(const sim::Scenario& scenario) {
  using flatness::DefectClass;
  using sim::DefectType;
  std::vector<DefectClass> kinds;
  for (const auto& d : scenario.defects) {
    DefectClass c = DefectClass::kFlat;
    switch (d.type) {
      case DefectType::kFlat: continue;
      case DefectType::kTilt: c = DefectClass::kTilt; break;
      case DefectType::kWavyEdge:
        c = d.side == sim::Side::kLeft    ? DefectClass::kWavyEdgeLeft
            : d.side == sim::Side::kRight ? DefectClass::kWavyEdgeRight
                                          : DefectClass::kWavyEdgesBoth;
        break;
      case DefectType::kCentreBuckle: c = DefectClass::kCentreBuckle; break;
      case DefectType::kQuarterBuckle: c = DefectClass::kQuarterBuckle; break;
      case DefectType::kHerringbone: c = DefectClass::kHerringboneMixed; break;
    }
    if (std::find(kinds.begin(), kinds.end(), c) == kinds.end()) kinds.push_back(c);
  }
  if (kinds.empty()) return DefectClass::kFlat;
  return kinds.size() == 1 ? kinds.front() : DefectClass::kHerringboneMixed;
}

}  // namespace flatsight::pipeline
