// The default renderer (RenderOptions{}: Kaiser-Bessel 5, pad 2, compensated) against references
// it cannot share bugs with, on content that fills its box the way users' data does:
//   - the analytic line integrals of Gaussians near the faces and corners of an odd,
//     non-cubic, anisotropic grid (box_gaussian_phantom), axis and oblique views;
//   - the converged Fourier render (widest kernel, most padding: kb:8 at pad 3) of real CTs.
// And the band-edge rule (slice_math.hpp, band_edge_weight) against the direct sum along an axis.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "fvr/io.hpp"
#include "fvr/phantom.hpp"
#include "fvr/renderer.hpp"
#include "test_util.hpp"
#include "tolerances.hpp"

namespace fvr {
namespace {

// Axis views (the common radiographs: every Nyquist edge of the slice is on the grid) and
// oblique ones.
std::vector<Mat3> accuracy_views() {
  std::vector<Mat3> v;
  for (const char* axis : {"x", "y", "z", "-x", "-y", "-z"}) v.push_back(rotation_for_axis(axis));
  v.push_back(rotation_from_azimuth_elevation(30, 20));
  v.push_back(rotation_from_azimuth_elevation(45, 35.264));
  v.push_back(rotation_from_azimuth_elevation(90, 0));  // a turntable view: plane holds z
  v.push_back(rotation_from_euler_zyz(200, 63, 11));
  return v;
}

struct Worst {
  double error = 0;
  std::string view;
};

Worst worst_against(Renderer& r, const std::vector<Mat3>& views,
                    const std::function<Image(const Mat3&)>& reference) {
  Worst w;
  for (std::size_t i = 0; i < views.size(); ++i) {
    const double e = test::rel_l2(r.render(views[i]).pixels, reference(views[i]).pixels);
    if (e > w.error) w = {e, "view " + std::to_string(i)};
  }
  return w;
}

RenderOptions converged_options() {
  RenderOptions o;
  o.filter = {FilterKind::kaiser_bessel, 8};
  o.pad = 3;
  return o;
}

class BoxFilling : public ::testing::Test {
 protected:
  void SetUp() override {
    phantom_ = box_gaussian_phantom(dims_, spacing_);
    volume_ = sample_phantom(phantom_, dims_, spacing_);
  }
  Image analytic(const Renderer& r, const Mat3& view) const {
    return analytic_projection(phantom_, view, r.detector());
  }
  const Dims3 dims_{45, 38, 51};
  const Vec3 spacing_{1.0, 1.3, 0.7};
  Phantom phantom_;
  Volume volume_;
};

TEST_F(BoxFilling, DefaultMatchesTheAnalyticProjections) {
  auto r = make_renderer(volume_, RenderOptions{});
  const Worst w =
      worst_against(*r, accuracy_views(), [&](const Mat3& v) { return analytic(*r, v); });
  std::printf("default (%s) vs analytic, box-filling Gaussians: worst %.2e (%s)\n",
              r->description().c_str(), w.error, w.view.c_str());
  EXPECT_LE(w.error, test::tol::kDefaultVsAnalyticGaussians) << w.view;
}

TEST_F(BoxFilling, DefaultMatchesTheConvergedRender) {
  auto r = make_renderer(volume_, RenderOptions{});
  auto ref = make_renderer(volume_, converged_options());
  const Worst w =
      worst_against(*r, accuracy_views(), [&](const Mat3& v) { return ref->render(v); });
  std::printf("default vs converged (kb:8 pad 3), box-filling Gaussians: worst %.2e (%s)\n",
              w.error, w.view.c_str());
  EXPECT_LE(w.error, test::tol::kDefaultVsConverged) << w.view;
}

// Issue 10: with the default filter, compensation never makes a view worse (Kaiser-Bessel's
// apodisation is undone only by it; an interpolating filter on an axis view would be made worse).
TEST_F(BoxFilling, CompensationNeverMakesADefaultViewWorse) {
  RenderOptions raw;
  raw.compensate = false;
  auto with = make_renderer(volume_, RenderOptions{});
  auto without = make_renderer(volume_, raw);
  for (const Mat3& v : accuracy_views()) {
    const Image ref = analytic(*with, v);
    const double a = test::rel_l2(with->render(v).pixels, ref.pixels);
    const double b = test::rel_l2(without->render(v).pixels, ref.pixels);
    EXPECT_LT(a, b) << "compensated " << a << " raw " << b;
  }
}

// The fast mode stays what the README says it is: compensated trilinear at pad 2, worse than
// the default by orders of magnitude on box-filling content, but bounded.
TEST_F(BoxFilling, TrilinearIsTheBoundedFastMode) {
  RenderOptions o;
  o.filter = {FilterKind::trilinear};
  auto r = make_renderer(volume_, o);
  const Worst w =
      worst_against(*r, accuracy_views(), [&](const Mat3& v) { return analytic(*r, v); });
  std::printf("trilinear vs analytic, box-filling Gaussians: worst %.2e (%s)\n", w.error,
              w.view.c_str());
  EXPECT_LE(w.error, test::tol::kTrilinearBoxFilling) << w.view;
}

// The band-edge rule (slice_math.hpp, band_edge_weight). With pixels of half a voxel an axis
// view meets the Nyquist planes g_i = +-P_i/2 at two different samples of the 2D DFT; at the
// voxel positions (every other pixel) the exact projection of the trigonometric interpolant is
// the direct sum of the voxels along the ray. Counting the Nyquist coefficient on both samples
// gave 1.3e-2 (random voxels, kb:8 and trilinear alike); half on each, 7e-7 and 1.5e-7.
// Random voxels, because band-limited content has no energy at Nyquist to show it.
TEST(BandEdge, HalfVoxelPixelsOfAnAxisViewEqualTheDirectSum) {
  struct Case {
    Dims3 dims;
    Vec3 spacing;
    const char* axis;
  };
  const Case cases[] = {{{32, 32, 32}, {1, 1, 1}, "z"},
                        {{32, 32, 32}, {1, 1, 1}, "x"},
                        {{32, 32, 21}, {1, 1, 1.3}, "z"}};  // odd along the ray, anisotropic
  struct Mode {
    FilterSpec filter;
    bool compensate;
    double tol;
  };
  const Mode modes[] = {
      {{FilterKind::kaiser_bessel, 8}, true, test::tol::kAxisAlignedKaiserBessel8},
      {{FilterKind::trilinear}, false, test::tol::kAxisAligned}};
  for (const Case& c : cases) {
    const Volume v = test::random_volume(c.dims, c.spacing, 9);
    const Mat3 r = rotation_for_axis(c.axis);
    // u, v along +(two grid axes) of unit spacing and 32 voxels: voxel i sits at pixel 2 i.
    int au = 0, av = 0, ax = 0;
    for (int i = 0; i < 3; ++i) {
      if (std::fabs(r[3 * i + 0]) > 0.5) au = i;
      if (std::fabs(r[3 * i + 1]) > 0.5) av = i;
      if (std::fabs(r[3 * i + 2]) > 0.5) ax = i;
    }
    std::vector<float> ref(32 * 32, 0.0f), got(32 * 32);
    for (std::int64_t b = 0; b < 32; ++b)
      for (std::int64_t a = 0; a < 32; ++a) {
        double sum = 0;
        for (std::int64_t t = 0; t < c.dims[ax]; ++t) {
          std::int64_t idx[3];
          idx[au] = a;  // u and v point along +axis for these views
          idx[av] = b;
          idx[ax] = t;
          sum += v.at(idx[0], idx[1], idx[2]);
        }
        ref[static_cast<std::size_t>(b * 32 + a)] = static_cast<float>(sum * c.spacing[ax]);
      }
    for (const Mode& m : modes) {
      RenderOptions o;
      o.filter = m.filter;
      o.compensate = m.compensate;
      o.full_period = true;
      o.detector = {64, 64, 0.5, 0.5};
      const Image img = make_renderer(v, o)->render(r);
      for (int b = 0; b < 32; ++b)
        for (int a = 0; a < 32; ++a)
          got[static_cast<std::size_t>(b * 32 + a)] =
              img.pixels[static_cast<std::size_t>(2 * b) * 64 + 2 * a];
      const double e = test::rel_l2(got, ref);
      std::printf("half-voxel pixels, axis %s, %s%s: %.2e\n", c.axis, filter_name(m.filter).c_str(),
                  m.compensate ? "" : " uncompensated", e);
      EXPECT_LE(e, m.tol) << c.axis << " " << filter_name(m.filter);
    }
  }
}

TEST(DefaultAccuracy, RealCtWithinOneThousandthOfTheConvergedRender) {
  const std::string dir = test::data_dir();
  int tested = 0;
  for (const char* rel : {"ct_head_vtk_quarter/quarter.nhdr", "ct_chest_lidc2/LIDC2.mha"}) {
    const std::string path = dir.empty() ? "" : dir + "/" + rel;
    if (dir.empty() || !std::filesystem::exists(path)) continue;
    const Volume v = read_volume(path);
    auto r = make_renderer(v, RenderOptions{});
    auto ref = make_renderer(v, converged_options());
    const Worst w =
        worst_against(*r, accuracy_views(), [&](const Mat3& m) { return ref->render(m); });
    std::printf("default vs converged, %s: worst %.2e (%s)\n", rel, w.error, w.view.c_str());
    EXPECT_LE(w.error, test::tol::kDefaultVsConverged) << rel << " " << w.view;
    ++tested;
  }
  if (tested == 0) GTEST_SKIP() << "real CTs not found (shared data absent)";
}

}  // namespace
}  // namespace fvr
