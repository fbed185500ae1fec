// Rotations, angle forms and detector defaults against hand-derived values.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "fvr/error.hpp"
#include "fvr/geometry.hpp"
#include "fvr/volume.hpp"
#include "test_util.hpp"

namespace fvr {
namespace {

void expect_matrix_near(const Mat3& a, const Mat3& b, double tol = 1e-12) {
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(a[i], b[i], tol) << "element " << i;
}

TEST(Geometry, AxisViewsFollowTheDocumentedConvention) {
  // Columns: u, v, ray.
  expect_matrix_near(rotation_for_axis("z"), identity3());
  Mat3 y = rotation_for_axis("y");
  EXPECT_EQ(column(y, 0), (Vec3{1, 0, 0}));
  EXPECT_EQ(column(y, 1), (Vec3{0, 0, 1}));
  EXPECT_EQ(column(y, 2), (Vec3{0, -1, 0}));
  Mat3 x = rotation_for_axis("x");
  EXPECT_EQ(column(x, 0), (Vec3{0, 1, 0}));
  EXPECT_EQ(column(x, 1), (Vec3{0, 0, 1}));
  EXPECT_EQ(column(x, 2), (Vec3{1, 0, 0}));
  Mat3 mz = rotation_for_axis("-z");
  EXPECT_EQ(column(mz, 0), (Vec3{-1, 0, 0}));
  EXPECT_EQ(column(mz, 2), (Vec3{0, 0, -1}));
  for (const char* a : {"x", "y", "z", "-x", "-y", "-z"})
    EXPECT_NO_THROW(validate_rotation(rotation_for_axis(a)));
  EXPECT_THROW(rotation_for_axis("w"), Error);
}

TEST(Geometry, TurntableAndEulerForms) {
  // Azimuth 90 about y: the ray (+z) turns to +x, u (+x) to -z.
  Mat3 r = rotation_from_azimuth_elevation(90, 0);
  Vec3 ray = column(r, 2), u = column(r, 0);
  EXPECT_NEAR(ray[0], 1, 1e-12);
  EXPECT_NEAR(u[2], -1, 1e-12);
  // Elevation 90 about x after azimuth 0: the ray (+z) turns to -y, v (+y) to +z.
  Mat3 e = rotation_from_azimuth_elevation(0, 90);
  EXPECT_NEAR(column(e, 2)[1], -1, 1e-12);
  EXPECT_NEAR(column(e, 1)[2], 1, 1e-12);
  // ZYZ with beta = 0 is a rotation about z by alpha + gamma.
  expect_matrix_near(rotation_from_euler_zyz(20, 0, 30), rotation_z(50));
  auto views = turntable(8, 15);
  ASSERT_EQ(views.size(), 8u);
  for (const auto& v : views) EXPECT_NO_THROW(validate_rotation(v));
  expect_matrix_near(views[2], rotation_from_azimuth_elevation(90, 15));
  EXPECT_THROW(turntable(0), Error);
}

TEST(Geometry, InvalidRotationsAreRejected) {
  Mat3 scaled = identity3();
  scaled[0] = 1.01;
  EXPECT_THROW(validate_rotation(scaled), Error);
  Mat3 reflection = {-1, 0, 0, 0, 1, 0, 0, 0, 1};
  EXPECT_THROW(validate_rotation(reflection), Error);
  Mat3 nan = identity3();
  nan[4] = std::nan("");
  EXPECT_THROW(validate_rotation(nan), Error);
}

TEST(Geometry, RotationFileIsParsedAndValidated) {
  test::TempDir dir;
  {
    std::ofstream f(dir.file("r.txt"));
    f << "# two views\n1 0 0 0 1 0 0 0 1\n0,0,1, 1,0,0, 0,1,0  # axis x\n";
  }
  auto r = read_rotations(dir.file("r.txt"));
  ASSERT_EQ(r.size(), 2u);
  expect_matrix_near(r[1], rotation_for_axis("x"));
  {
    std::ofstream f(dir.file("bad.txt"));
    f << "1 0 0 0 1 0 0 0 2\n";
  }
  EXPECT_THROW(read_rotations(dir.file("bad.txt")), Error);
  {
    std::ofstream f(dir.file("short.txt"));
    f << "1 0 0 0 1 0 0 0\n";
  }
  EXPECT_THROW(read_rotations(dir.file("short.txt")), Error);
  EXPECT_THROW(read_rotations(dir.file("missing.txt")), Error);
}

TEST(Geometry, DetectorDefaultsCoverTheLargestExtent) {
  Volume v;
  v.dims = {40, 30, 20};
  v.spacing = {1.0, 2.0, 0.5};
  Detector d = resolve_detector({}, v);
  EXPECT_DOUBLE_EQ(d.du, 0.5);
  EXPECT_DOUBLE_EQ(d.dv, 0.5);
  EXPECT_EQ(d.width, 120);  // 30 * 2.0 / 0.5
  EXPECT_EQ(d.height, 120);
  Detector e = resolve_detector({10, 0, 2.0, 0}, v);
  EXPECT_EQ(e.width, 10);
  EXPECT_EQ(e.height, 30);
  EXPECT_DOUBLE_EQ(e.dv, 2.0);
  EXPECT_THROW(resolve_detector({-1, 0, 0, 0}, v), Error);
}

TEST(Geometry, WorldViewsUseTheHeaderDirection) {
  // A header whose grid x axis points along world -x and y along world -y (LPS-RAS flip).
  Mat3 dir = {-1, 0, 0, 0, -1, 0, 0, 0, 1};
  Mat3 r = grid_rotation_from_world(dir, identity3());
  EXPECT_EQ(column(r, 0), (Vec3{-1, 0, 0}));
  Mat3 reflect = {-1, 0, 0, 0, 1, 0, 0, 0, 1};
  EXPECT_THROW(grid_rotation_from_world(reflect, identity3()), Error);
}

}  // namespace
}  // namespace fvr
