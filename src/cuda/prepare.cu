// Preparation: the one fused pass that turns the uploaded volume into the padded, compensated,
// sign-flipped, wrap-placed real array the forward FFT transforms in place. Every written
// element is written exactly once, with the same products (in the same order) as the CPU.
#include <algorithm>

#include "common/pad_math.hpp"
#include "cuda/cuda_check.cuh"
#include "cuda/kernels.cuh"

namespace fvr::detail {

namespace {

// One block per padded row (blockIdx.x = padded y, blockIdx.y = padded z or source plane);
// threads walk the row two floats at a time (rows are an even number of floats).
__global__ void prepare_kernel(PrepareArgs a, int all_planes) {
  // The placement and the sign flips: common/pad_math.hpp, as on the CPU.
  const int y = static_cast<int>(blockIdx.x);
  int z, k;
  if (all_planes) {
    z = static_cast<int>(blockIdx.y);
    k = math::source_index(z, a.oz, a.pz);
  } else {
    k = static_cast<int>(blockIdx.y);
    z = math::padded_index(k, a.oz, a.pz);
  }
  const int j = math::source_index(y, a.oy, a.py);
  float2* dst = reinterpret_cast<float2*>(
      a.out + (static_cast<std::size_t>(z) * a.py + static_cast<std::size_t>(y)) * a.row);
  const int pairs = a.row / 2;
  if (k >= a.nz || j >= a.ny) {
    for (int t = static_cast<int>(threadIdx.x); t < pairs; t += static_cast<int>(blockDim.x))
      dst[t] = make_float2(0.f, 0.f);
    return;
  }
  const float* src = a.vol + (static_cast<std::size_t>(k) * a.ny + j) * a.nx;
  const float wyz = math::padded_row_factor(__ldg(a.wy + j), __ldg(a.wz + k), y, z);
  for (int t = static_cast<int>(threadIdx.x); t < pairs; t += static_cast<int>(blockDim.x)) {
    float v[2];
#pragma unroll
    for (int e = 0; e < 2; ++e) {
      const int x = 2 * t + e;
      v[e] = 0.f;
      if (x < a.px) {
        const int i = math::source_index(x, a.ox, a.px);
        if (i < a.nx) v[e] = math::padded_value(__ldg(src + i), __ldg(a.wx + i), wyz, x);
      }
    }
    dst[t] = make_float2(v[0], v[1]);
  }
}

}  // namespace

void launch_prepare(const PrepareArgs& a, bool all_planes, cudaStream_t s) {
  const int pairs = a.row / 2;
  const int threads = std::min(256, (pairs + 31) / 32 * 32);
  dim3 grid(static_cast<unsigned>(a.py), static_cast<unsigned>(all_planes ? a.pz : a.nz));
  prepare_kernel<<<grid, threads, 0, s>>>(a, all_planes ? 1 : 0);
  FVR_CUDA_CHECK_LAUNCH("prepare_kernel");
}

}  // namespace fvr::detail
