// The CUDA Fourier renderer's sizes and device memory, from the plan alone: what
// fvr::plan_memory() and fvr::cuda::plan_fourier_memory() report before anything is allocated,
// and what the renderer checks against the free memory before it allocates.
#include <algorithm>
#include <string>

#include "common/sysmem.hpp"
#include "core/backends.hpp"
#include "cuda/cuda_check.cuh"
#include "cuda/cuda_renderers.hpp"
#include "cuda/fourier_internal.cuh"
#include "fvr/error.hpp"

namespace fvr::detail {

namespace {
// Largest group of 4 rows the re-layout stages in shared memory (H100: 227 KiB per block).
constexpr std::size_t kMaxBrickStage = std::size_t{200} << 10;
}  // namespace

Sizes make_sizes(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt) {
  const SpectrumOrder order = opt.spectrum_order;
  Sizes s;
  s.plan = make_fourier_plan(dims, spacing, opt);
  s.layout = s.plan.layout();
  s.nx = static_cast<int>(dims[0]);
  s.ny = static_cast<int>(dims[1]);
  s.nz = static_cast<int>(dims[2]);
  s.px = s.layout.px;
  s.py = s.layout.py;
  s.pz = s.layout.pz;
  s.hx = s.layout.hx;
  s.rx = s.hx;
  if (order != SpectrumOrder::linear && s.py % 4 == 0) {
    const int rx = (s.hx + 1) / 2 * 2;  // bricks pair the elements of a row
    if (4 * static_cast<std::size_t>(rx) * sizeof(math::cf32) <= kMaxBrickStage) {
      s.bricked = true;
      s.rx = rx;
    }
  }
  s.layout.rx = s.rx;
  s.row = 2 * s.rx;
  s.ox = math::origin_mod(s.plan.origin[0], s.px);
  s.oy = math::origin_mod(s.plan.origin[1], s.py);
  s.oz = math::origin_mod(s.plan.origin[2], s.pz);
  s.mu = s.plan.mu;
  s.mv = s.plan.mv;
  s.hu = s.mu / 2 + 1;
  s.w = s.plan.detector.width;
  s.h = s.plan.detector.height;
  s.spectrum_floats = static_cast<std::size_t>(s.row) * s.py * s.pz;
  s.slice_elems = static_cast<std::size_t>(s.hu) * s.mv;
  s.image_floats = static_cast<std::size_t>(s.mu) * s.mv;
  s.out_floats = static_cast<std::size_t>(s.w) * s.h;
  return s;
}

// About 512 MiB of slices and FFT images a chunk (bench/GPU_NOTES.md: larger chunks gain a few
// per cent at 128^3 and 256^3).
int default_batch_views(const Sizes& s) {
  const std::size_t per_view = s.slice_elems * sizeof(math::cf32) + s.image_floats * sizeof(float);
  const std::size_t target = std::size_t{512} << 20;
  return static_cast<int>(std::clamp<std::size_t>(target / per_view, 8, 1024));
}

cuda::DeviceMemoryPlan memory_for(const Sizes& s, int batch, std::size_t prepare_work,
                                  std::size_t view_work, int chunks, bool half) {
  cuda::DeviceMemoryPlan m;
  if (half && s.bricked) m.half = s.spectrum_floats / 2 * 4;  // 4 bytes an element
  m.column_chunks = chunks;
  m.volume = static_cast<std::size_t>(s.nx) * s.ny * s.nz * sizeof(float);
  m.spectrum = s.spectrum_floats * sizeof(float);
  m.tables = static_cast<std::size_t>(s.nx + s.ny + s.nz + s.w + s.h) * 4 +
             static_cast<std::size_t>(batch) * sizeof(math::SliceGeometry);
  m.prepare_work = prepare_work;
  m.view = s.slice_elems * sizeof(math::cf32) + s.image_floats * sizeof(float) +
           s.out_floats * sizeof(float);
  m.batch_views = batch;
  m.batch = static_cast<std::size_t>(batch) *
            (s.slice_elems * sizeof(math::cf32) + s.image_floats * sizeof(float) +
             2 * s.out_floats * sizeof(float));
  m.view_work = view_work;
  return m;
}

std::string dims_text(const Dims3& d) {
  return std::to_string(d[0]) + "x" + std::to_string(d[1]) + "x" + std::to_string(d[2]);
}

}  // namespace fvr::detail

namespace fvr::cuda {

DeviceMemoryPlan plan_fourier_memory(const Dims3& dims, const Vec3& spacing,
                                     const RenderOptions& opt, const Tuning& tuning) {
  using namespace detail;
  validate(opt);
  Sizes s = make_sizes(dims, spacing, opt);
  const int batch = tuning.batch_views > 0 ? tuning.batch_views : default_batch_views(s);
  std::size_t prepare_work = 0, view_work = 0;
  int chunks = 1;
  if (cuda_unusable_reason(opt.device).empty()) {
    try {
      DeviceScope on(opt.device);
      PreparePlans pp = make_prepare_plans(s, tuning.prepare, false, forward_work_cap(s));
      prepare_work = pp.work;
      chunks = column_chunks(pp);
      for (int b : {1, batch}) {
        CufftPlan p;
        view_work = std::max(view_work, fft_plan(p.get(), view_shape(s, b), false));
      }
    } catch (const Error&) {
      // cuFFT declines to size plans this large: report the buffers alone (the renderer
      // itself checks the exact sizes before allocating).
    }
  }
  return memory_for(s, batch, prepare_work, view_work, chunks, tuning.half_spectrum);
}

}  // namespace fvr::cuda

namespace fvr::detail {

MemoryPlan plan_memory_cuda(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt) {
  MemoryPlan m;
  if (opt.method == Method::raycast) {
    Volume shape;
    shape.dims = dims;
    shape.spacing = spacing;
    Detector d = resolve_detector(opt.detector, shape);
    m.volume_bytes = static_cast<std::size_t>(dims[0] * dims[1] * dims[2]) * sizeof(float);
    m.per_view_bytes = static_cast<std::size_t>(d.width) * d.height * sizeof(float);
    m.total_bytes = m.volume_bytes + m.per_view_bytes;
    return m;
  }
  const cuda::DeviceMemoryPlan c = cuda::plan_fourier_memory(dims, spacing, opt);
  FourierPlan plan = make_fourier_plan(dims, spacing, opt);
  m.padded = plan.padded;
  m.fft_width = plan.mu;
  m.fft_height = plan.mv;
  m.volume_bytes = c.volume;
  m.spectrum_bytes = c.spectrum;
  m.per_view_bytes = c.view;
  m.total_bytes = c.peak();
  m.stages = {
      {"upload: the volume (freed before the FFT)", c.volume},
      {"padded volume / spectrum", c.spectrum},
      {"weight and crop tables", c.tables},
      {"forward FFT work area" + std::string(c.prepare_work ? "" : " (no device to ask)") +
           (c.column_chunks > 1 ? ", columns in " + std::to_string(c.column_chunks) + " chunks"
                                : ""),
       c.prepare_work},
      {"one view: slice + FFT image + crop", c.view},
      {"batch chunk of " + std::to_string(c.batch_views) + " views", c.batch},
      {"inverse FFT work area", c.view_work},
      {"peak while preparing", c.prepare_peak()},
      {"peak while rendering", c.render_peak()}};
  return m;
}

}  // namespace fvr::detail
