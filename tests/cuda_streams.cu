// tests/cuda_streams.hpp on the CUDA runtime.
#include "cuda_streams.hpp"

#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

namespace fvr::test {

namespace {
void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess) throw std::runtime_error(std::string(what) + ": " + cudaGetErrorString(e));
}
cudaStream_t as_stream(DeviceStream s) { return reinterpret_cast<cudaStream_t>(s); }

__global__ void spin_kernel(long long cycles) {
  const long long t0 = clock64();
  while (clock64() - t0 < cycles) {
  }
}
__global__ void nan_kernel(float* d, std::size_t n) {
  for (std::size_t i = blockIdx.x * static_cast<std::size_t>(blockDim.x) + threadIdx.x; i < n;
       i += static_cast<std::size_t>(gridDim.x) * blockDim.x)
    d[i] = __int_as_float(0x7fffffff);
}
}  // namespace

TestStream::TestStream() {
  cudaStream_t s = nullptr;
  check(cudaStreamCreateWithFlags(&s, cudaStreamNonBlocking), "cudaStreamCreateWithFlags");
  s_ = reinterpret_cast<DeviceStream>(s);
}

TestStream::~TestStream() { cudaStreamDestroy(as_stream(s_)); }

bool TestStream::idle() const {
  const cudaError_t e = cudaStreamQuery(as_stream(s_));
  if (e == cudaErrorNotReady) return false;
  check(e, "cudaStreamQuery");
  return true;
}

void spin(DeviceStream s, double ms) {
  int dev = 0, khz = 0;
  check(cudaGetDevice(&dev), "cudaGetDevice");
  check(cudaDeviceGetAttribute(&khz, cudaDevAttrClockRate, dev), "cudaDeviceGetAttribute");
  spin_kernel<<<1, 1, 0, as_stream(s)>>>(static_cast<long long>(ms * khz));
  check(cudaGetLastError(), "spin_kernel");
}

void fill_nan(DeviceStream s, float* d, std::size_t count) {
  nan_kernel<<<256, 256, 0, as_stream(s)>>>(d, count);
  check(cudaGetLastError(), "nan_kernel");
}

void copy_device(DeviceStream s, const float* src, float* dst, std::size_t count) {
  check(cudaMemcpyAsync(dst, src, count * sizeof(float), cudaMemcpyDeviceToDevice, as_stream(s)),
        "cudaMemcpyAsync");
}

}  // namespace fvr::test
