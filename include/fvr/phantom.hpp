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

/// Gaussians that fill the box the way a CT fills its field of view: blobs near the faces and
/// corners, each fully inside (centre +- 4.5 sigma within the outermost voxel centres, so the
/// sampled volume holds all but ~1e-5 of every blob's mass), sigmas at least 2.5 voxels. A
/// compact phantom (gaussian_phantom) hides the errors that grow toward the padded edge; this
/// one shows them.
Phantom box_gaussian_phantom(const Dims3& dims, const Vec3& spacing);

/// The 3D Shepp-Logan head (Kak & Slaney's ten ellipsoids, with the positive "modified"
/// contrasts), scaled so that the head fills 90% of the box along each axis.
Phantom shepp_logan_phantom(const Dims3& dims, const Vec3& spacing);

/// Phantom by name: "gaussians", "gaussians-box", "shepp-logan" or "shepp-logan-hard" (the same
/// ellipsoids; the names differ in their voxelisation, see phantom_volume). Throws on other
/// names.
Phantom make_phantom(const std::string& name, const Dims3& dims, const Vec3& spacing);

/// Whether the phantom `name` stands for is voxelised band-limited: "shepp-logan" (point samples
/// of its hard edges alias into moire rings that are no part of what a renderer does); the
/// Gaussians are band-limited already and "shepp-logan-hard" keeps the point samples.
bool phantom_band_limited(const std::string& name);

/// The volume the phantom name stands for, as every front end makes it: `ph` (make_phantom's)
/// voxelised by sample_phantom_band_limited or sample_phantom, as phantom_band_limited says.
Volume phantom_volume(const std::string& name, const Phantom& ph, const Dims3& dims,
                      const Vec3& spacing);

/// Samples a phantom at the voxel centres of a grid (see the file comment for positions).
Volume sample_phantom(const Phantom& ph, const Dims3& dims, const Vec3& spacing);

/// The phantom low-passed, then sampled on the same grid as sample_phantom (same dims, spacing,
/// origin): the phantom convolved with a Gaussian of 1.25 voxels' standard deviation along each
/// axis (its window falls to 4.5e-4 at the grid's Nyquist), made from the ellipsoids' and
/// Gaussians' analytic Fourier transforms and one inverse FFT. Hard ellipsoid edges sampled
/// point-wise alias into moire rings; this volume does not, and it keeps the phantom's mass (its
/// sum times the voxel volume), up to any part of the phantom outside the box. Needs a double
/// FFT a little larger than the volume (the phantom and the window's tails without wrap; at
/// most 2n + 16 per axis), checked against available memory (fvr::Error if it does not fit).
/// Bad dims or spacing throw as in sample_phantom.
Volume sample_phantom_band_limited(const Phantom& ph, const Dims3& dims, const Vec3& spacing);

/// The exact projection of the phantom for view r on detector d (resolved, all fields set),
/// with the rotation centre at `centre` (physical, relative to the phantom origin).
Image analytic_projection(const Phantom& ph, const Mat3& r, const Detector& d,
                          const Vec3& centre = {0, 0, 0});

/// The exact projection of the band-limited phantom that sample_phantom_band_limited(ph, dims,
/// spacing) samples (the window depends on the voxel spacing, not on dims): the analytic
/// projection blurred by the window's 2D point spread, from the analytic spectrum on the view's
/// central plane and a 2D inverse FFT on a grid fine enough that nothing is cut off. Arguments
/// as analytic_projection, plus that spacing.
Image band_limited_projection(const Phantom& ph, const Vec3& spacing, const Mat3& r,
                              const Detector& d, const Vec3& centre = {0, 0, 0});

}  // namespace fvr
