#pragma once
// The spatial-domain ray sum shared by the CPU and CUDA ray casters: trilinear samples of the
// volume (zero outside), midpoint rule on a fixed global grid of t so that clipping the ray to
// the volume never changes which samples are taken.
#include <cmath>

#include "common/filter_math.hpp"
#include "common/hd.hpp"
#include "fvr/geometry.hpp"
#include "fvr/types.hpp"

namespace fvr::math {

struct RayGeometry {
  float u[3], v[3], d[3];  // detector axes and ray direction, in index units per physical unit
  float c[3];              // rotation centre, voxel index
  float du, dv;            // pixel size
  int half_w, half_h;      // floor(W/2), floor(H/2)
  float step;              // physical step along the ray
  int nx, ny, nz;
};

// Trilinear sample of a volume with zero outside, at continuous index (x, y, z).
template <class Fetch>
FVR_HD float trilinear_zero(const Fetch& at, int nx, int ny, int nz, float x, float y, float z) {
  int i = floor_int(x), j = floor_int(y), k = floor_int(z);
  float ax = x - static_cast<float>(i), ay = y - static_cast<float>(j),
        az = z - static_cast<float>(k);
  float acc = 0.f;
  for (int dz = 0; dz < 2; ++dz) {
    int kk = k + dz;
    if (kk < 0 || kk >= nz) continue;
    float wz = dz ? az : 1.f - az;
    for (int dy = 0; dy < 2; ++dy) {
      int jj = j + dy;
      if (jj < 0 || jj >= ny) continue;
      float wy = dy ? ay : 1.f - ay;
      for (int dx = 0; dx < 2; ++dx) {
        int ii = i + dx;
        if (ii < 0 || ii >= nx) continue;
        acc += (dx ? ax : 1.f - ax) * wy * wz * at(ii, jj, kk);
      }
    }
  }
  return acc;
}

// The line integral for detector pixel (a, b).
template <class Fetch>
FVR_HD float ray_sum(const Fetch& at, const RayGeometry& g, int a, int b) {
  float pu = static_cast<float>(a - g.half_w) * g.du, pv = static_cast<float>(b - g.half_h) * g.dv;
  float o[3];
  for (int i = 0; i < 3; ++i) o[i] = g.c[i] + pu * g.u[i] + pv * g.v[i];
  // Clip t to the slab where trilinear samples can be non-zero: index in (-1, n).
  float tmin = -1e30f, tmax = 1e30f;
  const int n[3] = {g.nx, g.ny, g.nz};
  for (int i = 0; i < 3; ++i) {
    float lo = -1.f, hi = static_cast<float>(n[i]);
    if (fabsf(g.d[i]) < 1e-12f) {
      if (o[i] <= lo || o[i] >= hi) return 0.f;
      continue;
    }
    float t0 = (lo - o[i]) / g.d[i], t1 = (hi - o[i]) / g.d[i];
    if (t0 > t1) {
      float s = t0;
      t0 = t1;
      t1 = s;
    }
    tmin = fmaxf(tmin, t0);
    tmax = fminf(tmax, t1);
  }
  if (tmin >= tmax) return 0.f;
  // Samples at t_k = (k + 1/2) step for every integer k with t_k in (tmin, tmax).
  int k0 = static_cast<int>(ceilf(tmin / g.step - 0.5f));
  int k1 = static_cast<int>(floorf(tmax / g.step - 0.5f));
  float acc = 0.f;
  for (int k = k0; k <= k1; ++k) {
    float t = (static_cast<float>(k) + 0.5f) * g.step;
    acc += trilinear_zero(at, g.nx, g.ny, g.nz, o[0] + t * g.d[0], o[1] + t * g.d[1],
                          o[2] + t * g.d[2]);
  }
  return acc * g.step;
}

// Host side: the constants of view r (already validated) for a volume of `dims` and `spacing`,
// rotation centre `centre` (voxel index), detector `d` (resolved) and physical step `step`.
inline RayGeometry make_ray_geometry(const Mat3& r, const Dims3& dims, const Vec3& spacing,
                                     const Vec3& centre, const Detector& d, double step) {
  RayGeometry g{};
  for (int i = 0; i < 3; ++i) {
    // Index units per physical unit along each axis.
    double inv = 1.0 / spacing[i];
    g.u[i] = static_cast<float>(r[3 * i + 0] * inv);
    g.v[i] = static_cast<float>(r[3 * i + 1] * inv);
    g.d[i] = static_cast<float>(r[3 * i + 2] * inv);
    g.c[i] = static_cast<float>(centre[i]);
  }
  g.du = static_cast<float>(d.du);
  g.dv = static_cast<float>(d.dv);
  g.half_w = d.width / 2;
  g.half_h = d.height / 2;
  g.step = static_cast<float>(step);
  g.nx = static_cast<int>(dims[0]);
  g.ny = static_cast<int>(dims[1]);
  g.nz = static_cast<int>(dims[2]);
  return g;
}

}  // namespace fvr::math
