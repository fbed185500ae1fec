#pragma once
/// \file phantom.hpp
/// Phantoms with exact line integrals: sums of 3D Gaussians and a 3D Shepp-Logan of ellipsoids.
///
/// Phantom coordinates are physical, relative to the volume's default rotation centre (voxel
/// index floor(n/2) on each axis). A sampled phantom voxel (i, j, k) holds the phantom's value
/// at ((i - floor(nx/2)) sx, (j - floor(ny/2)) sy, (k - floor(nz/2)) sz).
#include <string>
#include <vector>

#include "fvr/geometry.hpp"
#include "fvr/image.hpp"
#include "fvr/types.hpp"
#include "fvr/volume.hpp"

namespace fvr {

/// amplitude * exp(-sum_i (x_i - centre_i)^2 / (2 sigma_i^2)), axis-aligned sigmas.
struct Gaussian {
  Vec3 centre{0, 0, 0};
  Vec3 sigma{1, 1, 1};
  double amplitude = 1.0;
};

/// density inside {x : |A^T (x - centre) / semi_axes| <= 1}; A = rotation (columns = the
/// ellipsoid's own axes in volume axes). Densities of overlapping ellipsoids add.
struct Ellipsoid {
  Vec3 centre{0, 0, 0};
  Vec3 semi_axes{1, 1, 1};
  Mat3 rotation = identity3();
  double density = 1.0;
};

struct Phantom {
  std::vector<Gaussian> gaussians;
  std::vector<Ellipsoid> ellipsoids;

  /// The phantom's value at physical point p.
  double value(const Vec3& p) const;
  /// The exact integral of the phantom along the line {p + t d}, d a unit vector.
  double line_integral(const Vec3& p, const Vec3& d) const;
};

/// A fixed, asymmetric set of Gaussians fitted to a volume of these dims and spacing: all
/// inside the sphere inscribed in the box (so no view clips them), every sigma at least 2.5
/// voxels along each axis so the sampled volume is band-limited to float precision.
Phantom gaussian_phantom(const Dims3& dims, const Vec3& spacing);

/// The 3D Shepp-Logan head (Kak & Slaney's ten ellipsoids, with the positive "modified"
/// contrasts), scaled so that the head fills 90% of the box along each axis.
Phantom shepp_logan_phantom(const Dims3& dims, const Vec3& spacing);

/// Phantom by name: "gaussians" or "shepp-logan". Throws on other names.
Phantom make_phantom(const std::string& name, const Dims3& dims, const Vec3& spacing);

/// Samples a phantom at the voxel centres of a grid (see the file comment for positions).
Volume sample_phantom(const Phantom& ph, const Dims3& dims, const Vec3& spacing);

/// The exact projection of the phantom for view r on detector d (resolved, all fields set),
/// with the rotation centre at `centre` (physical, relative to the phantom origin).
Image analytic_projection(const Phantom& ph, const Mat3& r, const Detector& d,
                          const Vec3& centre = {0, 0, 0});

}  // namespace fvr
