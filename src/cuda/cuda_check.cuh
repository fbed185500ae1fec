#pragma once
// Checks for every CUDA runtime and cuFFT call: a failure throws fvr::DeviceError (fvr::MemoryError
// where the device ran out of memory) naming the call, the file and the line, so that a user sees
// which step failed and why.
#include <cuda_runtime.h>
#include <cufft.h>

#include <string>

#include "fvr/error.hpp"

namespace fvr::detail {

/// cuFFT's status as a name ("CUFFT_ALLOC_FAILED").
const char* cufft_status_name(cufftResult r);

/// Throw fvr::DeviceError (fvr::MemoryError where the device ran out of memory) naming the
/// call, the file and the line (device.cu).
[[noreturn]] void throw_cuda_error(cudaError_t e, const char* call, const char* file, int line);
[[noreturn]] void throw_cufft_error(cufftResult r, const char* call, const char* file, int line);

inline void check_cuda(cudaError_t e, const char* call, const char* file, int line) {
  if (e != cudaSuccess) throw_cuda_error(e, call, file, line);
}
inline void check_cufft(cufftResult r, const char* call, const char* file, int line) {
  if (r != CUFFT_SUCCESS) throw_cufft_error(r, call, file, line);
}

}  // namespace fvr::detail

/// Wraps a cudaError_t-returning call.
#define FVR_CUDA_CHECK(call) ::fvr::detail::check_cuda((call), #call, __FILE__, __LINE__)
/// Wraps a cufftResult-returning call.
#define FVR_CUFFT_CHECK(call) ::fvr::detail::check_cufft((call), #call, __FILE__, __LINE__)
/// After a kernel launch: reports a bad configuration (and, asynchronously, earlier faults).
#define FVR_CUDA_CHECK_LAUNCH(what) \
  ::fvr::detail::check_cuda(cudaGetLastError(), "launch of " what, __FILE__, __LINE__)
