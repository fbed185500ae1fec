// fuzz_read: the guarded read path, read_volume in-process (ReadOptions::isolate off, so that
// a crash in ITK or its libraries behind the header checks is seen here; DICOM, which has no
// header check, in the child process), the format chosen by byte 0 (see write_input_files).
// A volume read must be valid (fuzz::check_volume).
#include <pthread.h>

#include <csignal>

#include "fuzz_entries.hpp"
#include "fvr/io.hpp"
#include "fvr/volume.hpp"

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#include <sanitizer/common_interface_defs.h>
#define FVR_FUZZ_ASAN 1
#endif
#endif

namespace {
// The child of an isolated read inherits libFuzzer's and ASan's crash handlers, which would
// report its crash as the target's (and write an artifact): reset, the child dies of the
// signal, as in the CLI, and the parent turns that into an error.
void child_defaults() {
  for (int sig : {SIGSEGV, SIGBUS, SIGABRT, SIGFPE, SIGILL}) std::signal(sig, SIG_DFL);
#ifdef FVR_FUZZ_ASAN
  __sanitizer_set_death_callback(nullptr);
#endif
}
}  // namespace

int fvr_fuzz_read(const std::uint8_t* data, std::size_t size) {
  static const int atfork = pthread_atfork(nullptr, nullptr, child_defaults);
  (void)atfork;
  return fvr::fuzz::guarded("fuzz_read", [&] {
    static const char* const exts[] = {".nrrd", ".nhdr", ".mha", ".mhd",  ".nii", ".nii.gz",
                                       ".hdr",  ".vtk",  ".tif", ".tiff", ".vti", ".dcm"};
    const std::string path = fvr::fuzz::write_input_files(data, size, exts, std::size(exts));
    fvr::ReadOptions opts;
    // No header check stands before GDCM, which asserts on malformed files: DICOM goes through
    // the child process, as in the CLI (the crash then must come back as one error line).
    opts.isolate = path.ends_with(".dcm");
    // A child that does not finish (GDCM looping on a malformed file, or a fork that inherited a
    // lock) is the isolation's to stop: its deadline (30 s by default) must come before
    // libFuzzer's per-input timeout, so that a stopped read is checked as the one-line error the
    // CLI gives, not reported as a hang of the target (CI saw that once, at 10 s).
    if (opts.isolate) opts.timeout_s = 4.0;
    const fvr::Volume v = fvr::read_volume(path, nullptr, opts);
    fvr::fuzz::check_volume("fuzz_read", v);
  });
}
