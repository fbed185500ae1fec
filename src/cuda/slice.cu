// Per-view kernels: the filtered central slice over the half plane (math::slice_sample_n, with
// the filter kind and tap count fixed at compile time so the weights stay in registers) and the
// crop of the inverse-FFT image to the detector. The weights are evaluated directly here
// (kernel_weight); the CPU's tap polynomials (KernelPolynomials) are not yet measured on a GPU.
#include <algorithm>

#include "cuda/cuda_check.cuh"
#include "cuda/kernels.cuh"

namespace fvr::detail {

namespace {

constexpr int kSliceThreads = 256;
constexpr int kCropBlockX = 32, kCropBlockY = 8;

// One thread per slice sample; blockIdx.z is the view. 2D blocks keep a warp's samples close
// together in the spectrum, so neighbouring threads share cache lines. The parameter list is
// relied on by launch_slice() and update_slice_node().
template <FilterKind kKind, int kTaps, bool kBricked>
__global__ void __launch_bounds__(kSliceThreads)
    slice_kernel(SliceArgs a, math::SliceGeometry g, const math::SliceGeometry* geoms) {
  const int p = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x);
  const int q = static_cast<int>(blockIdx.y * blockDim.y + threadIdx.y);
  const int view = static_cast<int>(blockIdx.z);
  if (p >= a.hu || q >= a.mv) return;
  const math::SliceGeometry G = geoms ? geoms[view] : g;
  FilterParams f = a.filter;
  f.kind = kKind;  // a constant: kernel_weight's switch folds away
  if (kTaps > 0) f.taps = kTaps;
  const int qc = q < a.mv / 2 ? q : q - a.mv;
  const math::cf32 v = math::slice_sample_n<kTaps, kBricked>(a.spec, a.layout, f, G, p, qc);
  a.out[static_cast<std::size_t>(view) * a.out_stride + static_cast<std::size_t>(q) * a.hu + p] = v;
}

__global__ void crop_kernel(CropArgs a) {
  const int x = static_cast<int>(blockIdx.x * blockDim.x + threadIdx.x);
  const int y = static_cast<int>(blockIdx.y * blockDim.y + threadIdx.y);
  const std::size_t view = blockIdx.z;
  if (x >= a.w || y >= a.h) return;
  const float* img = a.image + view * a.image_stride;
  a.out[view * a.out_stride + static_cast<std::size_t>(y) * a.w + x] =
      img[static_cast<std::size_t>(__ldg(a.rows + y)) * a.mu + __ldg(a.cols + x)];
}

template <FilterKind kKind, int kTaps>
const void* fn(bool bricked) {
  return bricked ? reinterpret_cast<const void*>(&slice_kernel<kKind, kTaps, true>)
                 : reinterpret_cast<const void*>(&slice_kernel<kKind, kTaps, false>);
}

// The re-layout: one block per group of 4 rows, staged through shared memory.
__global__ void brick_kernel(math::cf32* spec, int row_elems) {
  extern __shared__ float2 stage[];
  const int n = 4 * row_elems;
  math::cf32* g = spec + static_cast<std::size_t>(blockIdx.x) * n;
  for (int i = static_cast<int>(threadIdx.x); i < n; i += static_cast<int>(blockDim.x)) {
    const math::cf32 v = g[i];
    stage[i] = make_float2(v.re, v.im);
  }
  __syncthreads();
  // Element i of the bricked group: brick i / 8, row (i % 8) / 2, x 2 (i / 8) + i % 2.
  for (int i = static_cast<int>(threadIdx.x); i < n; i += static_cast<int>(blockDim.x)) {
    const int row = (i & 7) >> 1, x = ((i >> 3) << 1) | (i & 1);
    const float2 v = stage[row * row_elems + x];
    g[i] = math::cf32{v.x, v.y};
  }
}

dim3 slice_block(const SliceArgs& a) {
  const int bx = std::clamp(a.block_x, 1, kSliceThreads);
  return dim3(static_cast<unsigned>(bx), static_cast<unsigned>(kSliceThreads / bx));
}

dim3 slice_grid(const SliceArgs& a, int views) {
  const dim3 b = slice_block(a);
  return dim3(static_cast<unsigned>((a.hu + b.x - 1) / b.x),
              static_cast<unsigned>((a.mv + b.y - 1) / b.y), static_cast<unsigned>(views));
}

dim3 crop_grid(const CropArgs& a, int views) {
  return dim3(static_cast<unsigned>((a.w + kCropBlockX - 1) / kCropBlockX),
              static_cast<unsigned>((a.h + kCropBlockY - 1) / kCropBlockY),
              static_cast<unsigned>(views));
}

}  // namespace

// Fixed tap counts for the default widths and the common Kaiser-Bessel / sinc widths; other
// widths use the run-time tap count (weights in local memory: correct, slower).
const void* slice_kernel_function(const FilterParams& f, bool b) {
  switch (f.kind) {
    case FilterKind::nearest:
      return fn<FilterKind::nearest, 1>(b);
    case FilterKind::trilinear:
      return fn<FilterKind::trilinear, 2>(b);
    case FilterKind::cubic:
      return fn<FilterKind::cubic, 4>(b);
    case FilterKind::hamming_sinc:
      if (f.taps == 5) return fn<FilterKind::hamming_sinc, 5>(b);
      if (f.taps == 7) return fn<FilterKind::hamming_sinc, 7>(b);
      return fn<FilterKind::hamming_sinc, 0>(b);
    case FilterKind::kaiser_bessel:
      if (f.taps == 4) return fn<FilterKind::kaiser_bessel, 4>(b);
      if (f.taps == 5) return fn<FilterKind::kaiser_bessel, 5>(b);  // the default filter
      if (f.taps == 6) return fn<FilterKind::kaiser_bessel, 6>(b);
      if (f.taps == 8) return fn<FilterKind::kaiser_bessel, 8>(b);
      return fn<FilterKind::kaiser_bessel, 0>(b);
  }
  return fn<FilterKind::kaiser_bessel, 0>(b);
}

void launch_brick(math::cf32* spec, std::size_t groups, int row_elems, cudaStream_t s) {
  const std::size_t smem = 4 * static_cast<std::size_t>(row_elems) * sizeof(float2);
  FVR_CUDA_CHECK(cudaFuncSetAttribute(reinterpret_cast<const void*>(&brick_kernel),
                                      cudaFuncAttributeMaxDynamicSharedMemorySize,
                                      static_cast<int>(smem)));
  brick_kernel<<<static_cast<unsigned>(groups), 256, smem, s>>>(spec, row_elems);
  FVR_CUDA_CHECK_LAUNCH("brick_kernel");
}

const void* crop_kernel_function() { return reinterpret_cast<const void*>(&crop_kernel); }

void launch_slice(const SliceArgs& a, const math::SliceGeometry& g,
                  const math::SliceGeometry* geoms, int views, cudaStream_t s) {
  SliceArgs args = a;
  math::SliceGeometry geom = g;
  const math::SliceGeometry* ptr = geoms;
  void* params[] = {&args, &geom, &ptr};
  FVR_CUDA_CHECK(cudaLaunchKernel(slice_kernel_function(a.filter, a.bricked), slice_grid(a, views),
                                  slice_block(a), params, 0, s));
  FVR_CUDA_CHECK_LAUNCH("slice_kernel");
}

void launch_crop(const CropArgs& a, int views, cudaStream_t s) {
  CropArgs args = a;
  void* params[] = {&args};
  FVR_CUDA_CHECK(cudaLaunchKernel(crop_kernel_function(), crop_grid(a, views),
                                  dim3(kCropBlockX, kCropBlockY), params, 0, s));
  FVR_CUDA_CHECK_LAUNCH("crop_kernel");
}

// The kernel-node parameters of a single-view slice / crop, handed to `use` while the argument
// copies they point to are alive (the graph API copies them at the call).
template <class Use>
void with_slice_params(const SliceArgs& a, const math::SliceGeometry& g, Use&& use) {
  SliceArgs args = a;
  math::SliceGeometry geom = g;
  const math::SliceGeometry* ptr = nullptr;
  void* params[] = {&args, &geom, &ptr};
  cudaKernelNodeParams p{};
  p.func = const_cast<void*>(slice_kernel_function(a.filter, a.bricked));
  p.gridDim = slice_grid(a, 1);
  p.blockDim = slice_block(a);
  p.sharedMemBytes = 0;
  p.kernelParams = params;
  use(p);
}

template <class Use>
void with_crop_params(const CropArgs& a, Use&& use) {
  CropArgs args = a;
  void* params[] = {&args};
  cudaKernelNodeParams p{};
  p.func = const_cast<void*>(crop_kernel_function());
  p.gridDim = crop_grid(a, 1);
  p.blockDim = dim3(kCropBlockX, kCropBlockY);
  p.sharedMemBytes = 0;
  p.kernelParams = params;
  use(p);
}

cudaGraphNode_t add_slice_node(cudaGraph_t graph, cudaGraphNode_t dep, const SliceArgs& a,
                               const math::SliceGeometry& g) {
  cudaGraphNode_t node = nullptr;
  with_slice_params(a, g, [&](const cudaKernelNodeParams& p) {
    FVR_CUDA_CHECK(cudaGraphAddKernelNode(&node, graph, dep ? &dep : nullptr, dep ? 1 : 0, &p));
  });
  return node;
}

cudaGraphNode_t add_crop_node(cudaGraph_t graph, cudaGraphNode_t dep, const CropArgs& a) {
  cudaGraphNode_t node = nullptr;
  with_crop_params(a, [&](const cudaKernelNodeParams& p) {
    FVR_CUDA_CHECK(cudaGraphAddKernelNode(&node, graph, dep ? &dep : nullptr, dep ? 1 : 0, &p));
  });
  return node;
}

void update_slice_node(cudaGraphExec_t exec, cudaGraphNode_t node, const SliceArgs& a,
                       const math::SliceGeometry& g) {
  with_slice_params(a, g, [&](const cudaKernelNodeParams& p) {
    FVR_CUDA_CHECK(cudaGraphExecKernelNodeSetParams(exec, node, &p));
  });
}

void update_crop_node(cudaGraphExec_t exec, cudaGraphNode_t node, const CropArgs& a) {
  with_crop_params(a, [&](const cudaKernelNodeParams& p) {
    FVR_CUDA_CHECK(cudaGraphExecKernelNodeSetParams(exec, node, &p));
  });
}

}  // namespace fvr::detail
