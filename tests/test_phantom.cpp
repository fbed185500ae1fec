// Analytic phantoms. Every check is against a reference computed another way: quadrature of an
// independently written integrand, Poisson summation of samples, closed-form masses, or the
// Shepp-Logan table re-evaluated in its own normalised coordinates.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "fvr/error.hpp"
#include "fvr/geometry.hpp"
#include "fvr/phantom.hpp"
#include "test_util.hpp"
#include "tolerances.hpp"

namespace fvr {
namespace {

constexpr double kPi = std::numbers::pi;

double dot3(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

Vec3 add(const Vec3& a, const Vec3& b, double s = 1.0) {
  return {a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]};
}

Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3 v{n(rng), n(rng), n(rng)};
  const double l = std::sqrt(dot3(v, v));
  return {v[0] / l, v[1] / l, v[2] / l};
}

// Rodrigues' rotation about a unit axis; written here so the tests do not lean on geometry.cpp.
Mat3 axis_angle(const Vec3& k, double rad) {
  const double c = std::cos(rad), s = std::sin(rad), t = 1.0 - c;
  return {t * k[0] * k[0] + c,        t * k[0] * k[1] - s * k[2], t * k[0] * k[2] + s * k[1],
          t * k[0] * k[1] + s * k[2], t * k[1] * k[1] + c,        t * k[1] * k[2] - s * k[0],
          t * k[0] * k[2] - s * k[1], t * k[1] * k[2] + s * k[0], t * k[2] * k[2] + c};
}

Vec3 col(const Mat3& m, int c) { return {m[c], m[3 + c], m[6 + c]}; }

double gaussian_formula(const Gaussian& g, const Vec3& x) {
  double q = 0.0;
  for (int a = 0; a < 3; ++a) q += std::pow((x[a] - g.centre[a]) / g.sigma[a], 2);
  return g.amplitude * std::exp(-0.5 * q);
}

// The ellipsoids' density at x, written here (not Phantom::value): x is inside an ellipsoid when
// its coordinates along the ellipsoid's axes (the rotation's columns, as EllipsoidAlongOwnAxis
// checks), over the semi-axes, have norm at most 1; densities add.
double ellipsoid_formula(const Phantom& ph, const Vec3& x) {
  double v = 0.0;
  for (const Ellipsoid& e : ph.ellipsoids) {
    const Vec3 w{x[0] - e.centre[0], x[1] - e.centre[1], x[2] - e.centre[2]};
    double r2 = 0.0;
    for (int j = 0; j < 3; ++j) {
      const double y = dot3(col(e.rotation, j), w) / e.semi_axes[j];
      r2 += y * y;
    }
    if (r2 <= 1.0) v += e.density;
  }
  return v;
}

double gaussian_mass(const Phantom& ph) {
  double m = 0.0;
  for (const Gaussian& g : ph.gaussians)
    m += g.amplitude * std::pow(2.0 * kPi, 1.5) * g.sigma[0] * g.sigma[1] * g.sigma[2];
  return m;
}

// The radius the Gaussian phantom promises to stay within: one voxel inside every box face,
// measured from the default centre (voxel floor(n/2)).
double usable_radius(const Dims3& dims, const Vec3& s) {
  double r = 1e300;
  for (int a = 0; a < 3; ++a) {
    const double c = static_cast<double>(dims[a] / 2);
    const double lo = (c + 0.5) * s[a], hi = (static_cast<double>(dims[a]) - 0.5 - c) * s[a];
    r = std::min(r, std::min(lo, hi) - s[a]);
  }
  return r;
}

double sum_voxels(const Volume& v) {
  double s = 0.0;
  for (float x : v.data) s += x;
  return s;
}

// ---- Gaussians ------------------------------------------------------------------------------

TEST(Phantom, GaussianValueMatchesFormula) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-3.0, 3.0), sg(0.4, 3.0), amp(0.2, 2.0);
  Phantom ph;
  for (int g = 0; g < 4; ++g)
    ph.gaussians.push_back({{u(rng), u(rng), u(rng)}, {sg(rng), sg(rng), sg(rng)}, amp(rng)});
  for (int t = 0; t < 200; ++t) {
    const Vec3 p{u(rng), u(rng), u(rng)};
    double ref = 0.0;
    for (const Gaussian& g : ph.gaussians) ref += gaussian_formula(g, p);
    EXPECT_NEAR(ph.value(p), ref, 1e-14 * std::max(ref, 1e-300));
  }
}

// The trapezoid rule on a smooth, fast-decaying integrand is spectrally accurate: with a step
// of a quarter of the smallest sigma its error is ~exp(-2 pi^2 16), so the reference is exact
// to rounding and knows nothing of the closed form.
TEST(Phantom, GaussianLineIntegralMatchesQuadrature) {
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(-1.0, 1.0), sg(0.5, 4.0), amp(0.1, 3.0);
  double worst = 0.0;
  for (int t = 0; t < 60; ++t) {
    Gaussian g{{5 * u(rng), 5 * u(rng), 5 * u(rng)}, {sg(rng), sg(rng), sg(rng)}, amp(rng)};
    Phantom ph;
    ph.gaussians.push_back(g);
    const double smin = std::min({g.sigma[0], g.sigma[1], g.sigma[2]});
    const double smax = std::max({g.sigma[0], g.sigma[1], g.sigma[2]});
    const Vec3 d = random_unit(rng);
    // A point within ~2.5 sigma of the centre, moved along the line so that p is not special.
    Vec3 p{g.centre[0] + 2.5 * smax * u(rng), g.centre[1] + 2.5 * smax * u(rng),
           g.centre[2] + 2.5 * smax * u(rng)};
    p = add(p, d, 7.0 * u(rng));
    const double t0 = -dot3(add(p, g.centre, -1.0), d);  // Euclidean closest approach
    const double half = 16.0 * smax + 10.0, h = smin / 4.0;
    const int n = static_cast<int>(std::ceil(2.0 * half / h));
    double ref = 0.0;
    for (int i = 0; i <= n; ++i) {
      const double w = (i == 0 || i == n) ? 0.5 : 1.0;
      ref += w * gaussian_formula(g, add(p, d, t0 - half + i * h));
    }
    ref *= h;
    const double got = ph.line_integral(p, d);
    ASSERT_GT(ref, 1e-200);
    worst = std::max(worst, std::abs(got - ref) / ref);
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(Phantom, GaussianLineIntegralIgnoresDirectionLength) {
  Phantom ph;
  ph.gaussians.push_back({{1, -2, 0.5}, {1.5, 0.7, 2.2}, 1.3});
  const Vec3 p{0.3, -1.1, 2.0}, d{0.48, -0.6, 0.64};  // |d| = 1
  EXPECT_NEAR(ph.line_integral(p, {3 * d[0], 3 * d[1], 3 * d[2]}), ph.line_integral(p, d), 1e-14);
  EXPECT_THROW(ph.line_integral(p, {0, 0, 0}), Error);
}

// ---- ellipsoids -----------------------------------------------------------------------------

// Midpoint quadrature of the density written here (ellipsoid_formula; quadrature of value()
// would share its bugs): each boundary crossing of each ellipsoid errs by at most half a step
// times its density.
TEST(Phantom, EllipsoidChordMatchesQuadrature) {
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> u(-1.0, 1.0), ax(0.3, 1.5), ang(0.0, 2.0 * kPi);
  for (int t = 0; t < 24; ++t) {
    Phantom ph;
    const int count = 1 + t % 3;  // overlapping ellipsoids: densities add
    double dens = 0.0;
    for (int e = 0; e < count; ++e) {
      Ellipsoid el;
      el.centre = {0.4 * u(rng), 0.4 * u(rng), 0.4 * u(rng)};
      el.semi_axes = {ax(rng), ax(rng), ax(rng)};
      el.rotation = axis_angle(random_unit(rng), ang(rng));
      el.density = u(rng) + (u(rng) > 0 ? 1.5 : -1.5);
      dens += std::abs(el.density);
      ph.ellipsoids.push_back(el);
    }
    const Vec3 d = random_unit(rng);
    const Vec3 p{0.6 * u(rng), 0.6 * u(rng), 0.6 * u(rng)};
    const double half = 3.0, h = 1e-4;
    const int n = static_cast<int>(2.0 * half / h);
    double ref = 0.0;
    for (int i = 0; i < n; ++i) ref += ellipsoid_formula(ph, add(p, d, -half + (i + 0.5) * h));
    ref *= h;
    EXPECT_NEAR(ph.line_integral(p, d), ref, 2.0 * 0.5 * h * dens + 1e-12) << "line " << t;
  }
}

TEST(Phantom, SphereChordsAreExact) {
  std::mt19937_64 rng(14);
  Phantom ph;
  const double r = 2.5, rho = 0.7;
  ph.ellipsoids.push_back({{1.0, -2.0, 0.5}, {r, r, r}, identity3(), rho});
  for (int t = 0; t < 20; ++t) {
    const Vec3 d = random_unit(rng);
    // Any point of a line through the centre gives the diameter.
    const Vec3 p = add(ph.ellipsoids[0].centre, d, 3.7 * (t - 10) / 10.0);
    EXPECT_NEAR(ph.line_integral(p, d), 2.0 * r * rho, 1e-13);
  }
  // Tangent and missing lines: exactly nothing.
  Phantom unit_sphere;
  unit_sphere.ellipsoids.push_back({{0, 0, 0}, {1, 1, 1}, identity3(), 1.0});
  EXPECT_EQ(unit_sphere.line_integral({0, 1, 0}, {1, 0, 0}), 0.0);
  EXPECT_EQ(unit_sphere.line_integral({0, 0, -1}, {0, 1, 0}), 0.0);
  EXPECT_EQ(unit_sphere.line_integral({0, 1.5, 0}, {1, 0, 0}), 0.0);
  EXPECT_EQ(ph.line_integral({10, 10, 10}, {0, 0, 1}), 0.0);
  // A chord at distance q from the centre of a sphere: 2 sqrt(r^2 - q^2).
  EXPECT_NEAR(ph.line_integral({1.0 + 1.5, -2.0, 0.5}, {0, 1, 0}),
              2.0 * std::sqrt(r * r - 2.25) * rho, 1e-13);
}

// A rotated, elongated ellipsoid along one of its own axes gives twice that semi-axis.
TEST(Phantom, EllipsoidAlongOwnAxis) {
  const Mat3 a = axis_angle({0.0, 0.6, 0.8}, 0.9);
  Phantom ph;
  ph.ellipsoids.push_back({{0.2, 0.1, -0.3}, {0.5, 1.2, 2.0}, a, 1.0});
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(ph.line_integral(ph.ellipsoids[0].centre, col(a, c)),
                2.0 * ph.ellipsoids[0].semi_axes[c], 1e-13);
}

// ---- the Gaussian phantom -------------------------------------------------------------------

struct Grid {
  Dims3 dims;
  Vec3 spacing;
};

const std::vector<Grid>& constraint_grids() {
  static const std::vector<Grid> g = {
      {{64, 64, 64}, {1, 1, 1}},         {{64, 48, 40}, {1, 1.5, 2}},
      {{23, 23, 23}, {1, 1, 1}},         {{24, 24, 24}, {0.5, 0.5, 0.5}},
      {{45, 52, 37}, {1.2, 0.9, 1.0}},   {{256, 256, 256}, {1, 1, 1}},
      {{128, 96, 200}, {0.5, 0.7, 0.3}}, {{30, 100, 40}, {2, 0.5, 1.5}},
      {{512, 512, 64}, {0.4, 0.4, 2.5}},
  };
  return g;
}

TEST(Phantom, GaussianPhantomConstraints) {
  for (const Grid& gr : constraint_grids()) {
    SCOPED_TRACE(::testing::Message() << gr.dims[0] << "x" << gr.dims[1] << "x" << gr.dims[2]);
    const Phantom ph = gaussian_phantom(gr.dims, gr.spacing);
    const double radius = usable_radius(gr.dims, gr.spacing);
    ASSERT_GE(ph.gaussians.size(), 6u);
    EXPECT_TRUE(ph.ellipsoids.empty());
    for (const Gaussian& g : ph.gaussians) {
      EXPECT_GT(g.amplitude, 0.0);
      for (int a = 0; a < 3; ++a) {
        EXPECT_GE(g.sigma[a], 2.5 * gr.spacing[a] * (1 - 1e-12));
        // centre +- 4 sigma along each axis stays in the sphere.
        for (double sgn : {-1.0, 1.0}) {
          Vec3 q = g.centre;
          q[a] += sgn * 4.0 * g.sigma[a];
          EXPECT_LE(std::sqrt(dot3(q, q)), radius * (1 + 1e-12));
        }
      }
      // Where the grid has room the clearance is 5 sigma (tails below ~1e-7); else centred.
      const double smax = std::max({g.sigma[0], g.sigma[1], g.sigma[2]});
      if (5.0 * smax <= radius) {
        for (int a = 0; a < 3; ++a)
          for (double sgn : {-1.0, 1.0}) {
            Vec3 q = g.centre;
            q[a] += sgn * 5.0 * g.sigma[a];
            EXPECT_LE(std::sqrt(dot3(q, q)), radius * (1 + 1e-12));
          }
      } else {
        EXPECT_EQ(dot3(g.centre, g.centre), 0.0);
      }
    }
  }
}

TEST(Phantom, GaussianPhantomIsDeterministicAndDistinct) {
  const Phantom a = gaussian_phantom({64, 48, 40}, {1, 1.5, 2});
  const Phantom b = gaussian_phantom({64, 48, 40}, {1, 1.5, 2});
  ASSERT_EQ(a.gaussians.size(), b.gaussians.size());
  for (std::size_t i = 0; i < a.gaussians.size(); ++i) {
    EXPECT_EQ(a.gaussians[i].centre, b.gaussians[i].centre);
    EXPECT_EQ(a.gaussians[i].sigma, b.gaussians[i].sigma);
    EXPECT_EQ(a.gaussians[i].amplitude, b.gaussians[i].amplitude);
  }
  // Different amplitudes and some anisotropic sigmas.
  std::vector<double> amps;
  int anisotropic = 0;
  for (const Gaussian& g : a.gaussians) {
    amps.push_back(g.amplitude);
    if (std::abs(g.sigma[0] - g.sigma[1]) > 1e-9 || std::abs(g.sigma[1] - g.sigma[2]) > 1e-9)
      ++anisotropic;
  }
  std::sort(amps.begin(), amps.end());
  EXPECT_EQ(std::adjacent_find(amps.begin(), amps.end()), amps.end());
  EXPECT_GE(anisotropic, 2);
}

// No axis flip or swap maps the sampled phantom onto itself, so a mirrored or transposed
// render cannot pass a comparison against it.
TEST(Phantom, GaussianPhantomIsAsymmetric) {
  const Dims3 dims{64, 64, 64};
  const Phantom ph = gaussian_phantom(dims, {1, 1, 1});
  const Volume v = sample_phantom(ph, dims, {1, 1, 1});
  // Index maps about the default centre (32): i -> 64 - i stays in range for i >= 1.
  auto remapped = [&](auto map) {
    std::vector<float> a, b;
    for (int k = 1; k < 64; ++k)
      for (int j = 1; j < 64; ++j)
        for (int i = 1; i < 64; ++i) {
          std::array<int, 3> m = map(std::array<int, 3>{i, j, k});
          a.push_back(v.at(m[0], m[1], m[2]));
          b.push_back(v.at(i, j, k));
        }
    return test::rel_l2(a, b);
  };
  using I3 = std::array<int, 3>;
  EXPECT_GT(remapped([](I3 p) { return I3{64 - p[0], p[1], p[2]}; }), 0.05);
  EXPECT_GT(remapped([](I3 p) { return I3{p[0], 64 - p[1], p[2]}; }), 0.05);
  EXPECT_GT(remapped([](I3 p) { return I3{p[0], p[1], 64 - p[2]}; }), 0.05);
  EXPECT_GT(remapped([](I3 p) { return I3{p[1], p[0], p[2]}; }), 0.05);
  EXPECT_GT(remapped([](I3 p) { return I3{p[0], p[2], p[1]}; }), 0.05);
  EXPECT_GT(remapped([](I3 p) { return I3{p[2], p[1], p[0]}; }), 0.05);
}

TEST(Phantom, GaussianPhantomTooSmallThrows) {
  for (const Dims3& d : {Dims3{22, 64, 64}, Dims3{64, 64, 20}, Dims3{8, 8, 8}}) {
    try {
      gaussian_phantom(d, {1, 1, 1});
      ADD_FAILURE() << "no throw for " << d[0] << "x" << d[1] << "x" << d[2];
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("at least"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(gaussian_phantom({0, 64, 64}, {1, 1, 1}), Error);
  EXPECT_THROW(gaussian_phantom({64, 64, 64}, {1, -1, 1}), Error);
}

TEST(Phantom, SampleGeometry) {
  const Dims3 dims{45, 52, 37};
  const Vec3 s{1.2, 0.9, 1.0};
  const Phantom ph = gaussian_phantom(dims, s);
  const Volume v = sample_phantom(ph, dims, s);
  EXPECT_EQ(v.dims, dims);
  EXPECT_EQ(v.spacing, s);
  EXPECT_EQ(v.data.size(), v.voxel_count());
  EXPECT_DOUBLE_EQ(v.origin[0], -22 * 1.2);
  EXPECT_DOUBLE_EQ(v.origin[1], -26 * 0.9);
  EXPECT_DOUBLE_EQ(v.origin[2], -18 * 1.0);
  for (auto ijk : {std::array<int, 3>{22, 26, 18}, std::array<int, 3>{0, 0, 0},
                   std::array<int, 3>{30, 11, 25}, std::array<int, 3>{44, 51, 36}}) {
    const Vec3 p{(ijk[0] - 22) * 1.2, (ijk[1] - 26) * 0.9, (ijk[2] - 18) * 1.0};
    double ref = 0.0;
    for (const Gaussian& g : ph.gaussians) ref += gaussian_formula(g, p);
    EXPECT_NEAR(v.at(ijk[0], ijk[1], ijk[2]), ref, 1e-7 * std::abs(ref) + 1e-30);
  }
  EXPECT_THROW(sample_phantom(ph, {0, 4, 4}, s), Error);
  EXPECT_THROW(sample_phantom(ph, {4, 4, 4}, {1, 0, 1}), Error);
  EXPECT_THROW(sample_phantom(ph, {4, 4, 4}, {1, NAN, 1}), Error);
}

// Sums of samples of a band-limited function equal its integral (Poisson summation), so the
// z sum of the sampled phantom is its exact line integral along z.
TEST(Phantom, SampledZSumEqualsAnalyticProjection) {
  for (const Grid& gr : {Grid{{64, 48, 40}, {1, 1.5, 2}}, Grid{{45, 52, 37}, {1.2, 0.9, 1.0}}}) {
    const Phantom ph = gaussian_phantom(gr.dims, gr.spacing);
    const Volume v = sample_phantom(ph, gr.dims, gr.spacing);
    const int nx = static_cast<int>(gr.dims[0]), ny = static_cast<int>(gr.dims[1]);
    std::vector<float> sum(static_cast<std::size_t>(nx) * ny);
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        double s = 0.0;
        for (int k = 0; k < gr.dims[2]; ++k) s += v.at(i, j, k);
        sum[static_cast<std::size_t>(i + nx * j)] = static_cast<float>(s * gr.spacing[2]);
      }
    const Image img =
        analytic_projection(ph, identity3(), Detector{nx, ny, gr.spacing[0], gr.spacing[1]});
    EXPECT_EQ(img.width, nx);
    EXPECT_EQ(img.height, ny);
    EXPECT_EQ(img.du, gr.spacing[0]);
    EXPECT_EQ(img.dv, gr.spacing[1]);
    EXPECT_LT(test::rel_l2(sum, img.pixels), 1e-6) << gr.dims[0] << "x" << gr.dims[1];
  }
}

TEST(Phantom, TotalMass) {
  const Dims3 dims{64, 48, 40};
  const Vec3 s{1, 1.5, 2};
  const Phantom ph = gaussian_phantom(dims, s);
  const double mass = gaussian_mass(ph);
  const Volume v = sample_phantom(ph, dims, s);
  EXPECT_NEAR(sum_voxels(v) * s[0] * s[1] * s[2], mass, 1e-6 * mass);

  // An oblique view on a detector that covers the usable sphere, pixels no larger than the
  // finest voxel: the 2D sum of the projection is the mass again.
  const Mat3 r = axis_angle(Vec3{0.36, -0.48, 0.8}, 0.7);
  const double du = 1.0;
  const int w = 2 * static_cast<int>(std::ceil(usable_radius(dims, s) / du)) + 9;
  const Image img = analytic_projection(ph, r, Detector{w, w, du, du});
  double psum = 0.0;
  for (float p : img.pixels) psum += p;
  EXPECT_NEAR(psum * du * du, mass, 1e-6 * mass);
}

// Pixel (a, b) is the ray through centre + (a - W/2) du u + (b - H/2) dv v along R's column 2.
TEST(Phantom, ProjectionPixelConvention) {
  Phantom ph = gaussian_phantom({48, 48, 48}, {1, 1, 1});
  ph.ellipsoids.push_back({{2, -3, 1}, {6, 4, 9}, axis_angle({0.6, 0.0, 0.8}, 0.4), 0.3});
  const Mat3 r = axis_angle(Vec3{0.0, 0.6, 0.8}, 1.1);
  const Vec3 centre{1.5, -0.5, 2.0};
  const Detector d{31, 26, 1.3, 0.8};
  const Image img = analytic_projection(ph, r, d, centre);
  ASSERT_EQ(img.pixels.size(), 31u * 26u);
  for (auto ab : {std::array<int, 2>{0, 0}, std::array<int, 2>{15, 13}, std::array<int, 2>{30, 25},
                  std::array<int, 2>{7, 20}}) {
    Vec3 p = add(centre, col(r, 0), (ab[0] - 15) * 1.3);
    p = add(p, col(r, 1), (ab[1] - 13) * 0.8);
    const double ref = ph.line_integral(p, col(r, 2));
    EXPECT_NEAR(img.pixels[ab[0] + 31 * ab[1]], ref, 1e-6 * std::abs(ref) + 1e-12);
  }
}

TEST(Phantom, AnalyticProjectionRejectsBadInput) {
  const Phantom ph = gaussian_phantom({32, 32, 32}, {1, 1, 1});
  const Detector d{16, 16, 1.0, 1.0};
  EXPECT_THROW(analytic_projection(ph, {1, 0, 0, 0, 1, 0, 0, 0, -1}, d), Error);  // reflection
  EXPECT_THROW(analytic_projection(ph, {2, 0, 0, 0, 1, 0, 0, 0, 1}, d), Error);   // not unit
  EXPECT_THROW(analytic_projection(ph, {1, 0.1, 0, 0, 1, 0, 0, 0, 1}, d), Error);
  EXPECT_THROW(analytic_projection(ph, identity3(), Detector{0, 16, 1, 1}), Error);
  EXPECT_THROW(analytic_projection(ph, identity3(), Detector{16, 16, 0, 1}), Error);
  EXPECT_THROW(analytic_projection(ph, identity3(), Detector{16, 16, 1, -1}), Error);
  EXPECT_NO_THROW(analytic_projection(ph, identity3(), d));
}

// ---- Shepp-Logan ----------------------------------------------------------------------------

// The table again, in normalised coordinates, for an independent containment test.
struct SlRow {
  double x, y, z, a, b, c, phi, rho;
};
constexpr SlRow kTable[] = {
    {0, 0, 0, 0.69, 0.92, 0.90, 0, 1.0},
    {0, 0, 0, 0.6624, 0.874, 0.88, 0, -0.8},
    {-0.22, 0, -0.25, 0.41, 0.16, 0.21, 108, -0.2},
    {0.22, 0, -0.25, 0.31, 0.11, 0.22, 72, -0.2},
    {0, 0.35, -0.25, 0.21, 0.25, 0.50, 0, 0.2},
    {0, 0.1, -0.25, 0.046, 0.046, 0.046, 0, 0.2},
    {-0.08, -0.65, -0.25, 0.046, 0.023, 0.02, 0, 0.1},
    {0.06, -0.65, -0.25, 0.046, 0.023, 0.02, 90, 0.1},
    {0.06, -0.105, 0.625, 0.056, 0.04, 0.10, 90, 0.2},
    {0, 0.1, 0.625, 0.056, 0.056, 0.10, 0, -0.2},
};
// Rows whose mirror image in x is not in the table.
constexpr int kAsymmetric[] = {2, 3, 6, 7, 8};

// |normalised distance|^2 of point (x, y, z) from row e, in the row's own frame.
double sl_radius2(const SlRow& e, double x, double y, double z) {
  const double ph = e.phi * kPi / 180.0;
  const double dx = x - e.x, dy = y - e.y, dz = z - e.z;
  const double u = std::cos(ph) * dx + std::sin(ph) * dy,
               v = -std::sin(ph) * dx + std::cos(ph) * dy;
  return u * u / (e.a * e.a) + v * v / (e.b * e.b) + dz * dz / (e.c * e.c);
}

Vec3 sl_scale(const Dims3& dims, const Vec3& s) {
  return {0.45 * dims[0] * s[0], 0.45 * dims[1] * s[1], 0.45 * dims[2] * s[2]};
}

TEST(Phantom, SheppLoganValuesMatchTable) {
  const Dims3 dims{80, 64, 48};
  const Vec3 s{1.0, 1.5, 1.25};  // x and y scale differently: the rotated ellipsoids' axes turn
  const Phantom ph = shepp_logan_phantom(dims, s);
  ASSERT_EQ(ph.ellipsoids.size(), 10u);
  EXPECT_TRUE(ph.gaussians.empty());
  // Centre: inside the skull and the brain only.
  EXPECT_NEAR(ph.value({0, 0, 0}), 1.0 - 0.8, 1e-15);
  const Vec3 sc = sl_scale(dims, s);
  std::mt19937_64 rng(15);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int checked = 0;
  std::vector<int> hits(10, 0);
  for (int t = 0; t < 200000; ++t) {
    // Half the points near the small ellipsoids of the lower head so each one is hit.
    double x = u(rng), y = u(rng), z = u(rng);
    if (t % 2) {
      x *= 0.3;
      y = -0.4 + 0.3 * y;
      z = -0.25 + 0.1 * z;
    }
    double ref = 0.0;
    bool near_edge = false;
    for (int e = 0; e < 10; ++e) {
      const double r2 = sl_radius2(kTable[e], x, y, z);
      if (std::abs(r2 - 1.0) < 1e-9) near_edge = true;
      if (r2 <= 1.0) {
        ref += kTable[e].rho;
        ++hits[e];
      }
    }
    if (near_edge) continue;
    ASSERT_NEAR(ph.value({x * sc[0], y * sc[1], z * sc[2]}), ref, 1e-12)
        << "at normalised " << x << ", " << y << ", " << z;
    ++checked;
  }
  EXPECT_GT(checked, 190000);
  for (int e = 0; e < 10; ++e) EXPECT_GT(hits[e], 0) << "ellipsoid " << e << " never sampled";
}

// Along z through the centre the ray crosses only the skull (1.0, half-length 0.9) and the
// brain (-0.8, 0.88); away from the asymmetric ellipsoids the z view mirrors exactly in u.
TEST(Phantom, SheppLoganZViewSymmetry) {
  const Dims3 dims{96, 80, 64};
  const Vec3 s{1.0, 1.2, 1.5};
  const Phantom ph = shepp_logan_phantom(dims, s);
  const Vec3 sc = sl_scale(dims, s);
  const int w = 101, h = 91;  // odd: pixel a mirrors to w - 1 - a about u = 0
  const double du = 0.95, dv = 1.1;
  const Image img = analytic_projection(ph, identity3(), Detector{w, h, du, dv});
  EXPECT_NEAR(img.pixels[50 + w * 45], (2 * 0.9 * 1.0 - 2 * 0.88 * 0.8) * sc[2], 1e-5);
  int compared = 0, differ = 0;
  for (int b = 0; b < h; ++b)
    for (int a = 0; a < w / 2; ++a) {
      const double x = (a - w / 2) * du / sc[0], y = (b - h / 2) * dv / sc[1];
      bool clear = true;
      for (int e : kAsymmetric) {
        // A z ray meets a z-rotated ellipsoid iff (x, y) lies in its central section.
        for (double xs : {x, -x})
          if (sl_radius2(kTable[e], xs, y, kTable[e].z) <= 1.1) clear = false;
      }
      const float p = img.pixels[a + w * b], q = img.pixels[(w - 1 - a) + w * b];
      if (clear) {
        EXPECT_NEAR(p, q, 1e-6 * std::abs(q) + 1e-9) << "pixel " << a << ", " << b;
        ++compared;
      } else if (std::abs(p - q) > 1e-3) {
        ++differ;
      }
    }
  EXPECT_GT(compared, 3000);
  EXPECT_GT(differ, 20);  // the table really is asymmetric, so the check above is not vacuous
}

TEST(Phantom, SheppLoganSampledMeanMatchesAnalytic) {
  const Dims3 dims{96, 80, 72};
  const Vec3 s{1.0, 1.2, 1.3};
  const Phantom ph = shepp_logan_phantom(dims, s);
  const Vec3 sc = sl_scale(dims, s);
  double analytic = 0.0;  // volume-weighted density
  for (const SlRow& e : kTable)
    analytic += e.rho * 4.0 / 3.0 * kPi * e.a * e.b * e.c * sc[0] * sc[1] * sc[2];
  const Volume v = sample_phantom(ph, dims, s);
  const double sampled = sum_voxels(v) * s[0] * s[1] * s[2];
  EXPECT_NEAR(sampled, analytic, 0.01 * analytic);
  EXPECT_GE(*std::min_element(v.data.begin(), v.data.end()), -1e-6f);
  EXPECT_NEAR(*std::max_element(v.data.begin(), v.data.end()), 1.0, 1e-6);  // the skull
}

// Sampling visits each ellipsoid's bounding box only; every voxel must still equal value() at
// its centre, also for ellipsoids cut by the box and a rotated one.
TEST(Phantom, SampledEllipsoidsMatchValue) {
  const Dims3 dims{41, 36, 30};
  const Vec3 s{1.0, 1.5, 1.25};
  Phantom ph = shepp_logan_phantom(dims, s);
  ph.ellipsoids.push_back({{18, -20, 3}, {9, 5, 12}, axis_angle({0.48, 0.6, 0.64}, 2.0), 0.5});
  ph.ellipsoids.push_back({{-25, 0, -20}, {6, 30, 4}, identity3(), 0.25});
  const Volume v = sample_phantom(ph, dims, s);
  int mismatches = 0;
  for (int k = 0; k < 30; ++k)
    for (int j = 0; j < 36; ++j)
      for (int i = 0; i < 41; ++i) {
        const float ref =
            static_cast<float>(ph.value({(i - 20) * s[0], (j - 18) * s[1], (k - 15) * s[2]}));
        if (v.at(i, j, k) != ref) ++mismatches;
      }
  EXPECT_EQ(mismatches, 0);
}

// ---- by name --------------------------------------------------------------------------------

TEST(Phantom, MakePhantomByName) {
  const Dims3 dims{40, 40, 40};
  const Vec3 s{1, 1, 1};
  EXPECT_EQ(make_phantom("gaussians", dims, s).gaussians.size(),
            gaussian_phantom(dims, s).gaussians.size());
  EXPECT_EQ(make_phantom("shepp-logan", dims, s).ellipsoids.size(), 10u);
  EXPECT_EQ(make_phantom("shepp_logan", dims, s).ellipsoids.size(), 10u);
  try {
    make_phantom("cube", dims, s);
    ADD_FAILURE() << "no throw";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("cube"), std::string::npos) << m;
    EXPECT_NE(m.find("gaussians"), std::string::npos) << m;
    EXPECT_NE(m.find("shepp-logan"), std::string::npos) << m;
  }
  EXPECT_THROW(make_phantom("", dims, s), Error);
}

// ---- band-limited voxelisation --------------------------------------------------------------

// The window of sample_phantom_band_limited, as its documentation states it: a Gaussian blur
// of 1.25 voxels' standard deviation along each axis.
constexpr double kWindowSigmaVoxels = 1.25;

double ellipsoid_mass(const Phantom& ph) {
  double m = 0.0;
  for (const Ellipsoid& e : ph.ellipsoids)
    m += e.density * 4.0 / 3.0 * kPi * e.semi_axes[0] * e.semi_axes[1] * e.semi_axes[2];
  return m;
}

// A lower bound on the distance from x to the ellipsoid's surface: |(|y| - 1)| times the
// smallest semi-axis, y the point in the ellipsoid's unit-sphere frame.
double surface_distance_bound(const Ellipsoid& e, const Vec3& x) {
  const Vec3 w{x[0] - e.centre[0], x[1] - e.centre[1], x[2] - e.centre[2]};
  double yy = 0.0;
  for (int j = 0; j < 3; ++j) {
    const double y = dot3(col(e.rotation, j), w) / e.semi_axes[j];
    yy += y * y;
  }
  const double amin = std::min({e.semi_axes[0], e.semi_axes[1], e.semi_axes[2]});
  return std::abs(std::sqrt(yy) - 1.0) * amin;
}

// Fraction of the energy of the rows along `axis` in the top quarter of that axis's band
// (|k| >= 3/4 of Nyquist), by direct DFTs of every row.
double energy_near_nyquist(const Volume& v, int axis) {
  const std::int64_t n = v.dims[axis];
  const std::int64_t o1 = v.dims[(axis + 1) % 3], o2 = v.dims[(axis + 2) % 3];
  const std::int64_t kmin =
      static_cast<std::int64_t>(std::ceil(0.75 * static_cast<double>(n) / 2.0));
  std::vector<double> cs(static_cast<std::size_t>(n * n)), sn(cs.size());
  for (std::int64_t k = 0; k < n; ++k)
    for (std::int64_t i = 0; i < n; ++i) {
      const double a = 2.0 * kPi * static_cast<double>((k * i) % n) / static_cast<double>(n);
      cs[static_cast<std::size_t>(k * n + i)] = std::cos(a);
      sn[static_cast<std::size_t>(k * n + i)] = std::sin(a);
    }
  double high = 0.0, total = 0.0;
  std::vector<double> row(static_cast<std::size_t>(n));
  for (std::int64_t b = 0; b < o2; ++b)
    for (std::int64_t a = 0; a < o1; ++a) {
      for (std::int64_t i = 0; i < n; ++i) {
        std::int64_t idx[3];
        idx[axis] = i;
        idx[(axis + 1) % 3] = a;
        idx[(axis + 2) % 3] = b;
        row[static_cast<std::size_t>(i)] = v.at(idx[0], idx[1], idx[2]);
        total += row[static_cast<std::size_t>(i)] * row[static_cast<std::size_t>(i)];
      }
      for (std::int64_t k = kmin; k <= n - kmin; ++k) {  // |k| >= kmin, both signs
        double re = 0.0, im = 0.0;
        for (std::int64_t i = 0; i < n; ++i) {
          re += row[static_cast<std::size_t>(i)] * cs[static_cast<std::size_t>(k * n + i)];
          im += row[static_cast<std::size_t>(i)] * sn[static_cast<std::size_t>(k * n + i)];
        }
        high += (re * re + im * im) / static_cast<double>(n);  // Parseval: sum |X|^2 / n
      }
    }
  return high / total;
}

// An odd, non-cubic, anisotropic grid with ellipsoids (rotated, overlapping) and a Gaussian,
// all well inside the box, so that nothing is lost to its faces.
struct BandLimitedCase {
  Dims3 dims{61, 75, 53};
  Vec3 spacing{1.0, 0.8, 1.3};
  Phantom ph;
  BandLimitedCase() {
    ph.ellipsoids.push_back(
        {{1.5, -2.0, 3.0}, {18, 12, 16}, axis_angle({0.6, 0.0, 0.8}, 0.4), 1.0});
    ph.ellipsoids.push_back({{-4.0, 5.0, -2.0}, {6, 9, 4}, axis_angle({0.0, 0.6, 0.8}, 1.1), 0.5});
    ph.ellipsoids.push_back({{7.0, 3.0, -6.0}, {3, 2, 4}, identity3(), -0.3});
    ph.gaussians.push_back({{-6.0, -8.0, 5.0}, {3.0, 2.5, 4.0}, 0.7});
  }
};

TEST(Phantom, BandLimitedGeometryAndBadInput) {
  const BandLimitedCase c;
  const Volume hard = sample_phantom(c.ph, c.dims, c.spacing);
  const Volume bl = sample_phantom_band_limited(c.ph, c.dims, c.spacing);
  EXPECT_EQ(bl.dims, hard.dims);
  EXPECT_EQ(bl.spacing, hard.spacing);
  EXPECT_EQ(bl.origin, hard.origin);
  EXPECT_EQ(bl.data.size(), hard.data.size());
  EXPECT_THROW(sample_phantom_band_limited(c.ph, {0, 4, 4}, c.spacing), Error);
  EXPECT_THROW(sample_phantom_band_limited(c.ph, {4, 4, 4}, {1, 0, 1}), Error);
  EXPECT_THROW(sample_phantom_band_limited(c.ph, {4, 4, 4}, {1, NAN, 1}), Error);
  EXPECT_THROW(band_limited_projection(c.ph, {1, 0, 1}, identity3(), Detector{8, 8, 1, 1}), Error);
  EXPECT_THROW(band_limited_projection(c.ph, c.spacing, identity3(), Detector{0, 8, 1, 1}), Error);
  EXPECT_THROW(
      band_limited_projection(c.ph, c.spacing, {2, 0, 0, 0, 1, 0, 0, 0, 1}, Detector{8, 8, 1, 1}),
      Error);
  // Work arrays that do not fit: one clear error, before anything is allocated.
  setenv("FVR_MEMORY_LIMIT", "100000", 1);
  try {
    sample_phantom_band_limited(c.ph, c.dims, c.spacing);
    ADD_FAILURE() << "no error under a 100 kB memory limit";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("band-limited phantom"), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
  unsetenv("FVR_MEMORY_LIMIT");
}

// The window is 1 at k = 0, so the sum (times the voxel volume) is the phantom's mass; what is
// left is float rounding and the window's tails beyond the box.
TEST(Phantom, BandLimitedKeepsMass) {
  const BandLimitedCase c;
  const Volume v = sample_phantom_band_limited(c.ph, c.dims, c.spacing);
  const double mass = ellipsoid_mass(c.ph) + gaussian_mass(c.ph);
  const double dv = c.spacing[0] * c.spacing[1] * c.spacing[2];
  const double err = std::abs(sum_voxels(v) * dv - mass) / mass;
  std::printf("band-limited mass: relative error %.3g (odd anisotropic case)\n", err);
  EXPECT_LT(err, 1e-7);  // measured 1.4e-8

  // The Shepp-Logan head fills 90% of its box: 6.4 voxels (5 window sigmas) to each face at 128.
  const Dims3 d{128, 128, 128};
  const Phantom sl = shepp_logan_phantom(d, {1, 1, 1});
  const double sl_mass = ellipsoid_mass(sl);
  const double sl_err =
      std::abs(sum_voxels(sample_phantom_band_limited(sl, d, {1, 1, 1})) - sl_mass) / sl_mass;
  std::printf("band-limited mass: relative error %.3g (shepp-logan 128)\n", sl_err);
  EXPECT_LT(sl_err, 1e-7);  // measured 4e-11
}

// The Shepp-Logan head on an odd, anisotropic grid, point-sampled and band-limited.
struct SampledBothWays {
  Dims3 dims;
  Vec3 spacing;
  Phantom phantom;
  Volume hard, band_limited;
};
const SampledBothWays& odd_shepp_logan() {
  static const SampledBothWays v = [] {
    SampledBothWays out{{97, 111, 89}, {1.0, 0.9, 1.2}, {}, {}, {}};
    out.phantom = shepp_logan_phantom(out.dims, out.spacing);
    out.hard = sample_phantom(out.phantom, out.dims, out.spacing);
    out.band_limited = sample_phantom_band_limited(out.phantom, out.dims, out.spacing);
    return out;
  }();
  return v;
}

// Away from every edge the blur changes nothing: a Gaussian of sigma 1.25 voxels holds all but
// 0.5 erfc(5 / sqrt 2) ~ 3e-7 of its mass within 5 sigma. What reaches further is the ringing of
// the spectrum's cut at Nyquist (the window is 4.5e-4 there): measured 1.2e-5 at most, over
// 563k voxels, for density steps up to 1.
TEST(Phantom, BandLimitedMatchesPointSamplesAwayFromEdges) {
  const auto& [dims, s, ph, hard, bl] = odd_shepp_logan();
  const double reach = 5.0 * kWindowSigmaVoxels * std::max({s[0], s[1], s[2]});
  double worst = 0.0;
  std::size_t checked = 0;
  for (std::int64_t k = 0; k < dims[2]; ++k)
    for (std::int64_t j = 0; j < dims[1]; ++j)
      for (std::int64_t i = 0; i < dims[0]; ++i) {
        const Vec3 x{static_cast<double>(i - dims[0] / 2) * s[0],
                     static_cast<double>(j - dims[1] / 2) * s[1],
                     static_cast<double>(k - dims[2] / 2) * s[2]};
        bool far = true;
        for (const Ellipsoid& e : ph.ellipsoids) far = far && surface_distance_bound(e, x) > reach;
        if (!far) continue;
        ++checked;
        worst = std::max(worst, std::abs(static_cast<double>(bl.at(i, j, k)) - hard.at(i, j, k)));
      }
  std::printf(
      "band-limited vs point samples: %zu voxels 5 sigma from every edge, max |diff| %.3g\n",
      checked, worst);
  EXPECT_GT(checked, bl.data.size() / 4);
  EXPECT_LT(worst, 5e-5);
}

// Point samples of hard edges put energy at every frequency up to Nyquist, where it folds back
// as moire; the band-limited volume has almost none there. Measured (fraction of the energy of
// the rows along x, y, z): hard 3.9e-2, 2.2e-2, 3.4e-2; band-limited 2.8e-7, 8.1e-9, 1.2e-7 (the
// window is below 1.3e-2 in amplitude from 3/4 of Nyquist on).
TEST(Phantom, BandLimitedHasLittleEnergyNearNyquist) {
  const auto& [dims, s, ph, hard, bl] = odd_shepp_logan();
  for (int axis = 0; axis < 3; ++axis) {
    const double eh = energy_near_nyquist(hard, axis), eb = energy_near_nyquist(bl, axis);
    std::printf("energy above 3/4 Nyquist along axis %d: hard %.3g, band-limited %.3g\n", axis, eh,
                eb);
    EXPECT_GT(eh, 1e-5);
    EXPECT_LT(eb, 1e-6);
    EXPECT_LT(eb, 1e-4 * eh);
  }
}

// The z sum of the band-limited volume against band_limited_projection on an axis view with
// pixels = voxels: the volume's samples are those of the continuous band-limited phantom up to
// the spectrum cut at its Nyquist, which is what the tolerance bounds.
TEST(Phantom, BandLimitedProjectionMatchesVolumeSum) {
  const Dims3 dims{97, 111, 89};
  const Vec3 s{1.0, 0.9, 1.2};
  for (const bool shepp : {true, false}) {
    const Phantom ph = shepp ? shepp_logan_phantom(dims, s) : BandLimitedCase().ph;
    const Volume v = sample_phantom_band_limited(ph, dims, s);
    const int nx = static_cast<int>(dims[0]), ny = static_cast<int>(dims[1]);
    std::vector<float> sum(static_cast<std::size_t>(nx) * ny);
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        double acc = 0.0;
        for (int k = 0; k < dims[2]; ++k) acc += v.at(i, j, k);
        sum[static_cast<std::size_t>(i + nx * j)] = static_cast<float>(acc * s[2]);
      }
    const Image img = band_limited_projection(ph, s, identity3(), Detector{nx, ny, s[0], s[1]});
    ASSERT_EQ(img.pixels.size(), sum.size());
    const double e = test::rel_l2(sum, img.pixels);
    const double hard = test::rel_l2(
        sum, analytic_projection(ph, identity3(), Detector{nx, ny, s[0], s[1]}).pixels);
    std::printf("z sum vs band_limited_projection (%s): rel L2 %.3g; vs analytic_projection %.3g\n",
                shepp ? "shepp-logan" : "mixed", e, hard);
    EXPECT_LT(e, test::tol::kBandLimitedProjection);
    EXPECT_GT(hard, 100 * test::tol::kBandLimitedProjection);  // the reference matters
  }
}

// Independent of the FFT path: the band-limited Gaussian is the Gaussian of sigma^2 + w^2 (w the
// window's sigma) with the same mass, whose projection analytic_projection knows exactly. An
// oblique view, an off-grid centre and non-square pixels test the slice's geometry.
TEST(Phantom, BandLimitedProjectionOfGaussiansIsWidenedGaussians) {
  const Dims3 dims{61, 75, 53};
  const Vec3 s{1.0, 0.8, 1.3};
  const Phantom ph = gaussian_phantom(dims, s);
  Phantom wide = ph;
  for (Gaussian& g : wide.gaussians) {
    double ratio = 1.0;
    for (int a = 0; a < 3; ++a) {
      const double w = kWindowSigmaVoxels * s[a];
      const double sw = std::sqrt(g.sigma[a] * g.sigma[a] + w * w);
      ratio *= g.sigma[a] / sw;
      g.sigma[a] = sw;
    }
    g.amplitude *= ratio;
  }
  const Mat3 r = axis_angle(Vec3{0.36, -0.48, 0.8}, 0.7);
  const Vec3 centre{1.7, -2.2, 0.9};
  for (const Detector& d : {Detector{70, 64, 1.1, 0.9}, Detector{41, 37, 2.0, 2.5}}) {
    const Image bl = band_limited_projection(ph, s, r, d, centre);
    const Image ref = analytic_projection(wide, r, d, centre);
    const double e = test::rel_l2(bl.pixels, ref.pixels);
    std::printf("band_limited_projection vs widened Gaussians (%g x %g pixels): rel L2 %.3g\n",
                d.du, d.dv, e);
    EXPECT_LT(e, 1e-6);
  }
}

}  // namespace
}  // namespace fvr
