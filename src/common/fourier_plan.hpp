#pragma once
// Host-side planning shared by the Fourier backends: padded sizes, the placement of the
// rotation centre, the separable pre-compensation tables, the inverse-FFT size and the
// per-view slice geometry. Computing these once, here, keeps CPU and CUDA identical.
#include <array>
#include <cstdint>
#include <vector>

#include "common/pad_math.hpp"  // the placement in the padded grid, per axis
#include "common/slice_math.hpp"
#include "fvr/renderer.hpp"

namespace fvr::detail {

/// Smallest even n >= m whose only prime factors are 2, 3, 5 and 7 (fast for FFTW and cuFFT).
std::int64_t good_fft_size(std::int64_t m);

struct FourierPlan {
  Dims3 dims{};  // source volume
  Vec3 spacing{};
  Dims3 padded{};                        // P, all even
  std::array<std::int64_t, 3> origin{};  // integer part of the rotation centre (voxel index)
  Vec3 centre_frac_phys{};               // sub-voxel part of the centre, physical units
  FilterParams filter{};
  bool compensate = true;
  Detector detector{};  // resolved
  int mu = 0, mv = 0;   // inverse 2D FFT size
  /// weights[axis][i]: factor for source voxel index i along that axis (pre-compensation /
  /// prefilter), evaluated at its padded offset (i - origin) / P.
  std::array<std::vector<float>, 3> weights;

  math::SpectrumLayout layout() const;
  /// Half-spectrum elements (px/2 + 1) * py * pz; the in-place padded real array holds
  /// 2 * that many floats.
  std::size_t spectrum_elements() const;
};

/// Validates options against the volume geometry and builds the plan (no large allocation).
FourierPlan make_fourier_plan(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt);

/// Slice constants for one view. Validates the rotation.
math::SliceGeometry make_slice_geometry(const FourierPlan& plan, const Mat3& r);

/// Index into the cropped image: the inverse-FFT row/column holding detector pixel a.
inline int fft_index(int a, int half, int m) {
  int x = (a - half) % m;
  return x < 0 ? x + m : x;
}

}  // namespace fvr::detail
