// The filters' closed-form transforms against numerical quadrature of the kernels, and the
// kernels' basic properties.
#include <gtest/gtest.h>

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
  // Beatty's beta for width 6 at twofold oversampling.
  EXPECT_NEAR(resolve_filter(parse_filter("kb"), 2.0).beta, 11.4410, 1e-3);  // width 5
}

}  // namespace
}  // namespace fvr
