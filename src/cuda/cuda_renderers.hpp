#pragma once
// The CUDA renderers' entry points beyond fvr::Renderer: output straight into device memory,
// the device memory of each stage, and knobs for benchmarks. No CUDA types appear here, so
// tests, benchmarks and later Python or viewer code include it without the CUDA headers.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "fvr/renderer.hpp"

namespace fvr::detail {

/// Device memory of the CUDA Fourier renderer, per stage, in bytes.
struct CudaMemoryPlan {
  std::size_t volume = 0;        ///< the uploaded volume (freed before the forward FFT)
  std::size_t spectrum = 0;      ///< padded volume / half spectrum, transformed in place
  std::size_t tables = 0;        ///< weight and crop tables, view geometry
  std::size_t prepare_work = 0;  ///< cuFFT work area of the forward transform
  std::size_t view = 0;          ///< one view: slice, inverse-FFT image, cropped image
  int batch_views = 0;           ///< views per batch chunk
  std::size_t batch = 0;         ///< one chunk's slices and images (two image chunks)
  std::size_t view_work = 0;     ///< cuFFT work area of the single and batched inverse FFTs
  std::size_t half = 0;          ///< the fp16 copy of the spectrum (tuning.half_spectrum)
  int column_chunks = 1;         ///< forward passes over the columns split this many ways
  // The volume is freed once the padded volume is written, before the FFT needs its work area.
  std::size_t prepare_peak() const {
    return spectrum + tables + (volume > prepare_work ? volume : prepare_work);
  }
  std::size_t render_peak() const {
    return spectrum + half + tables + view + batch + view_work;
  }
  std::size_t peak() const {
    return prepare_peak() > render_peak() ? prepare_peak() : render_peak();
  }
};

/// How the forward 3D FFT is done.
enum class PrepareMode {
  skip_zeros,  ///< batched 2D r2c over (y, x) of the planes that hold data, then c2c along z
               ///< of every column (both in chunks where memory is short); the default,
               ///< faster than plain_3d at every size measured (H100, 2026-12-13: 0.13 vs
               ///< 0.20 ms at N = 128, 0.94 vs 1.50 at 256, 7.2 vs 12.5 at 512, 79 vs 156
               ///< at 1024; bench/GPU_NOTES.md run 5)
  plain_3d,    ///< one cuFFT 3D real-to-complex plan over the whole padded volume
};

struct FourierCudaTuning {
  PrepareMode prepare = PrepareMode::skip_zeros;
  int batch_views = 0;     ///< views per batch chunk; 0: chosen from the image size
  /// Slice kernel blocks: this many threads along u, 256 in all. 16 x 16 measured best or
  /// equal for trilinear, kb:5 and kb:6 at 512^3 (H200, bench/GPU_NOTES.md run 8: kb:5 66.6 ->
  /// 62.4 us per view against 32 x 8; 8 ties, 64 and 128 are 5-60% slower).
  int slice_block_x = 16;
  /// Wide filters in the bricked order: one 8-byte load per tap (the reference kernel) instead
  /// of 16-byte pairs (the default; bench/GPU_NOTES.md run 7).
  bool per_tap_loads = false;
  /// Evaluate the filter kernel per tap (kernel_weight) instead of its tap polynomials.
  bool direct_weights = false;
  /// One view to pageable host memory (render()): 0, one direct cudaMemcpy into the
  /// destination (the default, the path the GPU runs so far tested); n > 0, through the
  /// page-locked staging image in n bands, the host copying one out while the next is in
  /// flight. The parts measured (H200, bench/GPU_NOTES.md run 8) put the staged copy of a 512^2
  /// image at ~26 + 28 us against 129 us direct; the staged path itself awaits a GPU run
  /// (test_cuda HostCopyPathsAgree, the bench's "to pageable host memory" section).
  int host_bands = 0;
  /// The wide filters' paired loads read an fp16 copy of the bricked spectrum (half the bytes
  /// per tap, 1.5x the spectrum's memory), scaled so that no value can overflow (the bound
  /// sum |padded volume| on every |F(k)|); an experiment for issue 10's slice cost, measured
  /// in bench/GPU_NOTES.md (speed and error). Ignored where the spectrum stays linear.
  bool half_spectrum = false;
};

/// The memory plan without allocating anything (cuFFT work sizes are asked of cuFFT where a
/// device is present, else left at 0).
CudaMemoryPlan plan_fourier_cuda_memory(const Dims3& dims, const Vec3& spacing,
                                        const RenderOptions& opt,
                                        const FourierCudaTuning& tuning = {});

/// Fourier volume rendering on the GPU. Preparation (upload, pad + compensate + flip, forward
/// FFT) runs in the constructor; views run as a captured graph (one view) or in batched chunks.
class FourierCuda final : public Renderer {
 public:
  FourierCuda(const Volume& v, const RenderOptions& opt, const FourierCudaTuning& tuning = {});
  ~FourierCuda() override;
  using Renderer::render;  // the Image-returning conveniences
  using Renderer::render_batch;

  const Detector& detector() const override;
  void render(const Mat3& r, std::span<float> out) override;
  void render_batch(std::span<const Mat3> views, std::span<float> out) override;
  StageTimes times() const override;
  MemoryPlan memory() const override;
  std::string description() const override;

  bool renders_to_device() const override { return true; }
  /// One view replays the graph; more run in batched chunks.
  void render_device(std::span<const Mat3> views, float* d_out) override;
  const CudaMemoryPlan& device_memory() const;
  int batch_views() const;
  /// Device time of the last single view (graph launch to completion, events on the stream), ms.
  double last_view_device_ms() const;
  /// The forward transform's mode, passes and device times, e.g. "skip_zeros: x 1.6 ms, ...".
  std::string prepare_report() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// The spatial-domain ray sum on the GPU (the volume in a 3D texture, point sampled; the
/// trilinear weights computed in fp32 by math::ray_sum).
class RaycastCuda final : public Renderer {
 public:
  RaycastCuda(const Volume& v, const RenderOptions& opt);
  ~RaycastCuda() override;
  using Renderer::render;

  const Detector& detector() const override;
  void render(const Mat3& r, std::span<float> out) override;
  StageTimes times() const override;
  MemoryPlan memory() const override;
  std::string description() const override;

  bool renders_to_device() const override { return true; }
  void render_device(std::span<const Mat3> views, float* d_out) override;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// Device floats for code without the CUDA headers (tests, benchmarks).
class DeviceFloats {
 public:
  explicit DeviceFloats(std::size_t count);
  ~DeviceFloats();
  DeviceFloats(const DeviceFloats&) = delete;
  DeviceFloats& operator=(const DeviceFloats&) = delete;
  float* data() const { return ptr_; }
  std::size_t size() const { return count_; }
  void copy_to_host(std::span<float> out) const;
  /// Fills with NaN, so that an element nothing wrote shows up.
  void poison();

 private:
  float* ptr_ = nullptr;
  std::size_t count_ = 0;
};

/// Device 0 as the CUDA runtime sees it.
struct CudaDeviceInfo {
  std::string name;
  int sms = 0, cc_major = 0, cc_minor = 0;
  std::size_t total_bytes = 0, free_bytes = 0, l2_bytes = 0;
  double memory_clock_khz = 0;
  int bus_width_bits = 0;
  int driver_version = 0, runtime_version = 0, cufft_version = 0;
};
CudaDeviceInfo cuda_device_info();

/// Whether `p` points to device (or managed) memory that kernels of the current device can write.
bool is_device_pointer(const void* p);
/// Waits until the work queued on `stream` (a cudaStream_t as an integer; 0: the legacy default
/// stream) is done, so that data another library produced there can be read (CUDA array
/// interface, DLPack).
void synchronize_stream(std::uintptr_t stream);

/// Free device memory, lowered by FVR_DEVICE_MEMORY_LIMIT (bytes) when set (for tests).
std::size_t available_device_memory();

/// The device-to-device copy rate in GB/s, counting bytes read plus bytes written (the memory
/// ceiling the benchmarks compare against): the median of `repeats` copies of `bytes`.
double measure_copy_bandwidth(std::size_t bytes, int repeats = 10);

/// The median device time, in microseconds, of one out-of-place cuFFT C2R of mv rows by mu
/// columns (what a view's inverse FFT of that size costs alone, between two events).
double measure_c2r_us(int mu, int mv, int repeats = 50);

/// The parts of a device-to-host image copy, median wall microseconds for `bytes`: into
/// pageable memory (what a plain cudaMemcpy to a std::vector or NumPy array does), into
/// page-locked memory, and a host memcpy from page-locked to pageable memory.
struct HostCopyTimes {
  double pageable_us = 0, pinned_us = 0, host_memcpy_us = 0;
  int pageable_type = -1;  ///< cudaPointerGetAttributes' memory type of the pageable buffer
  bool pageable_locked = false;  ///< whether cudaHostGetFlags accepts it (it should not)
};
HostCopyTimes measure_host_copies(std::size_t bytes, int repeats = 50);

}  // namespace fvr::detail
