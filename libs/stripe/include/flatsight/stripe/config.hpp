// Reading the extraction parameters from a YAML configuration file.
#pragma once

#include <string>

#include "flatsight/stripe/params.hpp"

namespace flatsight::stripe {

/// Reads ExtractionParams from the YAML file `path`. The parameters are the keys of the mapping
/// `extraction:` if the file has one, else of the top-level mapping; each key is the field name
/// of ExtractionParams (for example `min_contrast: 0.05`), `roll_path: {a: .., b: .., c: ..}`,
/// `laser_focus_px: [x, y]`. Keys that are absent keep the values already in `params` (the
/// defaults); unknown keys are errors. On success the parameters are validated too. Returns
/// false with one line in `error`, naming the file, the key and what was expected. Never throws.
bool load_extraction_params(const std::string& path, ExtractionParams& params, std::string* error);

/// The same, from YAML text (`origin` names it in error messages).
bool parse_extraction_params(const std::string& yaml_text, const std::string& origin,
                             ExtractionParams& params, std::string* error);

/// The YAML lines `roll_path: {a: .., b: .., c: ..}` with full precision, to keep a roll-path
/// characterisation in the configuration.
std::string roll_path_to_yaml(const RollPath& roll_path);

}  // namespace flatsight::stripe
