#pragma once
// The interpolation kernels h(t), their Fourier transforms H(x) and the spatial
// pre-compensation, shared by every backend. t is in spectrum samples; x is the spatial
// position in units of the padded size (x = voxel offset / P, |x| <= 1/2).
#include <cmath>
#include <type_traits>

#include "common/hd.hpp"
#include "fvr/filter.hpp"

namespace fvr::math {

constexpr double kPi = 3.14159265358979323846;

// Modified Bessel function I0, polynomial approximation of Abramowitz & Stegun 9.8.1/9.8.2
// (relative error below 2e-7), in float so CUDA kernels can call it.
FVR_HD float bessel_i0f(float x) {
  float ax = fabsf(x);
  if (ax < 3.75f) {
    float y = (x / 3.75f) * (x / 3.75f);
    return 1.0f +
           y * (3.5156229f +
                y * (3.0899424f +
                     y * (1.2067492f + y * (0.2659732f + y * (0.0360768f + y * 0.0045813f)))));
  }
  float y = 3.75f / ax;
  return (expf(ax) / sqrtf(ax)) *
         (0.39894228f +
          y * (0.01328592f +
               y * (0.00225319f +
                    y * (-0.00157565f +
                         y * (0.00916281f +
                              y * (-0.02057706f +
                                   y * (0.02635537f + y * (-0.01647633f + y * 0.00392377f))))))));
}

FVR_HD float sincf_pi(float t) {  // sin(pi t) / (pi t)
  if (fabsf(t) < 1e-6f) return 1.0f;
  float a = 3.14159265358979f * t;
  return sinf(a) / a;
}

FVR_HD double sinc_pi(double x) {
  if (::fabs(x) < 1e-12) return 1.0;
  return ::sin(kPi * x) / (kPi * x);
}

FVR_HD double bessel_i0(double x) {  // power series, converges for all x used here
  double sum = 1.0, term = 1.0, q = 0.25 * x * x;
  for (int k = 1; k < 500; ++k) {
    term *= q / (static_cast<double>(k) * k);
    sum += term;
    if (term < 1e-17 * sum) break;
  }
  return sum;
}

// What kernel_weight<T> calls, by overload on T: float takes the fp32 functions (fabsf, cosf,
// ..., the polynomial I0) on host and device alike, double the fp64 ones (the series I0).
namespace typed {
FVR_HD float abs(float x) { return ::fabsf(x); }
FVR_HD double abs(double x) { return ::fabs(x); }
FVR_HD float cos(float x) { return ::cosf(x); }
FVR_HD double cos(double x) { return ::cos(x); }
FVR_HD float sqrt(float x) { return ::sqrtf(x); }
FVR_HD double sqrt(double x) { return ::sqrt(x); }
FVR_HD float sinh(float x) { return ::sinhf(x); }
FVR_HD double sinh(double x) { return ::sinh(x); }
FVR_HD float fmax(float a, float b) { return ::fmaxf(a, b); }
FVR_HD double fmax(double a, double b) { return ::fmax(a, b); }
FVR_HD float sinc_pi(float t) { return sincf_pi(t); }
FVR_HD double sinc_pi(double t) { return math::sinc_pi(t); }
FVR_HD float bessel_i0(float x) { return bessel_i0f(x); }
FVR_HD double bessel_i0(double x) { return math::bessel_i0(x); }
}  // namespace typed

// The kernel h(t) for |t| < width/2 (0 outside), t in spectrum samples. T = float inside the
// slice loops (CPU and GPU); T = double on the host (the tap polynomials' fit, the transforms'
// checks). The same expression for both, so the two cannot drift apart.
template <class T>
FVR_HD T kernel_weight(FilterKind kind, T width, T beta, T t) {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>, "float or double");
  const T at = typed::abs(t);
  const T half = T(0.5) * width;
  switch (kind) {
    case FilterKind::nearest:
      return at <= T(0.5) ? T(1) : T(0);  // one tap is visited; ties take it whole
    case FilterKind::trilinear:
      return at < T(1) ? T(1) - at : T(0);
    case FilterKind::hamming_sinc:
      if (at >= half) return T(0);
      return typed::sinc_pi(t) * (T(0.54) + T(0.46) * typed::cos(T(2 * kPi) * t / width));
    case FilterKind::cubic: {  // cubic B-spline
      if (at < T(1)) return (T(4) - T(6) * at * at + T(3) * at * at * at) / T(6);
      if (at < T(2)) {
        const T u = T(2) - at;
        return u * u * u / T(6);
      }
      return T(0);
    }
    case FilterKind::kaiser_bessel: {
      if (at >= half) return T(0);
      // Normalised to unit integral (H(0) = 1), like the other kernels, so that running it
      // uncompensated shows its apodisation rather than a gain of ~1e5.
      const T r = T(2) * t / width;
      return typed::bessel_i0(beta * typed::sqrt(typed::fmax(T(0), T(1) - r * r))) *
             (beta / (width * typed::sinh(beta)));
    }
  }
  return T(0);
}

// floor() to int for |x| < 2^31. Without SSE4.1, floorf is a library call on x86-64 and
// dominated the slice loop; this is two instructions.
FVR_HD int floor_int(float x) {
  int i = static_cast<int>(x);
  return i - (x < static_cast<float>(i) ? 1 : 0);
}

// First sample touched by a kernel of `width` centred at continuous coordinate g: taps are
// first .. first + taps - 1 with taps = ceil(width); they cover every j with |g - j| < width/2.
FVR_HD int first_tap(float g, float width) { return floor_int(g - 0.5f * width) + 1; }

// ---- the weights of all taps at once, as polynomials of the sample's offset -------------------
//
// With integer width w (taps = w), the taps of a sample at g sit at offsets
// d_t = g - (first_tap + t) = s + w/2 - 1 - t, s = (g - w/2) - floor(g - w/2) in [0, 1): each
// tap's weight is a fixed smooth function of s on [0, 1) (every kernel here is one analytic
// piece there: the B-splines' knots and the truncation at |d| = w/2 fall on the ends). Fitted
// once per filter as polynomials in x = 2 s - 1 (FINUFFT evaluates its kernel the same way), the
// weights cost `taps` Horner chains instead of 3 * taps Bessel functions (an exp and a square
// root each) per sample. Fitted in double to 3e-7 of the kernel's peak (make_kernel_polynomials).
constexpr int kMaxKernelDegree = 15;
constexpr int kMaxKernelTaps = 16;

struct KernelPolynomials {
  int taps = 0;    // 0: not available (non-integer width, or no fit reached the tolerance)
  int degree = 0;  // coefficients c[t][0 .. degree], highest power first
  // The kernel jumps to 0 at its truncation |d| = w/2 (sinc, Kaiser-Bessel): see
  // kernel_polynomial_weights. Nearest keeps its tie (weight 1); the B-splines reach 0 there.
  bool zero_at_edge = false;
  float c[kMaxKernelTaps][kMaxKernelDegree + 1] = {};
};

// Weights w[0 .. taps) of the sample at g, and its first tap. K.taps must equal kTaps (or
// f.taps when kTaps = 0).
template <int kTaps>
FVR_HD int kernel_polynomial_weights(const KernelPolynomials& K, float width, float g, float* w) {
  const int taps = kTaps > 0 ? kTaps : K.taps;
  const int first = first_tap(g, width);
  // x = 2 s - 1 = 2 d_0 - (w - 1), from the first tap's offset d_0 = g - first, which float
  // computes exactly (as the direct weights' offsets are); g - w/2 would round at |g| ~ 1e2.
  const float x = 2.0f * (g - static_cast<float>(first)) - (width - 1.0f);
  FVR_UNROLL
  for (int t = 0; t < taps; ++t) w[t] = K.c[t][0];
  for (int k = 1; k <= K.degree; ++k) {
    FVR_UNROLL
    for (int t = 0; t < taps; ++t) w[t] = w[t] * x + K.c[t][k];
  }
  // At x = -1 the last tap sits on the truncation |d| = w/2, where kernel_weight() is 0 (and the
  // tap at +w/2 is not visited). The truncated sinc and Kaiser-Bessel do not reach 0 there
  // (Hamming's window ends at 0.08), so the fit's end value would weight one of the two edge
  // taps only: 1e-2 of the peak for sinc:5 on half-integer samples, which axis views hit.
  // (0 on both edge taps is what kernel_weight() does; the midpoint of the jump, h(w/2)/2 on
  // each, would be more accurate for even widths: bench/GPU_NOTES.md run 8.)
  if (K.zero_at_edge && x == -1.0f) w[taps - 1] = 0.0f;
  return first;
}

// Host-side, double precision: the continuous Fourier transform H(x) = int h(t) e^{-2 pi i x t} dt
// of each kernel (real and even). Closed forms where they exist, else Simpson's rule.

// H(x) by composite Simpson over the support (used for the windowed sinc, and by the tests to
// check the closed forms).
inline double kernel_transform_numeric(const FilterParams& f, double x, int intervals = 4000) {
  // The end points are pulled in by a hair: the windowed sinc jumps to zero at |t| = w/2, and
  // Simpson needs the one-sided limits there, not the zero outside.
  double half = 0.5 * f.width * (1.0 - 1e-13), h = 2.0 * half / intervals, sum = 0.0;
  for (int i = 0; i <= intervals; ++i) {
    double t = -half + i * h;
    double w = (i == 0 || i == intervals) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    sum += w * kernel_weight<double>(f.kind, f.width, f.beta, t) * std::cos(2 * kPi * x * t);
  }
  return sum * h / 3.0;
}

inline double kernel_transform(const FilterParams& f, double x) {
  switch (f.kind) {
    case FilterKind::nearest:
      return sinc_pi(x);
    case FilterKind::trilinear: {
      double s = sinc_pi(x);
      return s * s;
    }
    case FilterKind::cubic: {
      double s = sinc_pi(x);
      return s * s * s * s;
    }
    case FilterKind::kaiser_bessel: {
      double a = kPi * f.width * x, b = f.beta;
      double z2 = b * b - a * a;
      double v;
      if (z2 > 1e-12) {
        double z = std::sqrt(z2);
        v = std::sinh(z) / z;
      } else if (z2 < -1e-12) {
        double z = std::sqrt(-z2);
        v = std::sin(z) / z;
      } else
        v = 1.0;
      return v * b / std::sinh(b);  // unit gain at x = 0
    }
    case FilterKind::hamming_sinc:
      return kernel_transform_numeric(f, x);
  }
  return 1.0;
}

// The factor every voxel at normalised offset x (per axis) is multiplied by before the FFT.
// With compensation: 1 / H(x), so that the central copy of the volume comes out unweighted.
// Without: 1, except for the cubic B-spline, whose interpolating prefilter (the inverse of the
// sampled spline [1/6, 4/6, 1/6] along the spectrum) is exactly a division by
// (2 + cos 2 pi x) / 3 in space, so it is applied there instead of as a recursive filter.
inline double spatial_weight(const FilterParams& f, double x, bool compensate) {
  if (compensate) return 1.0 / kernel_transform(f, x);
  if (f.kind == FilterKind::cubic) return 3.0 / (2.0 + std::cos(2 * kPi * x));
  return 1.0;
}

// The polynomials of every tap of filter f (resolved), or taps = 0 where the width is not an
// integer or no degree up to kMaxKernelDegree meets kKernelFitTolerance (filter.cpp). Host only.
// Of the kernel's peak, with float coefficients evaluated in float: a few ulps of the peak (the
// float Horner's own rounding is ~1e-7), ten times below the direct path's float Bessel (2e-6).
constexpr double kKernelFitTolerance = 3e-7;
KernelPolynomials make_kernel_polynomials(const FilterParams& f);

}  // namespace fvr::math
