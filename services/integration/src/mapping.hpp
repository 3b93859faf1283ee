#pragma once
// Where the IDL types of the integration service meet the library types.

#include <flatsight/idl/FlatnessProfile.h>
#include <flatsight/idl/StripEvent.h>
#include <flatsight/idl/StripProfile.h>

#include "flatsight/pipeline/strip_integrator.hpp"

namespace flatsight::integration {

void from_idl(const idl::StripProfile& in, pipeline::StripProfileData& out);
/// Copies a profile; values that are not finite are published as 0 with the fibre invalid.
void to_idl(const flatness::FlatnessProfile& in, idl::FlatnessProfile& out);
/// Copies an event; a map larger than the IDL bound is left out (map_rows = map_cols = 0).
void to_idl(const pipeline::StripEventData& in, idl::StripEvent& out);

}  // namespace flatsight::integration
