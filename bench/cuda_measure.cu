// The benchmark's floor measurements (cuda_measure.hpp), on plain CUDA runtime and cuFFT calls.
#include "cuda_measure.hpp"

#include <cuda_runtime.h>
#include <cufft.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace fvr::bench {

namespace {

void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess) throw std::runtime_error(std::string(what) + ": " + cudaGetErrorString(e));
}
void check(cufftResult r, const char* what) {
  if (r != CUFFT_SUCCESS)
    throw std::runtime_error(std::string(what) + ": cuFFT status " + std::to_string(r));
}

struct DeviceFree {
  void operator()(void* p) const { cudaFree(p); }
};
using DevicePtr = std::unique_ptr<void, DeviceFree>;
DevicePtr device_alloc(std::size_t bytes) {
  void* p = nullptr;
  check(cudaMalloc(&p, bytes), "cudaMalloc");
  return DevicePtr(p);
}

struct Events {
  cudaEvent_t a = nullptr, b = nullptr;
  Events() {
    check(cudaEventCreate(&a), "cudaEventCreate");
    check(cudaEventCreate(&b), "cudaEventCreate");
  }
  ~Events() {
    cudaEventDestroy(a);
    cudaEventDestroy(b);
  }
  Events(const Events&) = delete;
  Events& operator=(const Events&) = delete;
  double ms() const {
    float t = 0;
    check(cudaEventElapsedTime(&t, a, b), "cudaEventElapsedTime");
    return t;
  }
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

double measure_copy_bandwidth(std::size_t bytes, int repeats) {
  DevicePtr a = device_alloc(bytes), b = device_alloc(bytes);
  check(cudaMemset(a.get(), 1, bytes), "cudaMemset");
  Events e;
  std::vector<double> ms;
  for (int i = 0; i < repeats + 2; ++i) {
    check(cudaEventRecord(e.a, nullptr), "cudaEventRecord");
    check(cudaMemcpyAsync(b.get(), a.get(), bytes, cudaMemcpyDeviceToDevice, nullptr),
          "cudaMemcpyAsync");
    check(cudaEventRecord(e.b, nullptr), "cudaEventRecord");
    check(cudaEventSynchronize(e.b), "cudaEventSynchronize");
    if (i >= 2) ms.push_back(e.ms());  // the first two warm up
  }
  return 2.0 * static_cast<double>(bytes) / (median(ms) * 1e-3) / 1e9;
}

HostCopyTimes measure_host_copies(std::size_t bytes, int repeats) {
  DevicePtr d = device_alloc(bytes);
  check(cudaMemset(d.get(), 1, bytes), "cudaMemset");
  void* pinned_raw = nullptr;
  check(cudaMallocHost(&pinned_raw, bytes), "cudaMallocHost");
  std::unique_ptr<void, void (*)(void*)> pinned(pinned_raw, [](void* p) { cudaFreeHost(p); });
  std::vector<unsigned char> pageable(bytes, 2);
  auto median_us = [&](auto&& body) {
    std::vector<double> us;
    for (int i = 0; i < repeats + 3; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      body();
      const auto t1 = std::chrono::steady_clock::now();
      if (i >= 3) us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
    return median(us);
  };
  HostCopyTimes t;
  cudaPointerAttributes attr{};
  if (cudaPointerGetAttributes(&attr, pageable.data()) == cudaSuccess)
    t.pageable_type = static_cast<int>(attr.type);
  unsigned flags = 0;
  t.pageable_locked = cudaHostGetFlags(&flags, pageable.data()) == cudaSuccess;
  cudaGetLastError();  // the failure for pageable memory is the answer; clear it
  t.pageable_us = median_us([&] {
    check(cudaMemcpy(pageable.data(), d.get(), bytes, cudaMemcpyDeviceToHost), "cudaMemcpy");
  });
  t.pinned_us = median_us([&] {
    check(cudaMemcpy(pinned.get(), d.get(), bytes, cudaMemcpyDeviceToHost), "cudaMemcpy");
  });
  t.host_memcpy_us = median_us([&] { std::memcpy(pageable.data(), pinned.get(), bytes); });
  return t;
}

double measure_c2r_us(int mu, int mv, int repeats) {
  const std::size_t hu = static_cast<std::size_t>(mu) / 2 + 1;
  const std::size_t bytes = hu * static_cast<std::size_t>(mv) * sizeof(cufftComplex);
  DevicePtr in = device_alloc(bytes), out = device_alloc(bytes);
  check(cudaMemset(in.get(), 0, bytes), "cudaMemset");
  cufftHandle h = 0;
  check(cufftPlan2d(&h, mv, mu, CUFFT_C2R), "cufftPlan2d");
  std::unique_ptr<cufftHandle, void (*)(cufftHandle*)> plan(
      &h, [](cufftHandle* p) { cufftDestroy(*p); });
  cudaStream_t s = nullptr;
  check(cudaStreamCreateWithFlags(&s, cudaStreamNonBlocking), "cudaStreamCreate");
  std::unique_ptr<CUstream_st, void (*)(cudaStream_t)> stream(
      s, [](cudaStream_t p) { cudaStreamDestroy(p); });
  check(cufftSetStream(h, s), "cufftSetStream");
  Events e;
  std::vector<double> us;
  for (int i = 0; i < repeats + 5; ++i) {
    // Out of place, as the renderer runs it (the slice buffer is read, the image written).
    check(cudaEventRecord(e.a, s), "cudaEventRecord");
    check(cufftExecC2R(h, static_cast<cufftComplex*>(in.get()), static_cast<cufftReal*>(out.get())),
          "cufftExecC2R");
    check(cudaEventRecord(e.b, s), "cudaEventRecord");
    check(cudaEventSynchronize(e.b), "cudaEventSynchronize");
    if (i >= 5) us.push_back(1e3 * e.ms());
  }
  return median(us);
}

}  // namespace fvr::bench
