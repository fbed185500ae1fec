// The filters' closed-form transforms against numerical quadrature of the kernels, and the
// kernels' basic properties.
#include <gtest/gtest.h>

#include <cstdio>

#include "common/filter_math.hpp"
#include "fvr/error.hpp"
#include "fvr/filter.hpp"

namespace fvr {
namespace {

TEST(Filter, ClosedFormTransformsMatchQuadrature) {
  for (FilterKind k : all_filter_kinds()) {
    FilterParams f = resolve_filter(FilterSpec{k}, 2.0);
    for (double x : {0.0, 0.1, 0.25, 0.4, 0.5, 0.75, 1.0}) {
      double closed = math::kernel_transform(f, x);
      double numeric = math::kernel_transform_numeric(f, x, 20000);
      EXPECT_NEAR(closed, numeric, 2e-6 * std::max(1.0, std::fabs(numeric)))
          << filter_name(FilterSpec{k}) << " at x=" << x;
    }
  }
}

TEST(Filter, FloatKernelsMatchDoubleKernels) {
  for (FilterKind k : all_filter_kinds()) {
    FilterParams f = resolve_filter(FilterSpec{k}, 2.0);
    for (double t = -8; t <= 8; t += 0.0371) {
      double d = math::kernel_weight_d(f, t);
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
      EXPECT_EQ(math::kernel_weight(f.kind, f.width, f.beta, g - static_cast<float>(j0 + f.taps)), 0.0f);
    }
  }
}

// The tap polynomials (filter_math.hpp, KernelPolynomials) against the kernel in double: every
// integer-width filter gets a fit, within the fit's tolerance of the kernel's peak at any offset,
// with the same first tap as first_tap(); non-integer widths get none (the direct path).
TEST(Filter, TapPolynomialsMatchTheKernel) {
  std::vector<FilterSpec> specs = {{FilterKind::nearest}, {FilterKind::trilinear},
                                   {FilterKind::hamming_sinc}, {FilterKind::hamming_sinc, 7},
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
        peak = std::max(peak, math::kernel_weight_d(f, t));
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
          const double ref = math::kernel_weight_d(f, static_cast<double>(g) - (j0 + t));
          worst = std::max(worst, std::fabs(w[t] - ref));
        }
      }
      // The fit's bound holds at its check points; between them and with the offset itself
      // rounded to float (an ulp of x moves a weight by up to ~2e-7), twice that.
      EXPECT_LE(worst, 2 * math::kKernelFitTolerance * peak)
          << filter_name(spec) << " pad " << pad << " degree " << K.degree;
    }
  }
  EXPECT_EQ(math::make_kernel_polynomials(resolve_filter({FilterKind::kaiser_bessel, 5.5}, 2.0)).taps,
            0);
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
