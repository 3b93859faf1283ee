#pragma once
/// Where the IDL types and the bridge's own types meet (the one mapping file of the service).

#include <flatsight/idl/FlatnessProfile.h>

#include "register_map.hpp"

namespace flatsight::bridge {

/// The values of `in` that the profile block carries. `usable` is false when the profile is
/// flagged interval-invalid; `duration_s` is the interval's duration (0 if unknown).
ProfileValues from_idl(const idl::FlatnessProfile& in, bool* usable, double* duration_s);

}  // namespace flatsight::bridge
