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

[[noreturn]] void throw_cuda_error(cudaError_t e, const char* call, const char* file, int line);
[[noreturn]] void throw_cufft_error(cufftResult r, const char* call, const char* file, int line);

// throw_cuda_error and throw_cufft_error (device.cu) make the message; these give it its category.
inline void check_cuda(cudaError_t e, const char* call, const char* file, int line) {
  if (e == cudaSuccess) return;
  try {
    throw_cuda_error(e, call, file, line);
  } catch (const Error& err) {
    if (e == cudaErrorMemoryAllocation) throw MemoryError(err.what());
    throw DeviceError(err.what());
  }
}
inline void check_cufft(cufftResult r, const char* call, const char* file, int line) {
  if (r == CUFFT_SUCCESS) return;
  try {
    throw_cufft_error(r, call, file, line);
  } catch (const Error& err) {
    if (r == CUFFT_ALLOC_FAILED) throw MemoryError(err.what());
    throw DeviceError(err.what());
  }
}

}  // namespace fvr::detail

/// Wraps a cudaError_t-returning call.
#define FVR_CUDA_CHECK(call) ::fvr::detail::check_cuda((call), #call, __FILE__, __LINE__)
/// Wraps a cufftResult-returning call.
#define FVR_CUFFT_CHECK(call) ::fvr::detail::check_cufft((call), #call, __FILE__, __LINE__)
/// After a kernel launch: reports a bad configuration (and, asynchronously, earlier faults).
#define FVR_CUDA_CHECK_LAUNCH(what) \
  ::fvr::detail::check_cuda(cudaGetLastError(), "launch of " what, __FILE__, __LINE__)
