#pragma once
// Memory checks made before large allocations, so that a volume that doesn't fit gets a clear
// error instead of a crash.
#include <cstddef>
#include <string>

namespace fvr::detail {

/// Bytes the host can still give us: MemAvailable, capped by a cgroup limit if one is set.
std::size_t available_host_memory();

/// Throws fvr::Error ("<what> needs X GiB but only Y GiB is available") if bytes exceed what
/// is available. FVR_MEMORY_LIMIT (bytes, in the environment) lowers the limit, for tests.
void require_host_memory(std::size_t bytes, const std::string& what);

/// "1.50 GiB", "12.0 MiB", ...
std::string format_bytes(std::size_t bytes);

}  // namespace fvr::detail
