#pragma once
// Reading a volume in a child process. ITK's readers (and the libraries under them: NrrdIO,
// MetaIO, niftilib, GDCM, libtiff) can crash, hang or write to the terminal on malformed files
// that no header check foresees; run in a forked child, each of those becomes one error line in
// the caller, with the child's terminal output captured and the time bounded. Private to src/io.
#include <functional>
#include <mutex>
#include <string>

#include "fvr/io.hpp"
#include "fvr/volume.hpp"

namespace fvr::detail {

/// Called by a reader once the header is known and validated, before any voxel is read.
using HeaderHook = std::function<void(const VolumeHeader&)>;

/// A reader of one file: reads `path`, calls `hook` between header and voxels, fills `info`.
using ReadJob = std::function<Volume(const HeaderHook& hook, VolumeFileInfo* info)>;

/// Runs `job` in a forked child with the time budget of `options` and returns its volume; the
/// header reaches options.on_header in this process before the child reads the voxels. A crash
/// or hang of the child is a FormatError naming `path` and `format`; the child's own fvr errors
/// come back with their class and message. Falls back to running in-process when the system
/// cannot fork.
Volume read_in_child(const std::string& path, const std::string& format, const ReadJob& job,
                     VolumeFileInfo* info, const ReadOptions& options);

/// Held while ITK runs in this process, and while forking: a child must not inherit ITK's
/// global state (object factories, locks) in the middle of an update.
std::mutex& itk_mutex();

}  // namespace fvr::detail
