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
#include <cstdint>

#include "common/filter_math.hpp"
#include "common/hd.hpp"

namespace fvr::math {

struct cf32 {  // layout-compatible with fftwf_complex and cufftComplex
  float re, im;
};

struct SpectrumLayout {
  int px = 0, py = 0, pz = 0;  // padded sizes (even)
  int hx = 0;                  // px / 2 + 1: stored x extent
};

// Per-view constants. Slice sample (p, q), p in [0, mu/2], q centred in [-mv/2, mv/2), reads
// the spectrum at grid coordinates g = p * a0 + q * a1 (centred frequency units).
struct SliceGeometry {
  float a0[3] = {0, 0, 0};
  float a1[3] = {0, 0, 0};
  float band[3] = {0, 0, 0};  // |g_i| <= band_i = P_i / 2, else the sample is zero
  int mu = 0, mv = 0;         // inverse 2D FFT size (even)
  float phase_u = 0, phase_v = 0;  // sub-voxel centre: multiply by e^{2 pi i (p pu + q pv)}
  bool shifted = false;
  float scale = 1.0f;         // sx sy sz / (mu du mv dv): DFT sums -> line integrals
};

FVR_HD int wrap_centred(int a, int n) {  // into [-n/2, n/2) for |a| < 3n/2
  int h = n / 2;
  if (a < -h) a += n;
  if (a >= h) a -= n;
  return a;
}

// F at integer centred frequency (a, b, c), using Hermitian symmetry for a > 0.
FVR_HD cf32 spectrum_at(const cf32* spec, const SpectrumLayout& L, int a, int b, int c) {
  a = wrap_centred(a, L.px);
  b = wrap_centred(b, L.py);
  c = wrap_centred(c, L.pz);
  if (a <= 0) {
    std::int64_t idx = (static_cast<std::int64_t>(c + L.pz / 2) * L.py + (b + L.py / 2)) * L.hx +
                       (a + L.px / 2);
    return spec[idx];
  }
  b = wrap_centred(-b, L.py);
  c = wrap_centred(-c, L.pz);
  std::int64_t idx = (static_cast<std::int64_t>(c + L.pz / 2) * L.py + (b + L.py / 2)) * L.hx +
                     (L.px / 2 - a);
  cf32 v = spec[idx];
  v.im = -v.im;
  return v;
}

constexpr int kMaxTaps = 16;

// The filtered value of the spectrum at grid coordinates g (generic over the filter; the
// backends may specialise the tap count, but the weights come from kernel_weight()).
FVR_HD cf32 interpolate_spectrum(const cf32* spec, const SpectrumLayout& L, const FilterParams& f,
                                 float gx, float gy, float gz) {
  float wx[kMaxTaps], wy[kMaxTaps], wz[kMaxTaps];
  int x0 = first_tap(gx, f.width), y0 = first_tap(gy, f.width), z0 = first_tap(gz, f.width);
  for (int t = 0; t < f.taps; ++t) {
    wx[t] = kernel_weight(f.kind, f.width, f.beta, gx - static_cast<float>(x0 + t));
    wy[t] = kernel_weight(f.kind, f.width, f.beta, gy - static_cast<float>(y0 + t));
    wz[t] = kernel_weight(f.kind, f.width, f.beta, gz - static_cast<float>(z0 + t));
  }
  float re = 0.f, im = 0.f;
  for (int tz = 0; tz < f.taps; ++tz) {
    for (int ty = 0; ty < f.taps; ++ty) {
      float wyz = wy[ty] * wz[tz];
      if (wyz == 0.f) continue;
      float rr = 0.f, ii = 0.f;
      for (int tx = 0; tx < f.taps; ++tx) {
        cf32 v = spectrum_at(spec, L, x0 + tx, y0 + ty, z0 + tz);
        rr += wx[tx] * v.re;
        ii += wx[tx] * v.im;
      }
      re += wyz * rr;
      im += wyz * ii;
    }
  }
  return {re, im};
}

// One slice sample, ready for the inverse FFT: filtered, band-limited, shifted and scaled.
FVR_HD cf32 slice_sample(const cf32* spec, const SpectrumLayout& L, const FilterParams& f,
                         const SliceGeometry& G, int p, int q_centred) {
  float fp = static_cast<float>(p), fq = static_cast<float>(q_centred);
  float gx = fp * G.a0[0] + fq * G.a1[0];
  float gy = fp * G.a0[1] + fq * G.a1[1];
  float gz = fp * G.a0[2] + fq * G.a1[2];
  if (fabsf(gx) > G.band[0] || fabsf(gy) > G.band[1] || fabsf(gz) > G.band[2]) return {0.f, 0.f};
  cf32 v = interpolate_spectrum(spec, L, f, gx, gy, gz);
  if (G.shifted) {
    // e^{2 pi i phi}, phi reduced to [-0.5, 0.5) first so fp32 keeps its precision.
    float phi = fp * G.phase_u + fq * G.phase_v;
    phi -= floorf(phi + 0.5f);
    float s = sinf(6.28318530717959f * phi), c = cosf(6.28318530717959f * phi);
    v = {v.re * c - v.im * s, v.re * s + v.im * c};
  }
  return {v.re * G.scale, v.im * G.scale};
}

}  // namespace fvr::math
