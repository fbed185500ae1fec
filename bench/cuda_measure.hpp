#pragma once
// The physical floors the CUDA benchmark writes beside its figures: the device's copy rate, a
// bare cuFFT C2R of a view's size, and the parts of a device-to-host image copy. Measurement
// code of the benchmark only (bench/cuda_measure.cu), not part of the library.
#include <cstddef>

namespace fvr::bench {

/// The device-to-device copy rate of the current device in GB/s, counting bytes read plus
/// bytes written: the median of `repeats` copies of `bytes`.
double measure_copy_bandwidth(std::size_t bytes, int repeats = 10);

/// The median device time, in microseconds, of one out-of-place cuFFT C2R of mv rows by mu
/// columns (what a view's inverse FFT of that size costs alone, between two events).
double measure_c2r_us(int mu, int mv, int repeats = 50);

/// The parts of a device-to-host image copy, median wall microseconds for `bytes`: into
/// pageable memory (what a plain cudaMemcpy to a std::vector or NumPy array does), into
/// page-locked memory, and a host memcpy from page-locked to pageable memory.
struct HostCopyTimes {
  double pageable_us = 0, pinned_us = 0, host_memcpy_us = 0;
  int pageable_type = -1;        ///< cudaPointerGetAttributes' memory type of the pageable buffer
  bool pageable_locked = false;  ///< whether cudaHostGetFlags accepts it (it should not)
};
HostCopyTimes measure_host_copies(std::size_t bytes, int repeats = 50);

}  // namespace fvr::bench
