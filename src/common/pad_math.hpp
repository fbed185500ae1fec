#pragma once
// The placement of the volume in the zero-padded grid, shared by the CPU and CUDA preparation
// (src/cpu/fourier_cpu.cpp, src/cuda/prepare.cu, src/cuda/fourier_cuda.cu): the wrap placement
// that puts the rotation centre at padded index 0, the (-1)^(x+y+z) sign flips that take the
// place of the spectrum's fftshift, and the runs of padded indices that hold data, which the
// pruned forward FFT transforms and the rest it leaves zero. Per axis: n source indices, p
// padded ones (n <= p), o the origin mod p (origin_mod), i.e. the source index of padded index 0.
#include <cstdint>

#include "common/hd.hpp"

namespace fvr::math {

// The origin (the integer part of the rotation centre, any sign) mod p, in [0, p).
FVR_HD int origin_mod(std::int64_t origin, std::int64_t p) {
  return static_cast<int>(((origin % p) + p) % p);
}

// The source index of padded index x (0 <= x < p), in [0, p): a voxel when below n.
FVR_HD int source_index(int x, int o, int p) {
  const int i = x + o;
  return i >= p ? i - p : i;
}

// The padded index of source index i (0 <= i < p), the inverse of source_index.
FVR_HD int padded_index(int i, int o, int p) {
  const int x = i - o;
  return x < 0 ? x + p : x;
}

// The factor of a padded row (y, z) holding source row (j, k): wy[j] wz[k] (-1)^(y+z).
FVR_HD float padded_row_factor(float wy_j, float wz_k, int y, int z) {
  const float w = wy_j * wz_k;
  return ((y + z) & 1) ? -w : w;
}

// The padded array's element x of such a row: voxel v = source element i, wx_i its x weight,
// row the row's factor. The one product, in this order, on the CPU and the GPU.
FVR_HD float padded_value(float v, float wx_i, float row, int x) {
  return v * wx_i * ((x & 1) ? -row : row);
}

// A run of consecutive padded indices [begin, begin + count).
struct PadRun {
  int begin = 0, count = 0;
};

// At most two runs (count 0: empty), in index order of the wrapped range they split.
struct PadRuns {
  PadRun run[2];
  FVR_HD const PadRun& operator[](int r) const { return run[r]; }
  FVR_HD const PadRun* begin() const { return run; }
  FVR_HD const PadRun* end() const { return run + 2; }
};

// The wrapped range of `count` indices from `start` (0 <= start < p, count <= p) as runs.
FVR_HD PadRuns wrapped_runs(int start, int count, int p) {
  const int first = count < p - start ? count : p - start;
  return PadRuns{{PadRun{start, first}, PadRun{0, count - first}}};
}

// The padded indices that hold the n source indices: source 0 sits at (p - o) mod p.
FVR_HD PadRuns data_runs(int n, int o, int p) { return wrapped_runs((p - o) % p, n, p); }

// The padded indices that hold no source index (all zero): the rest of the period.
FVR_HD PadRuns zero_runs(int n, int o, int p) {
  return wrapped_runs(((p - o) % p + n) % p, p - n, p);
}

}  // namespace fvr::math
