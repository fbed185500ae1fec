#pragma once
// The central-slice geometry and the filtered lookup of the half spectrum, shared by every
// Fourier backend.
//
// Spectrum layout (what preparation produces): the padded volume P = (px, py, pz), all even,
// holds voxel (i, j, k) at padded index ((i - o_x) mod px, ...), o the integer part of the
// rotation centre, so the centre sits at the DFT origin; it is multiplied by (-1)^(x+y+z) and
// transformed real-to-complex. Stored element (mx, my, mz), mx in [0, px/2], then holds the
// spectrum at centred frequency (mx - px/2, my - py/2, mz - pz/2): the zero frequency is at
// (px/2, py/2, pz/2), and only the half kx <= 0 is stored; kx > 0 is read as conj(F(-k)).
//
// Two memory orders of the stored elements, chosen by the template argument kBricked of the
// lookups (see stored_offset): linear rows (FFTW's and cuFFT's output, the CPU's), and bricks
// of 2 x 4 x 1 elements (the CUDA backend's, after a re-layout pass).
#include <cstdint>

#include "common/filter_math.hpp"
#include "common/hd.hpp"

namespace fvr::math {

// Layout-compatible with fftwf_complex and cufftComplex; 8-byte aligned (as cufftComplex is) so
// that a GPU reads an element with one 64-bit load.
struct alignas(8) cf32 {
  float re, im;
};

struct SpectrumLayout {
  int px = 0, py = 0, pz = 0;  // padded sizes (even)
  int hx = 0;                  // px / 2 + 1: stored x extent
  int rx = 0;                  // elements per stored row (>= hx; even when bricked); 0: hx
};

FVR_HD std::int64_t row_stride(const SpectrumLayout& L) { return L.rx > 0 ? L.rx : L.hx; }

// Where stored element (mx, my, mz) lives. Linear: rows of row_stride() elements, x fastest.
// Bricked (py a multiple of 4, row_stride() even): each group of 4 consecutive rows of a plane
// (my = 4j ... 4j + 3) keeps its place, and within it the x pairs (mx, mx + 1), mx even, of
// the four rows form one brick of 8 elements (64 bytes, the GPU's L2 fetch). A slice whose
// normal is near x then touches a brick per 4 rows where linear rows cost a 64-byte fetch per
// row for the 2 elements used (25 instead of 67 MB per view at 512^3, pad 2); the other
// orientations stay within a factor 2.5 of linear (bench/GPU_NOTES.md).
template <bool kBricked = false>
FVR_HD std::int64_t stored_offset(const SpectrumLayout& L, int mx, int my, int mz) {
  const std::int64_t rx = row_stride(L);
  if constexpr (!kBricked) {
    return (static_cast<std::int64_t>(mz) * L.py + my) * rx + mx;
  } else {
    const std::int64_t group = (static_cast<std::int64_t>(mz) * L.py + my) >> 2;
    return group * 4 * rx + static_cast<std::int64_t>(mx >> 1) * 8 + ((my & 3) << 1) + (mx & 1);
  }
}

// Per-view constants. Slice sample (p, q), p in [0, mu/2], q centred in [-mv/2, mv/2), reads
// the spectrum at grid coordinates g = p * a0 + q * a1 (centred frequency units).
struct SliceGeometry {
  float a0[3] = {0, 0, 0};
  float a1[3] = {0, 0, 0};
  float band[3] = {0, 0, 0};  // |g_i| <= band_i = P_i / 2, else the sample is zero
  // Weight of a sample on the band edge |g_i| = band_i (see band_edge_weight): 0.5 where the
  // view plane contains axis i and the edge's periodic twin g_i -/+ P_i is another sample of
  // the slice; 1 elsewhere.
  float edge[3] = {1, 1, 1};
  int mu = 0, mv = 0;              // inverse 2D FFT size (even)
  float phase_u = 0, phase_v = 0;  // sub-voxel centre: multiply by e^{2 pi i (p pu + q pv)}
  bool shifted = false;
  float scale = 1.0f;  // sx sy sz / (mu du mv dv): DFT sums -> line integrals
};

FVR_HD int wrap_centred(int a, int n) {  // into [-n/2, n/2) for |a| < 3n/2
  int h = n / 2;
  if (a < -h) a += n;
  if (a >= h) a -= n;
  return a;
}

// The two stored rows that hold F(., b, c): `direct` for a <= 0 and `mirror` for a > 0 (read
// conjugated, by Hermitian symmetry), as stored (my, mz). Looking the rows up once per (b, c)
// lets the slice loops skip that work for every x tap.
struct SpectrumRows {
  int dy = 0, dz = 0, my = 0, mz = 0;
};

FVR_HD SpectrumRows spectrum_rows(const SpectrumLayout& L, int b, int c) {
  b = wrap_centred(b, L.py);
  c = wrap_centred(c, L.pz);
  const int bm = wrap_centred(-b, L.py), cm = wrap_centred(-c, L.pz);
  return {b + L.py / 2, c + L.pz / 2, bm + L.py / 2, cm + L.pz / 2};
}

// F at integer centred frequency (a, ., .) of the rows `r`.
template <bool kBricked = false>
FVR_HD cf32 spectrum_in_rows(const cf32* spec, const SpectrumLayout& L, const SpectrumRows& r,
                             int a) {
  a = wrap_centred(a, L.px);
  if (a <= 0) return spec[stored_offset<kBricked>(L, a + L.px / 2, r.dy, r.dz)];
  cf32 v = spec[stored_offset<kBricked>(L, L.px / 2 - a, r.my, r.mz)];
  v.im = -v.im;
  return v;
}

// Where F at integer centred frequency (a, b, c) is stored, and whether it must be conjugated
// (Hermitian symmetry: the half a > 0 is read as conj(F(-a, -b, -c))).
template <bool kBricked = false>
FVR_HD std::int64_t spectrum_offset(const SpectrumLayout& L, int a, int b, int c, bool& conj) {
  a = wrap_centred(a, L.px);
  b = wrap_centred(b, L.py);
  c = wrap_centred(c, L.pz);
  conj = a > 0;
  if (conj) {
    a = -a;
    b = wrap_centred(-b, L.py);
    c = wrap_centred(-c, L.pz);
  }
  return stored_offset<kBricked>(L, a + L.px / 2, b + L.py / 2, c + L.pz / 2);
}

template <bool kBricked = false>
FVR_HD cf32 spectrum_at(const cf32* spec, const SpectrumLayout& L, int a, int b, int c) {
  bool conj;
  cf32 v = spec[spectrum_offset<kBricked>(L, a, b, c, conj)];
  if (conj) v.im = -v.im;
  return v;
}

constexpr int kMaxTaps = 16;

// The filtered value of the spectrum at grid coordinates g (generic over the filter; the
// weights come from kernel_weight(), or from the tap polynomials K where given: see
// KernelPolynomials, within 3e-7 of the kernel's peak). kTaps > 0 fixes the tap count at compile
// time (it must equal f.taps) so that the weights stay in registers on the GPU; kTaps = 0 reads
// f.taps. Both do the same operations in the same order, in either memory order (kBricked).
template <int kTaps, bool kBricked = false>
FVR_HD cf32 interpolate_spectrum_n(const cf32* spec, const SpectrumLayout& L, const FilterParams& f,
                                   float gx, float gy, float gz,
                                   const KernelPolynomials* K = nullptr) {
  constexpr int kSize = kTaps > 0 ? kTaps : kMaxTaps;
  const int taps = kTaps > 0 ? kTaps : f.taps;
  float wx[kSize], wy[kSize], wz[kSize];
  int x0, y0, z0;
  if (K) {
    x0 = kernel_polynomial_weights<kTaps>(*K, f.width, gx, wx);
    y0 = kernel_polynomial_weights<kTaps>(*K, f.width, gy, wy);
    z0 = kernel_polynomial_weights<kTaps>(*K, f.width, gz, wz);
  } else {
    x0 = first_tap(gx, f.width), y0 = first_tap(gy, f.width), z0 = first_tap(gz, f.width);
    FVR_UNROLL
    for (int t = 0; t < taps; ++t) {
      wx[t] = kernel_weight(f.kind, f.width, f.beta, gx - static_cast<float>(x0 + t));
      wy[t] = kernel_weight(f.kind, f.width, f.beta, gy - static_cast<float>(y0 + t));
      wz[t] = kernel_weight(f.kind, f.width, f.beta, gz - static_cast<float>(z0 + t));
    }
  }
  float re = 0.f, im = 0.f;
  // Fast path, nearly every sample: no tap wraps around the periodic edges and the x taps lie
  // on one side of kx = 0, so each (y, z) row of taps is contiguous: read forwards in the
  // stored half, or backwards and conjugated in the mirrored one. Same sums as the general
  // path below (negating im once per row instead of per tap is exact); measured 3x fewer
  // instructions per trilinear sample on the CPU.
  const int hx = L.px / 2, hy = L.py / 2, hz = L.pz / 2;
  const bool direct = x0 + taps - 1 <= 0 && x0 >= -hx;
  const bool mirrored = x0 > 0 && x0 + taps - 1 < hx;
  if ((direct || mirrored) && y0 > -hy && y0 + taps - 1 < hy && z0 > -hz && z0 + taps - 1 < hz) {
    const int step = direct ? 1 : -1;  // x stride in memory
    const int sb = direct ? 1 : -1;    // mirrored rows sit at (-b, -c)
    const int base_x = (direct ? x0 : -x0) + hx;
    FVR_UNROLL
    for (int tz = 0; tz < taps; ++tz) {
      FVR_UNROLL
      for (int ty = 0; ty < taps; ++ty) {
        float wyz = wy[ty] * wz[tz];
        if (wyz == 0.f) continue;
        const int my = sb * (y0 + ty) + hy, mz = sb * (z0 + tz) + hz;
        float rr = 0.f, ii = 0.f;
        if constexpr (!kBricked) {
          const cf32* row = spec + stored_offset<false>(L, base_x, my, mz);
          FVR_UNROLL
          for (int tx = 0; tx < taps; ++tx) {
            cf32 v = row[step * tx];
            rr += wx[tx] * v.re;
            ii += wx[tx] * v.im;
          }
        } else {
          FVR_UNROLL
          for (int tx = 0; tx < taps; ++tx) {
            cf32 v = spec[stored_offset<true>(L, base_x + step * tx, my, mz)];
            rr += wx[tx] * v.re;
            ii += wx[tx] * v.im;
          }
        }
        re += wyz * rr;
        im += wyz * (direct ? ii : -ii);
      }
    }
    return {re, im};
  }
  FVR_UNROLL
  for (int tz = 0; tz < taps; ++tz) {
    FVR_UNROLL
    for (int ty = 0; ty < taps; ++ty) {
      float wyz = wy[ty] * wz[tz];
      if (wyz == 0.f) continue;
      const SpectrumRows rows = spectrum_rows(L, y0 + ty, z0 + tz);
      float rr = 0.f, ii = 0.f;
      FVR_UNROLL
      for (int tx = 0; tx < taps; ++tx) {
        cf32 v = spectrum_in_rows<kBricked>(spec, L, rows, x0 + tx);
        rr += wx[tx] * v.re;
        ii += wx[tx] * v.im;
      }
      re += wyz * rr;
      im += wyz * ii;
    }
  }
  return {re, im};
}

FVR_HD cf32 interpolate_spectrum(const cf32* spec, const SpectrumLayout& L, const FilterParams& f,
                                 float gx, float gy, float gz) {
  return interpolate_spectrum_n<0, false>(spec, L, f, gx, gy, gz);
}

// Samples within this many grid steps of the band edge count as on it: the float geometry puts
// an exact edge sample (an axis view) up to ~1e-4 steps off.
constexpr float kBandEdgeTolerance = 1e-3f;

// The weight of the sample at grid coordinates g: 0 outside the band |g_i| <= P_i / 2; on the
// edge |g_i| = P_i / 2 the product of G.edge over those axes, else 1.
//
// Why: for even P the Nyquist planes g_i = +P_i/2 and -P_i/2 are one plane of the periodic
// spectrum. Where the view plane contains axis i (an axis view, a rotation about axis i),
// the slice meets that plane twice, at g and at its twin g -/+ P_i e_i. If the twin is the same
// sample of the 2D DFT (du u_i / s_i and dv v_i / s_i integers) it is counted once, as it
// should be; otherwise both samples carry the one Nyquist coefficient, and full weight on both
// counts it twice: half each is the symmetric split of a real signal's Nyquist term. Measured
// on axis views with pixels of half a voxel, at the voxel positions against the direct sum of
// random voxels: 1.2e-2 to 1.6e-2 relative L2 before, 6e-7 after (test_accuracy.cpp, BandEdge).
// The tolerance is harmless: twins lie symmetrically about the edge, so either both are taken
// at half weight or one at full weight.
FVR_HD float band_edge_weight(const SliceGeometry& G, float gx, float gy, float gz) {
  const float d[3] = {fabsf(gx) - G.band[0], fabsf(gy) - G.band[1], fabsf(gz) - G.band[2]};
  float w = 1.0f;
  FVR_UNROLL
  for (int i = 0; i < 3; ++i) {
    if (d[i] > kBandEdgeTolerance) return 0.0f;
    if (d[i] >= -kBandEdgeTolerance) w *= G.edge[i];
  }
  return w;
}

// Where slice sample (p, q_centred) reads the spectrum (g, grid coordinates) and its band-edge
// weight (0: outside the band, the sample is zero).
FVR_HD float slice_sample_position(const SliceGeometry& G, int p, int q_centred, float* g) {
  const float fp = static_cast<float>(p), fq = static_cast<float>(q_centred);
  g[0] = fp * G.a0[0] + fq * G.a1[0];
  g[1] = fp * G.a0[1] + fq * G.a1[1];
  g[2] = fp * G.a0[2] + fq * G.a1[2];
  return band_edge_weight(G, g[0], g[1], g[2]);
}

// The filtered value v of slice sample (p, q_centred), ready for the inverse FFT: shifted by
// the sub-voxel centre and scaled (edge: its band-edge weight).
FVR_HD cf32 slice_sample_finish(const SliceGeometry& G, int p, int q_centred, float edge, cf32 v) {
  if (G.shifted) {
    // e^{2 pi i phi}, phi reduced to [-0.5, 0.5) first so fp32 keeps its precision.
    float phi = static_cast<float>(p) * G.phase_u + static_cast<float>(q_centred) * G.phase_v;
    phi -= static_cast<float>(floor_int(phi + 0.5f));
    float s = sinf(6.28318530717959f * phi), c = cosf(6.28318530717959f * phi);
    v = {v.re * c - v.im * s, v.re * s + v.im * c};
  }
  const float s = G.scale * edge;
  return {v.re * s, v.im * s};
}

// One slice sample, ready for the inverse FFT: filtered, band-limited, shifted and scaled.
// kTaps, kBricked and K as for interpolate_spectrum_n().
template <int kTaps, bool kBricked = false>
FVR_HD cf32 slice_sample_n(const cf32* spec, const SpectrumLayout& L, const FilterParams& f,
                           const SliceGeometry& G, int p, int q_centred,
                           const KernelPolynomials* K = nullptr) {
  float g[3];
  const float edge = slice_sample_position(G, p, q_centred, g);
  if (edge == 0.f) return {0.f, 0.f};
  const cf32 v = interpolate_spectrum_n<kTaps, kBricked>(spec, L, f, g[0], g[1], g[2], K);
  return slice_sample_finish(G, p, q_centred, edge, v);
}

FVR_HD cf32 slice_sample(const cf32* spec, const SpectrumLayout& L, const FilterParams& f,
                         const SliceGeometry& G, int p, int q_centred) {
  return slice_sample_n<0, false>(spec, L, f, G, p, q_centred);
}

}  // namespace fvr::math
