#pragma once
// fvr's own VTK XML image data reader (vti_reader.cpp). Private to src/io.
#include <functional>
#include <string>
#include <string_view>

#include "fvr/io.hpp"
#include "fvr/volume.hpp"

namespace fvr::detail {

/// Reads a .vti file held in memory; `name` starts every message (the path, for read_vti).
/// Throws fvr::FormatError on malformed or out-of-bounds content and fvr::MemoryError when the
/// volume does not fit; never reads outside `bytes`. `on_header`, when set, is called with the
/// validated header before the voxels are allocated (it may throw to stop the read). The fuzz
/// target fuzz_vti calls this.
Volume read_vti_buffer(std::string_view bytes, const std::string& name, VolumeFileInfo* info,
                       const std::function<void(const VolumeHeader&)>& on_header = {});

}  // namespace fvr::detail
