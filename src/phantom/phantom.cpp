#include "fvr/phantom.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <sstream>
#include <vector>

#include "fvr/error.hpp"

namespace fvr {
namespace {

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

std::string describe_grid(const Dims3& dims, const Vec3& spacing) {
  std::ostringstream os;
  os << dims[0] << " x " << dims[1] << " x " << dims[2] << " voxels of " << spacing[0] << " x "
     << spacing[1] << " x " << spacing[2];
  return os.str();
}

void check_grid(const Dims3& dims, const Vec3& spacing, const char* what) {
  for (int a = 0; a < 3; ++a) {
    if (dims[a] <= 0 || !(spacing[a] > 0.0) || !std::isfinite(spacing[a])) {
      throw ArgumentError(std::string(what) + ": dimensions and spacing must be positive, got " +
                          describe_grid(dims, spacing));
    }
  }
}

// Physical position of voxel index i on an axis of n voxels of size s (see phantom.hpp).
double voxel_position(std::int64_t i, std::int64_t n, double s) {
  return static_cast<double>(i - n / 2) * s;
}

// An ellipsoid as the map into its unit-sphere frame, y = t (x - c), t = diag(1/a) A^T. Built
// by one function so that value(), sample_phantom() and the line integral agree bit for bit.
struct EllipsoidFrame {
  Mat3 t;
  Vec3 c;
  double density;
};

EllipsoidFrame make_frame(const Ellipsoid& e) {
  EllipsoidFrame f{};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) f.t[3 * r + c] = e.rotation[3 * c + r] / e.semi_axes[r];
  }
  f.c = e.centre;
  f.density = e.density;
  return f;
}

Vec3 apply(const Mat3& m, const Vec3& v) {
  return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
          m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}

bool contains(const EllipsoidFrame& f, const Vec3& p) {
  const Vec3 y = apply(f.t, {p[0] - f.c[0], p[1] - f.c[1], p[2] - f.c[2]});
  return dot(y, y) <= 1.0;
}

// Chord length of the line p + t d (|d| = 1) through the ellipsoid: the distance between the
// roots of |y0 + t e|^2 = 1, which is 2 sqrt(disc) / (e.e) without forming the roots.
double chord(const EllipsoidFrame& f, const Vec3& p, const Vec3& d) {
  const Vec3 y0 = apply(f.t, {p[0] - f.c[0], p[1] - f.c[1], p[2] - f.c[2]});
  const Vec3 e = apply(f.t, d);
  const double ee = dot(e, e);
  const double ye = dot(y0, e);
  const double disc = ye * ye - ee * (dot(y0, y0) - 1.0);
  if (!(disc > 0.0)) return 0.0;
  return 2.0 * std::sqrt(disc) / ee;
}

double gaussian_value(const Gaussian& g, const Vec3& p) {
  double q = 0.0;
  for (int a = 0; a < 3; ++a) {
    const double z = (p[a] - g.centre[a]) / g.sigma[a];
    q += z * z;
  }
  return g.amplitude * std::exp(-0.5 * q);
}

// The closed form along the line, with the exponent evaluated at the line's point of largest
// value (w' = w + t* d) rather than as w'S w - (d'S w)^2 / d'S d, which cancels far from the
// centre.
double gaussian_line_integral(const Gaussian& g, const Vec3& p, const Vec3& d) {
  Vec3 w{}, iv{};
  double qd = 0.0, qdw = 0.0;
  for (int a = 0; a < 3; ++a) {
    w[a] = p[a] - g.centre[a];
    iv[a] = 1.0 / (g.sigma[a] * g.sigma[a]);
    qd += d[a] * d[a] * iv[a];
    qdw += d[a] * w[a] * iv[a];
  }
  const double t_peak = -qdw / qd;
  double q = 0.0;
  for (int a = 0; a < 3; ++a) {
    const double wp = w[a] + t_peak * d[a];
    q += wp * wp * iv[a];
  }
  return g.amplitude * std::sqrt(2.0 * std::numbers::pi / qd) * std::exp(-0.5 * q);
}

Vec3 unit(const Vec3& d) {
  const double n = std::sqrt(dot(d, d));
  if (!(n > 0.0) || !std::isfinite(n))
    throw ArgumentError("line integral: direction must be non-zero");
  return {d[0] / n, d[1] / n, d[2] / n};
}

double line_integral_prepared(const std::vector<Gaussian>& gaussians,
                              const std::vector<EllipsoidFrame>& frames, const Vec3& p,
                              const Vec3& d) {
  double sum = 0.0;
  for (const Gaussian& g : gaussians) sum += gaussian_line_integral(g, p, d);
  for (const EllipsoidFrame& f : frames) sum += f.density * chord(f, p, d);
  return sum;
}

Mat3 rotation_about_z(double rad) {
  const double c = std::cos(rad), s = std::sin(rad);
  return {c, -s, 0, s, c, 0, 0, 0, 1};
}

// ---- the Gaussian set ---------------------------------------------------------------------

// Offsets and sigmas in units of the usable radius R (below). Positive, distinct amplitudes;
// no symmetry under any axis flip or swap, so a mirrored or transposed render shows up.
struct GaussianSpec {
  Vec3 offset;
  Vec3 sigma;
  double amplitude;
};
constexpr GaussianSpec kGaussianSet[] = {
    {{0.06, -0.04, 0.03}, {0.15, 0.12, 0.10}, 1.00},  // broad body
    {{0.32, 0.14, -0.10}, {0.10, 0.05, 0.06}, 0.60},
    {{-0.28, 0.22, 0.12}, {0.05, 0.11, 0.05}, 0.80},
    {{-0.08, -0.36, -0.16}, {0.07, 0.045, 0.11}, 0.45},
    {{0.22, -0.18, 0.30}, {0.05, 0.05, 0.05}, 1.50},  // small bright blob
    {{0.02, 0.30, -0.30}, {0.09, 0.04, 0.06}, 0.35},
    {{-0.38, -0.12, 0.26}, {0.04, 0.06, 0.04}, 0.70},
};
// Band limit: at 2.5 voxels the sampled spectrum at Nyquist is exp(-2 pi^2 2.5^2 / 4) ~ 5e-14.
constexpr double kMinSigmaVoxels = 2.5;
// Centre +- this many sigmas along each axis stays in the sphere: 5 where the grid has room
// (a Gaussian's value on the box faces is then below exp(-12.5) ~ 4e-6 of its peak and its
// mass outside the box below ~3e-7), never less than 4.
constexpr double kPreferredReach = 5.0;
constexpr double kRequiredReach = 4.0;

// The box-filling set: offsets and sigmas in units of each axis's half extent (centre to the
// outermost voxel centre); offsets are pulled in where needed so that centre +- kBoxReach sigma
// stays inside. Asymmetric, distinct amplitudes, as above.
constexpr GaussianSpec kBoxGaussianSet[] = {
    {{0.00, 0.02, -0.03}, {0.20, 0.18, 0.21}, 0.50},  // body
    {{0.72, 0.66, -0.62}, {0.06, 0.07, 0.06}, 0.90},  // corners
    {{-0.64, -0.62, -0.66}, {0.07, 0.07, 0.07}, 1.20},
    {{0.42, 0.30, 0.76}, {0.08, 0.08, 0.05}, 1.10},
    {{-0.76, 0.10, 0.70}, {0.05, 0.10, 0.06}, 0.70},  // faces
    {{0.10, -0.74, 0.05}, {0.12, 0.05, 0.12}, 1.00},
    {{0.78, -0.20, 0.30}, {0.04, 0.12, 0.09}, 0.60},
    {{-0.30, 0.80, -0.20}, {0.09, 0.04, 0.10}, 0.80},
    {{0.20, 0.10, -0.80}, {0.10, 0.12, 0.04}, 0.65},
};
constexpr double kBoxReach = 4.5;

// ---- the Shepp-Logan table ----------------------------------------------------------------

// Kak & Slaney's 3D head (Principles of Computerized Tomographic Imaging, p. 102) in [-1, 1]^3,
// with the higher-contrast densities of Yu, Ye & Wang. phi rotates about z.
struct EllipsoidSpec {
  Vec3 centre;
  Vec3 semi_axes;
  double phi_deg;
  double density;
};
constexpr EllipsoidSpec kSheppLogan[] = {
    {{0.0, 0.0, 0.0}, {0.69, 0.92, 0.90}, 0.0, 1.0},
    {{0.0, 0.0, 0.0}, {0.6624, 0.874, 0.88}, 0.0, -0.8},
    {{-0.22, 0.0, -0.25}, {0.41, 0.16, 0.21}, 108.0, -0.2},
    {{0.22, 0.0, -0.25}, {0.31, 0.11, 0.22}, 72.0, -0.2},
    {{0.0, 0.35, -0.25}, {0.21, 0.25, 0.50}, 0.0, 0.2},
    {{0.0, 0.1, -0.25}, {0.046, 0.046, 0.046}, 0.0, 0.2},
    {{-0.08, -0.65, -0.25}, {0.046, 0.023, 0.02}, 0.0, 0.1},
    {{0.06, -0.65, -0.25}, {0.046, 0.023, 0.02}, 90.0, 0.1},
    {{0.06, -0.105, 0.625}, {0.056, 0.04, 0.10}, 90.0, 0.2},
    {{0.0, 0.1, 0.625}, {0.056, 0.056, 0.10}, 0.0, -0.2},
};
constexpr double kHeadFill = 0.9;

// The image of a z-rotated ellipsoid under x -> diag(s) x. With sx != sy the principal axes
// turn, so they are found again from the 2x2 block of M M^T, M = diag(s) Rz(phi) diag(a).
Ellipsoid scale_ellipsoid(const EllipsoidSpec& e, const Vec3& s) {
  const double phi = e.phi_deg * std::numbers::pi / 180.0;
  const double c = std::cos(phi), sn = std::sin(phi);
  const double m00 = s[0] * c * e.semi_axes[0], m01 = -s[0] * sn * e.semi_axes[1];
  const double m10 = s[1] * sn * e.semi_axes[0], m11 = s[1] * c * e.semi_axes[1];
  const double p = m00 * m00 + m01 * m01;
  const double q = m00 * m10 + m01 * m11;
  const double r = m10 * m10 + m11 * m11;
  const double mean = 0.5 * (p + r);
  const double rad = std::hypot(0.5 * (p - r), q);
  const double theta = 0.5 * std::atan2(2.0 * q, p - r);  // direction of the larger axis
  Ellipsoid out;
  out.centre = {s[0] * e.centre[0], s[1] * e.centre[1], s[2] * e.centre[2]};
  out.semi_axes = {std::sqrt(mean + rad), std::sqrt(std::max(mean - rad, 0.0)),
                   s[2] * e.semi_axes[2]};
  out.rotation = rotation_about_z(theta);
  out.density = e.density;
  return out;
}

}  // namespace

double Phantom::value(const Vec3& p) const {
  double sum = 0.0;
  for (const Gaussian& g : gaussians) sum += gaussian_value(g, p);
  for (const Ellipsoid& e : ellipsoids) {
    const EllipsoidFrame f = make_frame(e);
    if (contains(f, p)) sum += f.density;
  }
  return sum;
}

double Phantom::line_integral(const Vec3& p, const Vec3& d) const {
  const Vec3 u = unit(d);
  double sum = 0.0;
  for (const Gaussian& g : gaussians) sum += gaussian_line_integral(g, p, u);
  for (const Ellipsoid& e : ellipsoids) {
    const EllipsoidFrame f = make_frame(e);
    sum += f.density * chord(f, p, u);
  }
  return sum;
}

Phantom gaussian_phantom(const Dims3& dims, const Vec3& spacing) {
  check_grid(dims, spacing, "gaussian phantom");
  // R: the radius of the sphere about the default centre that stays one voxel inside every
  // face of the box (the centre is off the box's middle by half a voxel for even n).
  double radius = INFINITY;
  for (int a = 0; a < 3; ++a) {
    const std::int64_t c = dims[a] / 2;
    const double to_face =
        std::min(static_cast<double>(c) + 0.5, static_cast<double>(dims[a] - c) - 0.5) * spacing[a];
    radius = std::min(radius, to_face - spacing[a]);
  }
  Phantom ph;
  for (const GaussianSpec& spec : kGaussianSet) {
    Gaussian g;
    double sigma_max = 0.0;
    for (int a = 0; a < 3; ++a) {
      g.sigma[a] = std::max(spec.sigma[a] * radius, kMinSigmaVoxels * spacing[a]);
      sigma_max = std::max(sigma_max, g.sigma[a]);
    }
    // Move the centre in along its direction until centre +- reach sigma along every axis is
    // inside the sphere; on grids too small for the preferred reach, centre it.
    const double len = std::sqrt(dot(spec.offset, spec.offset));
    const double want = len * radius;
    double dist = 0.0;
    if (kPreferredReach * sigma_max <= radius) {
      dist = want;
      for (int a = 0; a < 3; ++a) {
        // Largest d with |d m + k sigma_a e_a| <= R, m the unit offset direction.
        const double m = std::abs(spec.offset[a]) / len, ks = kPreferredReach * g.sigma[a];
        dist = std::min(dist, std::sqrt(radius * radius - ks * ks * (1.0 - m * m)) - ks * m);
      }
    } else if (kRequiredReach * sigma_max > radius) {
      throw ArgumentError("gaussian phantom: the volume is too small (" +
                          describe_grid(dims, spacing) +
                          "); it needs at least 23 voxels along each axis, more with anisotropic "
                          "spacing (the box less one voxel must hold 4 sigma of Gaussians 2.5 "
                          "voxels wide)");
    }
    for (int a = 0; a < 3; ++a) g.centre[a] = spec.offset[a] / len * dist;
    g.amplitude = spec.amplitude;
    ph.gaussians.push_back(g);
  }
  return ph;
}

Phantom box_gaussian_phantom(const Dims3& dims, const Vec3& spacing) {
  check_grid(dims, spacing, "box gaussian phantom");
  Vec3 half{};
  for (int a = 0; a < 3; ++a) {
    const std::int64_t c = dims[a] / 2;
    half[a] = static_cast<double>(std::min(c, dims[a] - 1 - c)) * spacing[a];
  }
  Phantom ph;
  for (const GaussianSpec& spec : kBoxGaussianSet) {
    Gaussian g;
    for (int a = 0; a < 3; ++a) {
      g.sigma[a] = std::max(spec.sigma[a] * half[a], kMinSigmaVoxels * spacing[a]);
      const double room = half[a] - kBoxReach * g.sigma[a];
      if (room < 0.0)
        throw ArgumentError(
            "box gaussian phantom: the volume is too small (" + describe_grid(dims, spacing) +
            "); it needs at least 24 voxels along each axis (4.5 sigma of Gaussians 2.5 "
            "voxels wide on either side of the centre)");
      g.centre[a] = std::clamp(spec.offset[a] * half[a], -room, room);
    }
    g.amplitude = spec.amplitude;
    ph.gaussians.push_back(g);
  }
  return ph;
}

Phantom shepp_logan_phantom(const Dims3& dims, const Vec3& spacing) {
  check_grid(dims, spacing, "shepp-logan phantom");
  Vec3 s{};
  for (int a = 0; a < 3; ++a) s[a] = kHeadFill * static_cast<double>(dims[a]) * spacing[a] / 2.0;
  Phantom ph;
  for (const EllipsoidSpec& e : kSheppLogan) ph.ellipsoids.push_back(scale_ellipsoid(e, s));
  return ph;
}

Phantom make_phantom(const std::string& name, const Dims3& dims, const Vec3& spacing) {
  if (name == "gaussians") return gaussian_phantom(dims, spacing);
  if (name == "gaussians-box" || name == "gaussians_box")
    return box_gaussian_phantom(dims, spacing);
  // The same ellipsoids under both names; callers voxelise "shepp-logan" band-limited
  // (sample_phantom_band_limited) and "shepp-logan-hard" point-sampled (sample_phantom).
  if (name == "shepp-logan" || name == "shepp_logan" || name == "shepp-logan-hard" ||
      name == "shepp_logan_hard")
    return shepp_logan_phantom(dims, spacing);
  throw ArgumentError("unknown phantom '" + name +
                      "'; valid names: gaussians, gaussians-box, shepp-logan, shepp-logan-hard");
}

bool phantom_band_limited(const std::string& name) {
  return name == "shepp-logan" || name == "shepp_logan";
}

Volume phantom_volume(const std::string& name, const Phantom& ph, const Dims3& dims,
                      const Vec3& spacing) {
  return phantom_band_limited(name) ? sample_phantom_band_limited(ph, dims, spacing)
                                    : sample_phantom(ph, dims, spacing);
}

Volume sample_phantom(const Phantom& ph, const Dims3& dims, const Vec3& spacing) {
  check_grid(dims, spacing, "sample_phantom");
  Volume v;
  v.dims = dims;
  v.spacing = spacing;
  for (int a = 0; a < 3; ++a) v.origin[a] = voxel_position(0, dims[a], spacing[a]);
  v.data.assign(v.voxel_count(), 0.0f);
  const std::int64_t nx = dims[0], ny = dims[1], nz = dims[2];

  // Gaussians are separable: one table of 1D factors per axis makes sampling O(n) exps.
  const std::size_t ng = ph.gaussians.size();
  std::vector<std::vector<double>> fac[3];
  for (int a = 0; a < 3; ++a) {
    fac[a].resize(ng);
    for (std::size_t g = 0; g < ng; ++g) {
      const Gaussian& ga = ph.gaussians[g];
      fac[a][g].resize(static_cast<std::size_t>(dims[a]));
      for (std::int64_t i = 0; i < dims[a]; ++i) {
        const double z = (voxel_position(i, dims[a], spacing[a]) - ga.centre[a]) / ga.sigma[a];
        fac[a][g][static_cast<std::size_t>(i)] = std::exp(-0.5 * z * z);
      }
    }
  }

  // Ellipsoids: visit only the voxels of each one's bounding box (padded by a voxel; the
  // inside test decides).
  struct Box {
    std::int64_t lo[3], hi[3];
  };
  std::vector<EllipsoidFrame> frames;
  std::vector<Box> boxes;
  for (const Ellipsoid& e : ph.ellipsoids) {
    frames.push_back(make_frame(e));
    Box b{};
    for (int a = 0; a < 3; ++a) {
      double h2 = 0.0;
      for (int j = 0; j < 3; ++j) {
        const double m = e.rotation[3 * a + j] * e.semi_axes[j];
        h2 += m * m;
      }
      const double h = std::sqrt(h2), c = static_cast<double>(dims[a] / 2);
      const double lo = std::floor((e.centre[a] - h) / spacing[a] + c) - 1.0;
      const double hi = std::ceil((e.centre[a] + h) / spacing[a] + c) + 1.0;
      b.lo[a] = static_cast<std::int64_t>(std::max(lo, 0.0));
      b.hi[a] = static_cast<std::int64_t>(std::min(hi, static_cast<double>(dims[a] - 1)));
    }
    boxes.push_back(b);
  }

#pragma omp parallel
  {
    std::vector<double> slice(static_cast<std::size_t>(nx * ny));
#pragma omp for schedule(dynamic)
    for (std::int64_t k = 0; k < nz; ++k) {
      std::fill(slice.begin(), slice.end(), 0.0);
      for (std::size_t g = 0; g < ng; ++g) {
        const double az = ph.gaussians[g].amplitude * fac[2][g][static_cast<std::size_t>(k)];
        if (az == 0.0) continue;
        const double* fx = fac[0][g].data();
        for (std::int64_t j = 0; j < ny; ++j) {
          const double ayz = az * fac[1][g][static_cast<std::size_t>(j)];
          double* row = slice.data() + j * nx;
          for (std::int64_t i = 0; i < nx; ++i) row[i] += ayz * fx[i];
        }
      }
      for (std::size_t e = 0; e < frames.size(); ++e) {
        const Box& b = boxes[e];
        if (k < b.lo[2] || k > b.hi[2]) continue;
        const double z = voxel_position(k, nz, spacing[2]);
        for (std::int64_t j = b.lo[1]; j <= b.hi[1]; ++j) {
          const double y = voxel_position(j, ny, spacing[1]);
          for (std::int64_t i = b.lo[0]; i <= b.hi[0]; ++i) {
            if (contains(frames[e], {voxel_position(i, nx, spacing[0]), y, z}))
              slice[static_cast<std::size_t>(i + j * nx)] += frames[e].density;
          }
        }
      }
      float* out = v.data.data() + static_cast<std::size_t>(k * nx * ny);
      for (std::size_t i = 0; i < slice.size(); ++i) out[i] = static_cast<float>(slice[i]);
    }
  }
  return v;
}

Image analytic_projection(const Phantom& ph, const Mat3& r, const Detector& d, const Vec3& centre) {
  validate_rotation(r);
  if (d.width <= 0 || d.height <= 0 || !(d.du > 0.0) || !(d.dv > 0.0) || !std::isfinite(d.du) ||
      !std::isfinite(d.dv)) {
    std::ostringstream os;
    os << "analytic projection: the detector needs positive size and pixel pitch, got " << d.width
       << " x " << d.height << " pixels of " << d.du << " x " << d.dv;
    throw ArgumentError(os.str());
  }
  validate(d);
  Image img;
  img.width = d.width;
  img.height = d.height;
  img.du = d.du;
  img.dv = d.dv;
  img.pixels.assign(static_cast<std::size_t>(d.width) * static_cast<std::size_t>(d.height), 0.0f);

  std::vector<EllipsoidFrame> frames;
  for (const Ellipsoid& e : ph.ellipsoids) frames.push_back(make_frame(e));
  const Vec3 cu = column(r, 0), cv = column(r, 1), ray = unit(column(r, 2));
  const int w = d.width, h = d.height;

#pragma omp parallel for schedule(dynamic)
  for (int b = 0; b < h; ++b) {
    const double v = static_cast<double>(b - h / 2) * d.dv;
    for (int a = 0; a < w; ++a) {
      const double u = static_cast<double>(a - w / 2) * d.du;
      const Vec3 p{centre[0] + u * cu[0] + v * cv[0], centre[1] + u * cu[1] + v * cv[1],
                   centre[2] + u * cu[2] + v * cv[2]};
      img.pixels[static_cast<std::size_t>(a) + static_cast<std::size_t>(w) * b] =
          static_cast<float>(line_integral_prepared(ph.gaussians, frames, p, ray));
    }
  }
  return img;
}

}  // namespace fvr
