#pragma once
// Memory checks made before large allocations, so that a volume that doesn't fit gets a clear
// error instead of a crash.
#include "fvr/system.hpp"

// The functions are public (fvr/system.hpp, for the front ends); the library keeps calling
// them by these names.
namespace fvr::detail {

using fvr::available_host_memory;
using fvr::format_bytes;
using fvr::require_host_memory;

}  // namespace fvr::detail
