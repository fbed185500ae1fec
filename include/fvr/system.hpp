#pragma once
/// \file system.hpp
/// What the host can give: the memory check fvr makes before every large allocation, so that a
/// volume that does not fit is one clear fvr::MemoryError instead of a crash, and byte counts
/// written for people. Front ends (the `fvr` command, the viewer, the Python module) make the
/// same check before their own large buffers.
///
///   fvr::require_host_memory(n * sizeof(float), "the 360 images");  // throws if it can't fit
///   std::vector<float> images(n);
#include <cstddef>
#include <string>

namespace fvr {

/// Bytes the host can still give this process: /proc/meminfo's MemAvailable, capped by the
/// cgroup's memory limit less its usage where a limit is set, and by FVR_MEMORY_LIMIT (a byte
/// count in the environment, for tests). SIZE_MAX where none of these is known.
std::size_t available_host_memory();

/// Throws fvr::MemoryError, one line ("WHAT needs 1.50 GiB of memory but only 1.20 GiB is
/// available"), if `bytes` exceed available_host_memory(); `what` names the buffer.
void require_host_memory(std::size_t bytes, const std::string& what);

/// A byte count in binary units: "512 B", "12.0 KiB", "1.5 MiB", "2.00 GiB".
std::string format_bytes(std::size_t bytes);

}  // namespace fvr
