#pragma once
// The site set-up of the emulated installation that the extraction benches start the service
// with, as deploy/demo makes it with `flatsight simulate` and `flatsight chain`: the emulator's
// true calibration, the roll-path characterisation and the extraction's configuration.
#include <fstream>
#include <string>

#include "flatsight/geometry/calibration_file.hpp"
#include "flatsight/pipeline/emulated_run.hpp"
#include "flatsight/sim/emulator.hpp"
#include "flatsight/stripe/config.hpp"

namespace flatsight::bench {

/// Writes calibration.yaml, stripe.yaml and extraction.yaml (with `queue_depth`) into `dir`;
/// `made_by` goes into the calibration's source. False, with the reason, when the roll path
/// cannot be characterised.
inline bool write_extraction_site(const sim::StripEmulator& emu, const std::string& made_by, int queue_depth,
                                  const std::string& dir, std::string* error) {
  geometry::CalibrationData data;
  data.model = emu.camera();
  data.has_laser_plane = true;
  data.date_utc = geometry::utc_now_iso8601();
  data.source = made_by;
  geometry::write_calibration(dir + "/calibration.yaml", data);
  const auto fit = pipeline::characterise_roll_path(emu.scenario(), emu.seed(), {});
  if (!fit.ok) {
    *error = "roll-path characterisation: " + fit.message;
    return false;
  }
  std::ofstream(dir + "/stripe.yaml") << stripe::roll_path_to_yaml(fit.roll_path);
  std::ofstream(dir + "/extraction.yaml") << "calibration: " << dir << "/calibration.yaml\n"
                                          << "stripe_params: " << dir << "/stripe.yaml\n"
                                          << "queue_depth: " << queue_depth << "\n";
  return true;
}

}  // namespace flatsight::bench
