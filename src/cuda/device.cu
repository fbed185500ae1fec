// Device discovery, build info, memory checks, error reporting and the small helpers that code
// without the CUDA headers uses (DeviceFloats).
#include <cuda_runtime.h>
#include <cufft.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <vector>

#include "common/sysmem.hpp"
#include "core/backends.hpp"
#include "cuda/cuda_check.cuh"
#include "cuda/cuda_raii.cuh"
#include "cuda/cuda_renderers.hpp"
#include "fvr/error.hpp"

namespace fvr::detail {

namespace {
std::string where(const char* file, int line) {
  std::string f = file;
  auto slash = f.find("src/cuda/");  // the repository-relative path is enough
  if (slash != std::string::npos) f = f.substr(slash);
  return f + ":" + std::to_string(line);
}
}  // namespace

const char* cufft_status_name(cufftResult r) {
  switch (r) {
    case CUFFT_SUCCESS:
      return "CUFFT_SUCCESS";
    case CUFFT_INVALID_PLAN:
      return "CUFFT_INVALID_PLAN";
    case CUFFT_ALLOC_FAILED:
      return "CUFFT_ALLOC_FAILED";
    case CUFFT_INVALID_TYPE:
      return "CUFFT_INVALID_TYPE";
    case CUFFT_INVALID_VALUE:
      return "CUFFT_INVALID_VALUE";
    case CUFFT_INTERNAL_ERROR:
      return "CUFFT_INTERNAL_ERROR";
    case CUFFT_EXEC_FAILED:
      return "CUFFT_EXEC_FAILED";
    case CUFFT_SETUP_FAILED:
      return "CUFFT_SETUP_FAILED";
    case CUFFT_INVALID_SIZE:
      return "CUFFT_INVALID_SIZE";
    case CUFFT_UNALIGNED_DATA:
      return "CUFFT_UNALIGNED_DATA";
    case CUFFT_INVALID_DEVICE:
      return "CUFFT_INVALID_DEVICE";
    case CUFFT_NO_WORKSPACE:
      return "CUFFT_NO_WORKSPACE";
    case CUFFT_NOT_IMPLEMENTED:
      return "CUFFT_NOT_IMPLEMENTED";
    case CUFFT_NOT_SUPPORTED:
      return "CUFFT_NOT_SUPPORTED";
    case CUFFT_MISSING_DEPENDENCY:
      return "CUFFT_MISSING_DEPENDENCY";
    case CUFFT_NVRTC_FAILURE:
      return "CUFFT_NVRTC_FAILURE";
    case CUFFT_NVJITLINK_FAILURE:
      return "CUFFT_NVJITLINK_FAILURE";
    case CUFFT_NVSHMEM_FAILURE:
      return "CUFFT_NVSHMEM_FAILURE";
    default:
      return "unknown cuFFT status";
  }
}

void throw_cuda_error(cudaError_t e, const char* call, const char* file, int line) {
  throw Error(std::string("CUDA error ") + cudaGetErrorName(e) + " (" + cudaGetErrorString(e) +
              ") in " + call + " at " + where(file, line));
}

void throw_cufft_error(cufftResult r, const char* call, const char* file, int line) {
  throw Error(std::string("cuFFT error ") + cufft_status_name(r) + " (" +
              std::to_string(static_cast<int>(r)) + ") in " + call + " at " + where(file, line));
}

void throw_alloc_error(cudaError_t e, std::size_t bytes, const char* what) {
  throw MemoryError(std::string("cannot allocate ") + what + " (" + format_bytes(bytes) +
              ") on the GPU: " + cudaGetErrorString(e));
}

#ifndef FVR_CUDA_ARCHS_TEXT
#define FVR_CUDA_ARCHS_TEXT "(unknown)"
#endif

namespace {
// A kernel of this build: whether the device can run it says whether the build has code for
// the device (machine code of its architecture, or PTX the driver can compile for it).
__global__ void probe_kernel() {}

std::string version_text(int v) {
  return std::to_string(v / 1000) + "." + std::to_string(v % 1000 / 10);
}

// "" where the CUDA backend can run on the current device, else why not, in one line.
std::string find_unusable_reason() {
  int n = 0;
  const cudaError_t e = cudaGetDeviceCount(&n);
  if (e != cudaSuccess) cudaGetLastError();
  if (e == cudaErrorInsufficientDriver) {
    int driver = 0;
    cudaDriverGetVersion(&driver);  // 0: no driver at all
    if (driver == 0)
      return "the CUDA backend needs an NVIDIA GPU and its driver, and none is present";
    return "the NVIDIA driver (CUDA " + version_text(driver) +
           ") is older than this build's CUDA runtime (" + version_text(CUDART_VERSION) +
           "): update the driver";
  }
  if (e == cudaErrorNoDevice || (e == cudaSuccess && n == 0))
    return "the CUDA backend needs an NVIDIA GPU, and none is present";
  if (e != cudaSuccess)
    return std::string("CUDA cannot start: ") + cudaGetErrorString(e);
  int dev = 0;
  cudaGetDevice(&dev);
  cudaFuncAttributes attr{};
  const cudaError_t k = cudaFuncGetAttributes(&attr, probe_kernel);
  if (k == cudaSuccess) return "";
  cudaGetLastError();
  cudaDeviceProp p{};
  cudaGetDeviceProperties(&p, dev);
  std::ostringstream os;
  os << "this fvr build has no GPU code for the " << p.name << " (compute " << p.major << "."
     << p.minor << "): it was built for CUDA architectures " << FVR_CUDA_ARCHS_TEXT
     << "; rebuild with -DFVR_CUDA_ARCHITECTURES=native (" << cudaGetErrorString(k) << ")";
  return os.str();
}
}  // namespace

const std::string& cuda_unusable_reason() {
  static const std::string reason = find_unusable_reason();
  return reason;
}

bool cuda_device_present() { return cuda_unusable_reason().empty(); }

const char* cuda_architectures() { return FVR_CUDA_ARCHS_TEXT; }

CudaDeviceInfo cuda_device_info() {
  CudaDeviceInfo info;
  if (!cuda_device_present()) return info;
  int dev = 0;
  FVR_CUDA_CHECK(cudaGetDevice(&dev));
  cudaDeviceProp p{};
  FVR_CUDA_CHECK(cudaGetDeviceProperties(&p, dev));
  info.name = p.name;
  info.sms = p.multiProcessorCount;
  info.cc_major = p.major;
  info.cc_minor = p.minor;
  info.l2_bytes = static_cast<std::size_t>(p.l2CacheSize);
  int clock = 0, bus = 0;
  cudaDeviceGetAttribute(&clock, cudaDevAttrMemoryClockRate, dev);
  cudaDeviceGetAttribute(&bus, cudaDevAttrGlobalMemoryBusWidth, dev);
  info.memory_clock_khz = clock;
  info.bus_width_bits = bus;
  FVR_CUDA_CHECK(cudaMemGetInfo(&info.free_bytes, &info.total_bytes));
  FVR_CUDA_CHECK(cudaDriverGetVersion(&info.driver_version));
  FVR_CUDA_CHECK(cudaRuntimeGetVersion(&info.runtime_version));
  FVR_CUFFT_CHECK(cufftGetVersion(&info.cufft_version));
  return info;
}

std::string cuda_info() {
  if (!cuda_device_present()) return cuda_unusable_reason();
  try {
    CudaDeviceInfo d = cuda_device_info();
    std::ostringstream os;
    auto ver = [](int v) { return std::to_string(v / 1000) + "." + std::to_string(v % 1000 / 10); };
    os << d.name << " (compute " << d.cc_major << "." << d.cc_minor << ", " << d.sms << " SMs, "
       << format_bytes(d.total_bytes) << ", " << format_bytes(d.free_bytes) << " free), driver "
       << ver(d.driver_version) << ", runtime " << ver(d.runtime_version) << ", cuFFT "
       << d.cufft_version << "; built for CUDA architectures " << cuda_architectures();
    return os.str();
  } catch (const Error& e) {
    return std::string("CUDA device present but not usable: ") + e.what();
  }
}

bool is_device_pointer(const void* p) {
  if (p == nullptr) return false;
  cudaPointerAttributes attr{};
  if (cudaPointerGetAttributes(&attr, p) != cudaSuccess) {
    (void)cudaGetLastError();  // an unknown pointer is an answer, not an error
    return false;
  }
  return attr.type == cudaMemoryTypeDevice || attr.type == cudaMemoryTypeManaged;
}

void synchronize_stream(std::uintptr_t stream) {
  FVR_CUDA_CHECK(cudaStreamSynchronize(reinterpret_cast<cudaStream_t>(stream)));
}

std::size_t available_device_memory() {
  std::size_t free_bytes = 0, total = 0;
  FVR_CUDA_CHECK(cudaMemGetInfo(&free_bytes, &total));
  if (const char* env = std::getenv("FVR_DEVICE_MEMORY_LIMIT")) {
    char* end = nullptr;
    unsigned long long v = std::strtoull(env, &end, 10);
    if (end != env) free_bytes = std::min<std::size_t>(free_bytes, v);
  }
  return free_bytes;
}

void require_device_memory(std::size_t bytes, const std::string& what) {
  const std::size_t avail = available_device_memory();
  if (bytes > avail) {
    CudaDeviceInfo d = cuda_device_info();
    throw MemoryError(what + " needs " + format_bytes(bytes) + " of device memory but only " +
                format_bytes(avail) + " is free on the " + d.name);
  }
}

void Texture3D::create(int nx, int ny, int nz, const char* what) {
  cudaChannelFormatDesc desc = cudaCreateChannelDesc<float>();
  cudaError_t e = cudaMalloc3DArray(&array_, &desc, make_cudaExtent(nx, ny, nz));
  if (e != cudaSuccess) {
    cudaGetLastError();
    array_ = nullptr;
    throw_alloc_error(e, static_cast<std::size_t>(nx) * ny * nz * sizeof(float), what);
  }
  cudaResourceDesc res{};
  res.resType = cudaResourceTypeArray;
  res.res.array.array = array_;
  cudaTextureDesc td{};
  for (int i = 0; i < 3; ++i) td.addressMode[i] = cudaAddressModeBorder;  // zero outside
  td.filterMode = cudaFilterModePoint;  // exact voxel values; the weights are computed in fp32
  td.readMode = cudaReadModeElementType;
  td.normalizedCoords = 0;
  FVR_CUDA_CHECK(cudaCreateTextureObject(&tex_, &res, &td, nullptr));
}

double measure_copy_bandwidth(std::size_t bytes, int repeats) {
  DeviceBuffer<unsigned char> a(bytes, "the copy test"), b(bytes, "the copy test");
  FVR_CUDA_CHECK(cudaMemset(a.get(), 1, bytes));
  Event e0, e1;
  std::vector<double> ms;
  for (int i = 0; i < repeats + 2; ++i) {
    e0.record(nullptr);
    FVR_CUDA_CHECK(cudaMemcpyAsync(b.get(), a.get(), bytes, cudaMemcpyDeviceToDevice, nullptr));
    e1.record(nullptr);
    e1.synchronize();
    if (i >= 2) ms.push_back(elapsed_ms(e0, e1));  // the first two warm up
  }
  std::sort(ms.begin(), ms.end());
  return 2.0 * static_cast<double>(bytes) / (ms[ms.size() / 2] * 1e-3) / 1e9;
}

HostCopyTimes measure_host_copies(std::size_t bytes, int repeats) {
  DeviceBuffer<unsigned char> d(bytes, "the host copy test");
  FVR_CUDA_CHECK(cudaMemset(d.get(), 1, bytes));
  PinnedBuffer<unsigned char> pinned(bytes);
  std::vector<unsigned char> pageable(bytes, 2);
  auto median_us = [&](auto&& body) {
    std::vector<double> us;
    for (int i = 0; i < repeats + 3; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      body();
      const auto t1 = std::chrono::steady_clock::now();
      if (i >= 3) us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
    std::sort(us.begin(), us.end());
    return us[us.size() / 2];
  };
  HostCopyTimes t;
  cudaPointerAttributes attr{};
  if (cudaPointerGetAttributes(&attr, pageable.data()) == cudaSuccess)
    t.pageable_type = static_cast<int>(attr.type);
  unsigned flags = 0;
  t.pageable_locked = cudaHostGetFlags(&flags, pageable.data()) == cudaSuccess;
  cudaGetLastError();
  t.pageable_us = median_us([&] {
    FVR_CUDA_CHECK(cudaMemcpy(pageable.data(), d.get(), bytes, cudaMemcpyDeviceToHost));
  });
  t.pinned_us = median_us([&] {
    FVR_CUDA_CHECK(cudaMemcpy(pinned.get(), d.get(), bytes, cudaMemcpyDeviceToHost));
  });
  t.host_memcpy_us = median_us([&] { std::memcpy(pageable.data(), pinned.get(), bytes); });
  return t;
}

double measure_c2r_us(int mu, int mv, int repeats) {
  const std::size_t hu = static_cast<std::size_t>(mu) / 2 + 1;
  DeviceBuffer<cufftComplex> in(hu * mv, "the c2r test"), out(hu * mv, "the c2r test");
  FVR_CUDA_CHECK(cudaMemset(in.get(), 0, hu * mv * sizeof(cufftComplex)));
  cufftHandle h = 0;
  FVR_CUFFT_CHECK(cufftPlan2d(&h, mv, mu, CUFFT_C2R));
  Stream s;
  std::vector<double> us;
  try {
    FVR_CUFFT_CHECK(cufftSetStream(h, s.get()));
    Event e0, e1;
    for (int i = 0; i < repeats + 5; ++i) {
      // Out of place, as the renderer runs it (the slice buffer is read, the image written).
      e0.record(s.get());
      FVR_CUFFT_CHECK(cufftExecC2R(h, in.get(), reinterpret_cast<cufftReal*>(out.get())));
      e1.record(s.get());
      e1.synchronize();
      if (i >= 5) us.push_back(1e3 * elapsed_ms(e0, e1));
    }
  } catch (...) {
    cufftDestroy(h);
    throw;
  }
  cufftDestroy(h);
  std::sort(us.begin(), us.end());
  return us[us.size() / 2];
}

DeviceFloats::DeviceFloats(std::size_t count) : count_(count) {
  if (count == 0) return;
  void* p = nullptr;
  cudaError_t e = cudaMalloc(&p, count * sizeof(float));
  if (e != cudaSuccess) {
    cudaGetLastError();
    throw_alloc_error(e, count * sizeof(float), "device images");
  }
  ptr_ = static_cast<float*>(p);
}

DeviceFloats::~DeviceFloats() {
  if (ptr_) cudaFree(ptr_);
}

void DeviceFloats::copy_to_host(std::span<float> out) const {
  if (out.size() != count_)
    throw ArgumentError("copy_to_host: " + std::to_string(out.size()) + " floats given, " +
                std::to_string(count_) + " held");
  if (count_)
    FVR_CUDA_CHECK(cudaMemcpy(out.data(), ptr_, count_ * sizeof(float), cudaMemcpyDeviceToHost));
}

void DeviceFloats::poison() {
  if (count_) FVR_CUDA_CHECK(cudaMemset(ptr_, 0xff, count_ * sizeof(float)));  // all ones: NaN
}

}  // namespace fvr::detail
