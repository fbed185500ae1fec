// The viewer's arcball math (pure, no GL) against rotations built independently by
// fvr/geometry.hpp, and the viewer core's input handlers.
#include <gtest/gtest.h>

#include <cmath>

#include "fvr/geometry.hpp"
#include "fvr/phantom.hpp"
#include "viewer/arcball.hpp"
#include "viewer/core.hpp"

namespace {

using fvr::Mat3;
using fvr::Vec3;

// Rotations here are products of a few double-precision rotations: 1e-12 is round-off.
constexpr double kTol = 1e-12;

double max_diff(const Mat3& a, const Mat3& b) {
  double m = 0;
  for (int i = 0; i < 9; ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

Vec3 apply(const Mat3& m, const Vec3& v) {
  return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
          m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}

TEST(Arcball, PointsOnTheSphere) {
  // Centre of an 800 x 600 window: the sphere's front pole (toward the viewer, -z).
  Vec3 p = fvr::viewer::arcball_point(400, 300, 800, 600);
  EXPECT_NEAR(p[0], 0, kTol);
  EXPECT_NEAR(p[1], 0, kTol);
  EXPECT_NEAR(p[2], -1, kTol);
  // Radius 300 (half the smaller side): 150 px right is sin = 1/2.
  p = fvr::viewer::arcball_point(550, 300, 800, 600);
  EXPECT_NEAR(p[0], 0.5, kTol);
  EXPECT_NEAR(p[2], -std::sqrt(0.75), kTol);
  // Outside the circle: on the rim, z = 0, unit length.
  p = fvr::viewer::arcball_point(800, 0, 800, 600);
  EXPECT_NEAR(p[2], 0, kTol);
  EXPECT_NEAR(p[0] * p[0] + p[1] * p[1], 1, kTol);
  EXPECT_GT(p[0], 0);
  EXPECT_LT(p[1], 0);  // up on the screen is -y
}

TEST(Arcball, RotationBetweenTakesAToB) {
  const Vec3 a{0.6, 0, -0.8}, b{0, 0.28, -0.96};
  const Mat3 q = fvr::viewer::rotation_between(a, b);
  const Vec3 qa = apply(q, a);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(qa[i], b[i], kTol);
  EXPECT_NEAR(fvr::determinant(q), 1, kTol);
  EXPECT_LT(max_diff(fvr::viewer::rotation_between(a, a), fvr::identity3()), kTol);
  const Mat3 half = fvr::viewer::rotation_between(a, {-a[0], -a[1], -a[2]});
  const Vec3 ha = apply(half, a);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(ha[i], -a[i], 1e-9);
}

// The documented drags (README, arcball.hpp): from the identity, a drag from the centre by
// r sin(theta) to the right is fvr render --view THETA,0; downwards it is --view 0,-THETA.
TEST(Arcball, DocumentedDragsAreRenderViews) {
  for (double theta : {10.0, 30.0, 60.0}) {
    const double d = 300 * std::sin(theta * M_PI / 180);
    const Mat3 right =
        fvr::viewer::arcball_drag(fvr::identity3(), 400, 300, 400 + d, 300, 800, 600);
    EXPECT_LT(max_diff(right, fvr::rotation_from_azimuth_elevation(theta, 0)), 1e-9) << theta;
    const Mat3 down = fvr::viewer::arcball_drag(fvr::identity3(), 400, 300, 400, 300 + d, 800, 600);
    EXPECT_LT(max_diff(down, fvr::rotation_from_azimuth_elevation(0, -theta)), 1e-9) << theta;
  }
  // From another view the drag composes on the right: R' = R * Q^T.
  const Mat3 r0 = fvr::rotation_from_euler_zyz(20, 35, -50);
  const Mat3 r1 = fvr::viewer::arcball_drag(r0, 400, 300, 550, 300, 800, 600);
  EXPECT_LT(max_diff(r1, fvr::multiply(r0, fvr::rotation_y(30))), 1e-9);
}

TEST(Arcball, ManyDragsStayRotations) {
  Mat3 r = fvr::identity3();
  for (int i = 0; i < 2000; ++i)
    r = fvr::viewer::arcball_drag(r, 400 + (i % 7) * 13, 300 - (i % 5) * 11, 420 + (i % 3) * 40,
                                  260 + (i % 11) * 9, 800, 600);
  EXPECT_NO_THROW(fvr::validate_rotation(r, 1e-12));
}

TEST(Arcball, Zoom) {
  EXPECT_DOUBLE_EQ(fvr::viewer::zoom_after_scroll(1.0, 1), 1.25);
  EXPECT_DOUBLE_EQ(fvr::viewer::zoom_after_scroll(1.0, -2), 0.64);
  EXPECT_DOUBLE_EQ(fvr::viewer::zoom_after_scroll(1.0, 100), 64.0);
}

// The core's handlers: the drag path the window and scripts share, and the documented keys.
TEST(ViewerCore, HandlersDoWhatTheKeysSay) {
  const fvr::Dims3 dims{16, 16, 16};
  const fvr::Vec3 spacing{1, 1, 1};
  auto loader = [&](const std::string&) {
    return fvr::sample_phantom(fvr::make_phantom("shepp-logan", dims, spacing), dims, spacing);
  };
  fvr::IntensityMap map;
  map.mode = fvr::MapMode::window;
  map.window = 4;
  map.level = 2;
  fvr::viewer::ViewerCore core("phantom:shepp-logan:16", loader, fvr::RenderOptions{},
                               fvr::identity3(), map);
  core.wait_idle();
  ASSERT_NE(core.renderer(), nullptr);
  core.set_window_size(800, 600);

  // A drag with intermediate moves ends where a direct one does (from the press point).
  core.mouse_press(400, 300);
  for (int x = 410; x <= 550; x += 10) core.mouse_move(x, 300 + (x % 20));
  core.mouse_move(550, 300);
  core.mouse_release();
  EXPECT_LT(max_diff(core.view(), fvr::rotation_from_azimuth_elevation(30, 0)), 1e-9);
  core.mouse_move(700, 100);  // no button: nothing
  EXPECT_LT(max_diff(core.view(), fvr::rotation_from_azimuth_elevation(30, 0)), 1e-9);
  core.scroll(1);
  EXPECT_DOUBLE_EQ(core.zoom(), 1.25);
  core.key('r');
  EXPECT_LT(max_diff(core.view(), fvr::identity3()), kTol);
  EXPECT_DOUBLE_EQ(core.zoom(), 1.0);

  core.key('f');  // kb (the default, the last kind) -> the first, nearest
  core.key('p');  // 2 -> 3
  core.key('c');  // compensation off
  core.wait_idle();
  EXPECT_EQ(core.requested_options().filter.kind, fvr::FilterKind::nearest);
  EXPECT_DOUBLE_EQ(core.requested_options().pad, 3.0);
  EXPECT_FALSE(core.requested_options().compensate);
  const std::string d = core.renderer()->description();
  EXPECT_NE(d.find("nearest"), std::string::npos) << d;
  EXPECT_NE(d.find("pad 3"), std::string::npos) << d;

  // Mapping keys, checked on the transform the shader gets.
  fvr::IntensityTransform t = core.transform();
  EXPECT_DOUBLE_EQ(t.a, 0.25);
  EXPECT_DOUBLE_EQ(t.b, 0.0);
  core.key(']');  // window / 1.25: contrast up
  EXPECT_DOUBLE_EQ(core.transform().a, 0.25 * 1.25);
  core.key('m');  // to scale: the same picture
  t = core.transform();
  EXPECT_DOUBLE_EQ(t.a, 0.25 * 1.25);
  EXPECT_DOUBLE_EQ(t.b, 0.0);
  core.key('i');
  EXPECT_TRUE(core.transform().invert);
  EXPECT_EQ(core.key('x'), "");  // not a key of the viewer
  core.key('q');
  EXPECT_TRUE(core.quit_requested);
}

}  // namespace
