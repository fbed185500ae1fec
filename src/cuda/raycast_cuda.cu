// The CUDA ray sum: math::ray_sum per detector pixel, the volume in a 3D texture read with point
// sampling (its block-linear layout keeps the 8 taps of a sample in few cache lines), the
// trilinear weights computed in fp32 exactly as on the CPU.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "common/raycast_math.hpp"
#include "common/sysmem.hpp"
#include "core/backends.hpp"
#include "cuda/cuda_check.cuh"
#include "cuda/cuda_raii.cuh"
#include "cuda/cuda_renderers.hpp"
#include "cuda/kernels.cuh"
#include "fvr/error.hpp"

namespace fvr::detail {

namespace {

constexpr int kRayBlock = 16;

__global__ void __launch_bounds__(kRayBlock* kRayBlock)
    raycast_kernel(cudaTextureObject_t tex, math::RayGeometry g, int w, int h, float* out) {
  const int a = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x);
  const int b = static_cast<int>(blockIdx.y * blockDim.y + threadIdx.y);
  if (a >= w || b >= h) return;
  // Texel (i, j, k) is centred at (i + 0.5, j + 0.5, k + 0.5) in unnormalised coordinates.
  auto at = [tex](int i, int j, int k) {
    return tex3D<float>(tex, static_cast<float>(i) + 0.5f, static_cast<float>(j) + 0.5f,
                        static_cast<float>(k) + 0.5f);
  };
  out[static_cast<std::size_t>(b) * w + a] = math::ray_sum(at, g, a, b);
}

using Clock = std::chrono::steady_clock;

}  // namespace

void launch_raycast(cudaTextureObject_t tex, const math::RayGeometry& g, int w, int h, float* out,
                    cudaStream_t s) {
  dim3 grid(static_cast<unsigned>((w + kRayBlock - 1) / kRayBlock),
            static_cast<unsigned>((h + kRayBlock - 1) / kRayBlock));
  raycast_kernel<<<grid, dim3(kRayBlock, kRayBlock), 0, s>>>(tex, g, w, h, out);
  FVR_CUDA_CHECK_LAUNCH("raycast_kernel");
}

struct RaycastCuda::Impl {
  int device = 0;  // current (DeviceScope) while the renderer's resources are made and used
  Dims3 dims{};
  Vec3 spacing{}, centre{};
  Detector det{};
  double step = 0;
  Stream stream;
  Texture3D volume;
  DeviceBuffer<float> out1;
  Event e0, e1;
  Event caller_ready{cudaEventDisableTiming}, views_done{cudaEventDisableTiming};
  StageTimes times{};
  MemoryPlan mem{};
  std::string description;

  void run(const Mat3& r, float* d_out) {
    validate_rotation(r);
    const math::RayGeometry g = math::make_ray_geometry(r, dims, spacing, centre, det, step);
    e0.record(stream.get());
    launch_raycast(volume.texture(), g, det.width, det.height, d_out, stream.get());
    e1.record(stream.get());
  }
};

RaycastCuda::RaycastCuda(const Volume& v, const RenderOptions& opt) {
  DeviceScope on(opt.device);
  impl_ = std::make_unique<Impl>();  // its stream and events belong to opt.device
  Impl& m = *impl_;
  m.device = opt.device;
  m.dims = v.dims;
  m.spacing = v.spacing;
  m.det = resolve_detector(opt.detector, v);
  if (!(opt.ray_step > 0) || !std::isfinite(opt.ray_step) || opt.ray_step > 4)
    throw ArgumentError("ray step must be in (0, 4] voxels, got " + std::to_string(opt.ray_step));
  m.centre = opt.centre ? *opt.centre : default_centre_index(v.dims);
  for (double c : m.centre)
    if (!std::isfinite(c)) throw ArgumentError("rotation centre must be finite");
  m.step = opt.ray_step * std::min({v.spacing[0], v.spacing[1], v.spacing[2]});

  cudaDeviceProp p{};
  FVR_CUDA_CHECK(cudaGetDeviceProperties(&p, m.device));
  if (v.dims[0] > p.maxTexture3D[0] || v.dims[1] > p.maxTexture3D[1] ||
      v.dims[2] > p.maxTexture3D[2])
    throw ArgumentError("the CUDA ray sum holds the volume in a 3D texture, at most " +
                        std::to_string(p.maxTexture3D[0]) + " x " +
                        std::to_string(p.maxTexture3D[1]) + " x " +
                        std::to_string(p.maxTexture3D[2]) + " voxels on this GPU");
  m.mem.volume_bytes = v.data.size() * sizeof(float);
  m.mem.per_view_bytes = static_cast<std::size_t>(m.det.width) * m.det.height * sizeof(float);
  m.mem.total_bytes = m.mem.volume_bytes + m.mem.per_view_bytes;
  require_device_memory(m.mem.total_bytes + (std::size_t{16} << 20),
                        "the CUDA ray sum of " + std::to_string(v.dims[0]) + "x" +
                            std::to_string(v.dims[1]) + "x" + std::to_string(v.dims[2]) +
                            " voxels");

  const auto t0 = Clock::now();
  const int nx = static_cast<int>(v.dims[0]), ny = static_cast<int>(v.dims[1]),
            nz = static_cast<int>(v.dims[2]);
  m.volume.create(nx, ny, nz, "the volume texture");
  cudaMemcpy3DParms copy{};
  copy.srcPtr = make_cudaPitchedPtr(const_cast<float*>(v.data.data()), nx * sizeof(float),
                                    static_cast<std::size_t>(nx), static_cast<std::size_t>(ny));
  copy.dstArray = m.volume.array();
  copy.extent = make_cudaExtent(static_cast<std::size_t>(nx), static_cast<std::size_t>(ny),
                                static_cast<std::size_t>(nz));
  copy.kind = cudaMemcpyHostToDevice;
  FVR_CUDA_CHECK(cudaMemcpy3DAsync(&copy, m.stream.get()));
  m.stream.synchronize();
  m.times.upload_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  m.out1.allocate(static_cast<std::size_t>(m.det.width) * m.det.height, "the image");

  std::ostringstream os;
  os << "raycast/cuda step " << opt.ray_step << " (" << nx << "x" << ny << "x" << nz << ", "
     << p.name << (m.device ? " device " + std::to_string(m.device) : "") << ")";
  m.description = os.str();
}

RaycastCuda::~RaycastCuda() {
  try {
    DeviceScope on(impl_->device);
    impl_.reset();  // the texture, buffers and stream go on the renderer's device
  } catch (...) {
    // The device cannot be made current (the context is gone): release what can be released.
  }
}

const Detector& RaycastCuda::detector() const { return impl_->det; }
StageTimes RaycastCuda::times() const { return impl_->times; }
MemoryPlan RaycastCuda::memory() const { return impl_->mem; }
std::string RaycastCuda::description() const { return impl_->description; }

void RaycastCuda::render(const Mat3& r, std::span<float> out) {
  check_output(1, out);
  Impl& m = *impl_;
  DeviceScope on(m.device);
  const auto t0 = Clock::now();
  m.run(r, m.out1.get());
  FVR_CUDA_CHECK(cudaMemcpyAsync(out.data(), m.out1.get(), out.size() * sizeof(float),
                                 cudaMemcpyDeviceToHost, m.stream.get()));
  m.stream.synchronize();
  m.times.slice_ms = elapsed_ms(m.e0, m.e1);  // the ray kernel
  m.times.total_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

void RaycastCuda::render_device(std::span<const Mat3> views, float* d_out) {
  Impl& m = *impl_;
  if (views.empty()) return;
  for (const Mat3& r : views) validate_rotation(r);
  DeviceScope on(m.device);
  require_device_output(d_out, m.device, "render_device");
  const auto t0 = Clock::now();
  const std::size_t n = static_cast<std::size_t>(m.det.width) * m.det.height;
  for (std::size_t i = 0; i < views.size(); ++i) m.run(views[i], d_out + i * n);
  m.stream.synchronize();
  m.times.slice_ms = elapsed_ms(m.e0, m.e1);
  m.times.total_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

void RaycastCuda::render_device_async(std::span<const Mat3> views, float* d_out,
                                      DeviceStream stream) {
  Impl& m = *impl_;
  if (views.empty()) return;
  for (const Mat3& r : views) validate_rotation(r);  // before anything is queued
  DeviceScope on(m.device);
  require_device_output(d_out, m.device, "render_device_async");
  cudaStream_t caller = reinterpret_cast<cudaStream_t>(stream);
  m.caller_ready.record(caller);
  FVR_CUDA_CHECK(cudaStreamWaitEvent(m.stream.get(), m.caller_ready.get(), 0));
  const std::size_t n = static_cast<std::size_t>(m.det.width) * m.det.height;
  for (std::size_t i = 0; i < views.size(); ++i) m.run(views[i], d_out + i * n);
  m.views_done.record(m.stream.get());
  FVR_CUDA_CHECK(cudaStreamWaitEvent(caller, m.views_done.get(), 0));
}

std::unique_ptr<Renderer> make_raycast_cuda(const Volume& v, const RenderOptions& opt) {
  return std::make_unique<RaycastCuda>(v, opt);
}

}  // namespace fvr::detail
