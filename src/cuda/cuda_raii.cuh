#pragma once
// Small non-copyable owners of CUDA and cuFFT resources. Destructors never throw: a failure
// while releasing is ignored (the context may already be tearing down).
#include <cuda_runtime.h>
#include <cufft.h>

#include <cstddef>
#include <string>
#include <utility>

#include "cuda/cuda_check.cuh"

namespace fvr::detail {

/// Device memory for `count` elements of T (uninitialised). Check the free memory first
/// (require_device_memory); a failing cudaMalloc still throws with the size in the message.
template <class T>
class DeviceBuffer {
 public:
  DeviceBuffer() = default;
  explicit DeviceBuffer(std::size_t count, const char* what = "a device buffer") {
    allocate(count, what);
  }
  ~DeviceBuffer() { reset(); }
  DeviceBuffer(const DeviceBuffer&) = delete;
  DeviceBuffer& operator=(const DeviceBuffer&) = delete;
  DeviceBuffer(DeviceBuffer&& o) noexcept
      : ptr_(std::exchange(o.ptr_, nullptr)), count_(std::exchange(o.count_, 0)) {}
  DeviceBuffer& operator=(DeviceBuffer&& o) noexcept {
    if (this != &o) {
      reset();
      ptr_ = std::exchange(o.ptr_, nullptr);
      count_ = std::exchange(o.count_, 0);
    }
    return *this;
  }

  void allocate(std::size_t count, const char* what = "a device buffer");
  void reset() noexcept {
    if (ptr_) cudaFree(ptr_);
    ptr_ = nullptr;
    count_ = 0;
  }
  T* get() const { return ptr_; }
  std::size_t size() const { return count_; }
  std::size_t bytes() const { return count_ * sizeof(T); }

 private:
  T* ptr_ = nullptr;
  std::size_t count_ = 0;
};

/// Throws fvr::Error ("<what> needs X of device memory but only Y is free on <device>") when
/// `bytes` exceed available_device_memory().
void require_device_memory(std::size_t bytes, const std::string& what);

/// Throws fvr::Error("cudaMalloc of <what> (X GiB) failed: ...").
[[noreturn]] void throw_alloc_error(cudaError_t e, std::size_t bytes, const char* what);

template <class T>
void DeviceBuffer<T>::allocate(std::size_t count, const char* what) {
  reset();
  if (count == 0) return;
  void* p = nullptr;
  cudaError_t e = cudaMalloc(&p, count * sizeof(T));
  if (e != cudaSuccess) {
    cudaGetLastError();  // cudaMalloc's failure is not sticky; clear it for later checks
    throw_alloc_error(e, count * sizeof(T), what);
  }
  ptr_ = static_cast<T*>(p);
  count_ = count;
}

/// Page-locked host memory, so copies run asynchronously at full PCIe speed.
template <class T>
class PinnedBuffer {
 public:
  PinnedBuffer() = default;
  explicit PinnedBuffer(std::size_t count) {
    if (count == 0) return;
    void* p = nullptr;
    FVR_CUDA_CHECK(cudaMallocHost(&p, count * sizeof(T)));
    ptr_ = static_cast<T*>(p);
    count_ = count;
  }
  ~PinnedBuffer() {
    if (ptr_) cudaFreeHost(ptr_);
  }
  PinnedBuffer(const PinnedBuffer&) = delete;
  PinnedBuffer& operator=(const PinnedBuffer&) = delete;
  PinnedBuffer(PinnedBuffer&& o) noexcept
      : ptr_(std::exchange(o.ptr_, nullptr)), count_(std::exchange(o.count_, 0)) {}
  PinnedBuffer& operator=(PinnedBuffer&& o) noexcept {
    std::swap(ptr_, o.ptr_);
    std::swap(count_, o.count_);
    return *this;
  }
  T* get() const { return ptr_; }
  std::size_t size() const { return count_; }

 private:
  T* ptr_ = nullptr;
  std::size_t count_ = 0;
};

/// Makes `device` current for its lifetime and then restores the caller's current device, so
/// that a renderer works on its own device without changing the caller's.
class DeviceScope {
 public:
  explicit DeviceScope(int device);
  ~DeviceScope();
  DeviceScope(const DeviceScope&) = delete;
  DeviceScope& operator=(const DeviceScope&) = delete;

 private:
  int previous_ = -1;
  bool changed_ = false;
};

/// The calling thread's current device.
int current_device();

/// Throws fvr::ArgumentError unless `d_out` is memory of `device` (`what`: the caller's name).
void require_device_output(const float* d_out, int device, const char* what);

class Stream {
 public:
  Stream() { FVR_CUDA_CHECK(cudaStreamCreateWithFlags(&s_, cudaStreamNonBlocking)); }
  ~Stream() {
    if (s_) cudaStreamDestroy(s_);
  }
  Stream(const Stream&) = delete;
  Stream& operator=(const Stream&) = delete;
  cudaStream_t get() const { return s_; }
  void synchronize() const { FVR_CUDA_CHECK(cudaStreamSynchronize(s_)); }

 private:
  cudaStream_t s_ = nullptr;
};

/// A timing event (cudaEventDefault: it records time).
class Event {
 public:
  Event() { FVR_CUDA_CHECK(cudaEventCreate(&e_)); }
  /// With cudaEvent* flags, e.g. cudaEventDisableTiming for events that only order work.
  explicit Event(unsigned flags) { FVR_CUDA_CHECK(cudaEventCreateWithFlags(&e_, flags)); }
  ~Event() {
    if (e_) cudaEventDestroy(e_);
  }
  Event(const Event&) = delete;
  Event& operator=(const Event&) = delete;
  cudaEvent_t get() const { return e_; }
  void record(cudaStream_t s) const { FVR_CUDA_CHECK(cudaEventRecord(e_, s)); }
  void synchronize() const { FVR_CUDA_CHECK(cudaEventSynchronize(e_)); }

 private:
  cudaEvent_t e_ = nullptr;
};

/// Milliseconds between two recorded, completed events.
inline double elapsed_ms(const Event& a, const Event& b) {
  float ms = 0.f;
  FVR_CUDA_CHECK(cudaEventElapsedTime(&ms, a.get(), b.get()));
  return ms;
}

/// A cuFFT plan handle made with automatic work-area allocation off: the owner sizes one shared
/// work area for all its plans (they run in order on one stream) and sets it with set_work_area.
class CufftPlan {
 public:
  CufftPlan() {
    FVR_CUFFT_CHECK(cufftCreate(&h_));
    FVR_CUFFT_CHECK(cufftSetAutoAllocation(h_, 0));
  }
  ~CufftPlan() {
    if (h_) cufftDestroy(h_);
  }
  CufftPlan(const CufftPlan&) = delete;
  CufftPlan& operator=(const CufftPlan&) = delete;
  cufftHandle get() const { return h_; }

 private:
  cufftHandle h_ = 0;
};

class Graph {
 public:
  Graph() = default;
  explicit Graph(cudaGraph_t g) : g_(g) {}
  ~Graph() {
    if (g_) cudaGraphDestroy(g_);
  }
  Graph(const Graph&) = delete;
  Graph& operator=(const Graph&) = delete;
  cudaGraph_t get() const { return g_; }
  void reset(cudaGraph_t g) {
    if (g_) cudaGraphDestroy(g_);
    g_ = g;
  }

 private:
  cudaGraph_t g_ = nullptr;
};

class GraphExec {
 public:
  GraphExec() = default;
  ~GraphExec() {
    if (e_) cudaGraphExecDestroy(e_);
  }
  GraphExec(const GraphExec&) = delete;
  GraphExec& operator=(const GraphExec&) = delete;
  void instantiate(cudaGraph_t g) {
    if (e_) cudaGraphExecDestroy(e_);
    e_ = nullptr;
    FVR_CUDA_CHECK(cudaGraphInstantiate(&e_, g, 0));
  }
  cudaGraphExec_t get() const { return e_; }

 private:
  cudaGraphExec_t e_ = nullptr;
};

/// A 3D CUDA array with a texture object over it (point sampling, zero border).
class Texture3D {
 public:
  Texture3D() = default;
  ~Texture3D() {
    if (tex_) cudaDestroyTextureObject(tex_);
    if (array_) cudaFreeArray(array_);
  }
  Texture3D(const Texture3D&) = delete;
  Texture3D& operator=(const Texture3D&) = delete;
  /// Allocates nx x ny x nz floats; throws with `what` on failure.
  void create(int nx, int ny, int nz, const char* what);
  cudaArray_t array() const { return array_; }
  cudaTextureObject_t texture() const { return tex_; }

 private:
  cudaArray_t array_ = nullptr;
  cudaTextureObject_t tex_ = 0;
};

}  // namespace fvr::detail
