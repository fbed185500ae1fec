// The filters' closed-form transforms against numerical quadrature of the kernels, and the
// kernels' basic properties.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "common/filter_math.hpp"
#include "fvr/error.hpp"
#include "fvr/filter.hpp"
#include "tolerances.hpp"

namespace fvr {
namespace {

// Si(z) = int_0^z sin(t) / t dt by composite 5-point Gauss-Legendre on panels of at most 1/4:
// the integrand is entire, so the rule is exact to rounding (its error term is ~1e-19 a panel).
double sine_integral(double z) {
  const double a = std::sqrt(5.0 - 2.0 * std::sqrt(10.0 / 7.0)) / 3.0,
               b = std::sqrt(5.0 + 2.0 * std::sqrt(10.0 / 7.0)) / 3.0;
  const double nodes[5] = {-b, -a, 0.0, a, b};
  const double weights[5] = {(322.0 - 13.0 * std::sqrt(70.0)) / 900.0,
                             (322.0 + 13.0 * std::sqrt(70.0)) / 900.0, 128.0 / 225.0,
                             (322.0 + 13.0 * std::sqrt(70.0)) / 900.0,
                             (322.0 - 13.0 * std::sqrt(70.0)) / 900.0};
  const int panels = std::max(1, static_cast<int>(std::ceil(std::fabs(z) * 4.0)));
  const double h = z / panels;
  double sum = 0.0;
  for (int p = 0; p < panels; ++p)
    for (int i = 0; i < 5; ++i) {
      const double t = (p + 0.5 + 0.5 * nodes[i]) * h;
      sum += weights[i] * (t == 0.0 ? 1.0 : std::sin(t) / t);
    }
  return 0.5 * h * sum;
}

// The Hamming-windowed sinc's transform in closed form, independent of the code's Simpson rule
// (kernel_transform_numeric, which is what the code uses for it): h(t) = sinc(t) g(t), g the
// window 0.54 + 0.46 cos(2 pi t / w) cut to |t| < w/2, so H = rect * G with
// G(s) = w [0.54 sinc(w s) + 0.23 sinc(w s - 1) + 0.23 sinc(w s + 1)]; the integral of
// w sinc(w s + c) over s in [x - 1/2, x + 1/2] is [Si(pi (w s + c))] / pi between those ends.
double hamming_sinc_transform(double w, double x) {
  const double pi = math::kPi;
  double h = 0.0;
  for (const auto& [amp, c] : {std::pair{0.54, 0.0}, std::pair{0.23, -1.0}, std::pair{0.23, 1.0}})
    h += amp * (sine_integral(pi * (w * (x + 0.5) + c)) - sine_integral(pi * (w * (x - 0.5) + c)));
  return h / pi;
}

TEST(Filter, ClosedFormTransformsMatchQuadrature) {
  double worst = 0;
  for (FilterKind k : all_filter_kinds()) {
    if (k == FilterKind::hamming_sinc) continue;  // its "closed form" is this quadrature: below
    FilterParams f = resolve_filter(FilterSpec{k}, 2.0);
    for (double x : {0.0, 0.1, 0.25, 0.4, 0.5, 0.75, 1.0}) {
      double closed = math::kernel_transform(f, x);
      double numeric = math::kernel_transform_numeric(f, x, 20000);
      worst = std::max(worst, std::fabs(closed - numeric) / std::max(1.0, std::fabs(numeric)));
      EXPECT_NEAR(closed, numeric,
                  test::tol::kFilterTransformQuadrature * std::max(1.0, std::fabs(numeric)))
          << filter_name(FilterSpec{k}) << " at x=" << x;
    }
  }
  std::printf("closed forms vs Simpson's rule (20000 intervals): worst %.2e\n", worst);
}

// The windowed sinc has no closed form in the code: kernel_transform is Simpson's rule there,
// and the pre-compensation divides by it. Against the sine-integral form, at widths that put
// the truncation on and off the integer grid.
TEST(Filter, WindowedSincTransformMatchesItsClosedForm) {
  EXPECT_NEAR(sine_integral(1.0), 0.946083070367183015, 1e-15);  // Abramowitz & Stegun 5.2
  EXPECT_NEAR(sine_integral(10.0), 1.658347594218874050, 1e-14);
  double worst = 0;
  for (double w : {5.0, 7.0, 4.5}) {
    const FilterParams f = resolve_filter(FilterSpec{FilterKind::hamming_sinc, w}, 2.0);
    for (double x : {0.0, 0.1, 0.25, 0.4, 0.5, 0.75, 1.0}) {
      const double exact = hamming_sinc_transform(w, x);
      const double code = math::kernel_transform(f, x);
      worst = std::max(worst, std::fabs(code - exact));
      EXPECT_NEAR(code, exact, test::tol::kWindowedSincTransform) << "sinc:" << w << " at x=" << x;
    }
  }
  std::printf("windowed sinc: kernel_transform vs sine integrals, worst %.2e\n", worst);
}

TEST(Filter, FloatKernelsMatchDoubleKernels) {
  for (FilterKind k : all_filter_kinds()) {
    FilterParams f = resolve_filter(FilterSpec{k}, 2.0);
    for (double t = -8; t <= 8; t += 0.0371) {
      double d = math::kernel_weight<double>(f.kind, f.width, f.beta, t);
      float s = math::kernel_weight(f.kind, f.width, f.beta, static_cast<float>(t));
      EXPECT_NEAR(s, d, 2e-6) << filter_name(FilterSpec{k}) << " t=" << t;
    }
  }
}

TEST(Filter, TapsCoverTheSupport) {
  for (FilterKind k : all_filter_kinds()) {
    FilterParams f = resolve_filter(FilterSpec{k}, 2.0);
    for (float g = -3.0f; g < 3.0f; g += 0.013f) {
      int j0 = math::first_tap(g, f.width);
      // No sample with non-zero weight lies outside [j0, j0 + taps).
      EXPECT_EQ(math::kernel_weight(f.kind, f.width, f.beta, g - static_cast<float>(j0 - 1)), 0.0f);
      EXPECT_EQ(math::kernel_weight(f.kind, f.width, f.beta, g - static_cast<float>(j0 + f.taps)),
                0.0f);
    }
  }
}

// The tap polynomials (filter_math.hpp, KernelPolynomials) against the kernel in double: every
// integer-width filter gets a fit, within the fit's tolerance of the kernel's peak at any offset,
// with the same first tap as first_tap(); non-integer widths get none (the direct path).
TEST(Filter, TapPolynomialsMatchTheKernel) {
  std::vector<FilterSpec> specs = {{FilterKind::nearest},
                                   {FilterKind::trilinear},
                                   {FilterKind::hamming_sinc},
                                   {FilterKind::hamming_sinc, 7},
                                   {FilterKind::cubic}};
  for (double w : {2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 12.0, 16.0})
    specs.push_back({FilterKind::kaiser_bessel, w});
  for (const FilterSpec& spec : specs) {
    for (double pad : {1.25, 2.0, 3.0}) {
      const FilterParams f = resolve_filter(spec, pad);
      const math::KernelPolynomials K = math::make_kernel_polynomials(f);
      ASSERT_EQ(K.taps, f.taps) << filter_name(spec) << " pad " << pad;
      if (pad == 2.0) std::printf("%s: degree %d\n", filter_name(spec).c_str(), K.degree);
      double peak = 0;
      for (double t = -0.5 * f.width; t <= 0.5 * f.width; t += 1e-3)
        peak = std::max(peak, math::kernel_weight<double>(f.kind, f.width, f.beta, t));
      double worst = 0;
      float w[math::kMaxKernelTaps];
      // Irregular offsets, and every integer and half-integer one: there a tap sits exactly on
      // the truncation |d| = w/2, which axis views hit, and its weight must be the kernel's 0
      // (the truncated sinc and Kaiser-Bessel do not reach 0 at the edge: taking the fit's end
      // value there once put 1e-2 of the peak on one edge tap of sinc:5).
      std::vector<float> gs;
      for (float g = -40.0f; g < 40.0f; g += 0.01237f) gs.push_back(g);
      for (int k = -80; k <= 80; ++k) gs.push_back(0.5f * static_cast<float>(k));
      for (float g : gs) {
        const int j0 = math::kernel_polynomial_weights<0>(K, f.width, g, w);
        ASSERT_EQ(j0, math::first_tap(g, f.width)) << filter_name(spec) << " g=" << g;
        for (int t = 0; t < f.taps; ++t) {
          const double ref = math::kernel_weight<double>(f.kind, f.width, f.beta,
                                                         static_cast<double>(g) - (j0 + t));
          worst = std::max(worst, std::fabs(w[t] - ref));
        }
      }
      // The fit's bound holds at its check points; between them and with the offset itself
      // rounded to float (an ulp of x moves a weight by up to ~2e-7), twice that.
      EXPECT_LE(worst, 2 * math::kKernelFitTolerance * peak)
          << filter_name(spec) << " pad " << pad << " degree " << K.degree;
    }
  }
  EXPECT_EQ(
      math::make_kernel_polynomials(resolve_filter({FilterKind::kaiser_bessel, 5.5}, 2.0)).taps, 0);
}

TEST(Filter, ParsingAndNames) {
  EXPECT_EQ(parse_filter("linear").kind, FilterKind::trilinear);
  EXPECT_EQ(parse_filter("Hamming:7").width, 7.0);
  FilterSpec kb = parse_filter("kb:8:18");
  EXPECT_EQ(kb.kind, FilterKind::kaiser_bessel);
  EXPECT_EQ(kb.width, 8.0);
  EXPECT_EQ(kb.beta, 18.0);
  EXPECT_EQ(filter_name(parse_filter("sinc")), "sinc:5");
  EXPECT_THROW(parse_filter("gauss"), Error);
  EXPECT_THROW(parse_filter("kb:1"), Error);
  EXPECT_THROW(parse_filter("kb:x"), Error);
  EXPECT_THROW(parse_filter("nearest:3"), Error);
  // Beatty's beta for the default width (5) at twofold oversampling.
  EXPECT_NEAR(resolve_filter(parse_filter("kb"), 2.0).beta, 11.4410, 1e-3);  // width 5
}

}  // namespace
}  // namespace fvr
