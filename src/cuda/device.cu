// Device discovery, build info, memory checks, error reporting and the small helpers that code
// without the CUDA headers uses: the public device API of fvr/cuda.hpp.
#include <cuda_runtime.h>
#include <cufft.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <mutex>
#include <sstream>
#include <vector>

#include "common/sysmem.hpp"
#include "core/backends.hpp"
#include "cuda/cuda_check.cuh"
#include "cuda/cuda_raii.cuh"
#include "cuda/cuda_renderers.hpp"
#include "fvr/cuda.hpp"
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
  const std::string what = std::string("CUDA error ") + cudaGetErrorName(e) + " (" +
                           cudaGetErrorString(e) + ") in " + call + " at " + where(file, line);
  if (e == cudaErrorMemoryAllocation) throw MemoryError(what);
  throw DeviceError(what);
}

void throw_cufft_error(cufftResult r, const char* call, const char* file, int line) {
  const std::string what = std::string("cuFFT error ") + cufft_status_name(r) + " (" +
                           std::to_string(static_cast<int>(r)) + ") in " + call + " at " +
                           where(file, line);
  if (r == CUFFT_ALLOC_FAILED) throw MemoryError(what);
  throw DeviceError(what);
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

// The runtime's device count, or why there is none, in one line.
std::string find_driver_problem(int& n) {
  n = 0;
  const cudaError_t e = cudaGetDeviceCount(&n);
  if (e != cudaSuccess) {
    cudaGetLastError();
    n = 0;
  }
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
  if (e != cudaSuccess) return std::string("CUDA cannot start: ") + cudaGetErrorString(e);
  return "";
}

// "" where the CUDA backend can run on `device`, else why not, in one line.
std::string find_unusable_reason(int device) {
  int n = 0;
  std::string problem = find_driver_problem(n);
  if (!problem.empty()) return problem;
  if (device < 0 || device >= n)
    return "there is no CUDA device " + std::to_string(device) + ": " + std::to_string(n) +
           (n == 1 ? " device is" : " devices are") + " present (0 to " + std::to_string(n - 1) +
           ")";
  DeviceScope on(device);
  cudaFuncAttributes attr{};
  const cudaError_t k = cudaFuncGetAttributes(&attr, probe_kernel);
  if (k == cudaSuccess) return "";
  cudaGetLastError();
  cudaDeviceProp p{};
  cudaGetDeviceProperties(&p, device);
  std::ostringstream os;
  os << "this fvr build has no GPU code for the " << p.name << " (compute " << p.major << "."
     << p.minor << "): it was built for CUDA architectures " << FVR_CUDA_ARCHS_TEXT
     << "; rebuild with -DFVR_CUDA_ARCHITECTURES=native (" << cudaGetErrorString(k) << ")";
  return os.str();
}

void require_usable(int device) {
  const std::string& why = cuda_unusable_reason(device);
  if (!why.empty()) throw DeviceError(why);
}
}  // namespace

const std::string& cuda_unusable_reason(int device) {
  // Devices do not come and go while a process runs: each is asked once.
  static std::mutex lock;
  static std::map<int, std::string> known;
  std::lock_guard<std::mutex> g(lock);
  auto it = known.find(device);
  if (it == known.end()) it = known.emplace(device, find_unusable_reason(device)).first;
  return it->second;
}

bool cuda_device_present() { return cuda_unusable_reason(0).empty(); }

const char* cuda_architectures() { return FVR_CUDA_ARCHS_TEXT; }

int current_device() {
  int dev = 0;
  FVR_CUDA_CHECK(cudaGetDevice(&dev));
  return dev;
}

DeviceScope::DeviceScope(int device) {
  if (cudaGetDevice(&previous_) != cudaSuccess) {
    cudaGetLastError();
    previous_ = -1;
  }
  if (previous_ != device) FVR_CUDA_CHECK(cudaSetDevice(device));
  changed_ = previous_ != device;
}

DeviceScope::~DeviceScope() {
  if (changed_ && previous_ >= 0) cudaSetDevice(previous_);
}

std::string cuda_info() {
  int n = 0;
  const std::string problem = find_driver_problem(n);
  if (!problem.empty()) return problem;
  std::ostringstream os;
  for (int dev = 0; dev < n; ++dev) {
    if (dev > 0) os << "; ";
    os << "device " << dev << ": ";
    const std::string& why = cuda_unusable_reason(dev);
    if (!why.empty()) {
      os << why;
      continue;
    }
    try {
      const cuda::DeviceInfo d = cuda::device_info(dev);
      os << d.name << " (compute " << d.cc_major << "." << d.cc_minor << ", " << d.sms << " SMs, "
         << format_bytes(d.total_bytes) << ", " << format_bytes(d.free_bytes) << " free), driver "
         << version_text(d.driver_version) << ", runtime " << version_text(d.runtime_version)
         << ", cuFFT " << d.cufft_version;
    } catch (const Error& e) {
      os << "present but not usable: " << e.what();
    }
  }
  os << "; built for CUDA architectures " << cuda_architectures();
  return os.str();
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
    cudaDeviceProp p{};
    FVR_CUDA_CHECK(cudaGetDeviceProperties(&p, current_device()));
    throw MemoryError(what + " needs " + format_bytes(bytes) + " of device memory but only " +
                      format_bytes(avail) + " is free on the " + p.name + " (device " +
                      std::to_string(current_device()) + ")");
  }
}

void require_device_output(const float* d_out, int device, const char* what) {
  const int owner = cuda::pointer_device(d_out);
  if (owner < 0) throw ArgumentError(std::string(what) + " needs a pointer to device memory");
  if (owner != device)
    throw ArgumentError(std::string(what) + ": the output is memory of CUDA device " +
                        std::to_string(owner) + ", the renderer runs on device " +
                        std::to_string(device));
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

}  // namespace fvr::detail

// ---- the public device API (fvr/cuda.hpp) ---------------------------------------------------

namespace fvr::cuda {

using detail::DeviceScope;

int device_count() {
  int n = 0;
  detail::find_driver_problem(n);
  return n;
}

std::string unusable_reason(int device) { return detail::cuda_unusable_reason(device); }

DeviceInfo device_info(int device) {
  detail::require_usable(device);
  DeviceScope on(device);
  DeviceInfo info;
  info.index = device;
  cudaDeviceProp p{};
  FVR_CUDA_CHECK(cudaGetDeviceProperties(&p, device));
  info.name = p.name;
  info.sms = p.multiProcessorCount;
  info.cc_major = p.major;
  info.cc_minor = p.minor;
  info.l2_bytes = static_cast<std::size_t>(p.l2CacheSize);
  int clock = 0, bus = 0;
  cudaDeviceGetAttribute(&clock, cudaDevAttrMemoryClockRate, device);
  cudaDeviceGetAttribute(&bus, cudaDevAttrGlobalMemoryBusWidth, device);
  info.memory_clock_khz = clock;
  info.bus_width_bits = bus;
  FVR_CUDA_CHECK(cudaMemGetInfo(&info.free_bytes, &info.total_bytes));
  FVR_CUDA_CHECK(cudaDriverGetVersion(&info.driver_version));
  FVR_CUDA_CHECK(cudaRuntimeGetVersion(&info.runtime_version));
  FVR_CUFFT_CHECK(cufftGetVersion(&info.cufft_version));
  return info;
}

std::size_t available_memory(int device) {
  detail::require_usable(device);
  DeviceScope on(device);
  return detail::available_device_memory();
}

int pointer_device(const void* p) {
  if (p == nullptr) return -1;  // without a driver or a device the query below fails: -1 too
  cudaPointerAttributes attr{};
  if (cudaPointerGetAttributes(&attr, p) != cudaSuccess) {
    (void)cudaGetLastError();  // an unknown pointer is an answer, not an error
    return -1;
  }
  if (attr.type == cudaMemoryTypeDevice || attr.type == cudaMemoryTypeManaged) return attr.device;
  return -1;
}

void synchronize(DeviceStream stream) {
  FVR_CUDA_CHECK(cudaStreamSynchronize(reinterpret_cast<cudaStream_t>(stream)));
}

DeviceBuffer::DeviceBuffer(std::size_t count, int device) : count_(count), device_(device) {
  detail::require_usable(device);
  if (count == 0) return;
  DeviceScope on(device);
  void* p = nullptr;
  cudaError_t e = cudaMalloc(&p, count * sizeof(float));
  if (e != cudaSuccess) {
    cudaGetLastError();
    detail::throw_alloc_error(e, count * sizeof(float), "device images");
  }
  ptr_ = static_cast<float*>(p);
}

DeviceBuffer::~DeviceBuffer() {
  if (!ptr_) return;
  DeviceScope on(device_);
  cudaFree(ptr_);
}

void DeviceBuffer::copy_to_host(std::span<float> out) const {
  if (out.size() != count_)
    throw ArgumentError("copy_to_host: " + std::to_string(out.size()) + " floats given, " +
                        std::to_string(count_) + " held");
  if (!count_) return;
  DeviceScope on(device_);
  FVR_CUDA_CHECK(cudaMemcpy(out.data(), ptr_, count_ * sizeof(float), cudaMemcpyDeviceToHost));
}

void DeviceBuffer::poison() {
  if (!count_) return;
  DeviceScope on(device_);
  FVR_CUDA_CHECK(cudaMemset(ptr_, 0xff, count_ * sizeof(float)));  // all ones: NaN
}

}  // namespace fvr::cuda
