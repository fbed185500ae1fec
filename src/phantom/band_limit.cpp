// Band-limited voxelisation of a phantom, and the exact projections of what it voxelises.
//
// The phantom f (ellipsoids with hard edges, Gaussians) is low-passed by a Gaussian window
// W(k) = exp(-2 pi^2 sum_a (sigma_a k_a)^2), sigma_a = kWindowSigmaVoxels * spacing_a, i.e. f is
// convolved with a normalised 3D Gaussian of standard deviation sigma_a along axis a. The
// volume holds samples of f * g, made from f's analytic Fourier transform on the DFT grid of a
// padded periodic box and one inverse FFT; the projection is the same spectrum on the view's
// central plane and one 2D inverse FFT (the Fourier slice theorem), so both are the same
// continuous function, up to the spectrum's tails beyond the grids' Nyquist frequencies.
//
// Why a Gaussian window rather than a Kaiser-Bessel or a raised cosine:
//  - its point spread is positive, so there is no ringing (Gibbs overshoot) at the ellipsoids'
//    edges and a non-negative phantom stays non-negative;
//  - it is separable and keeps its form under projection (the projected point spread is the 2D
//    Gaussian of the projected covariance), so "the band-limited phantom" has a simple
//    spatial meaning: the phantom blurred by a known PSF, which a reader can reason about;
//  - it falls fast: at sigma = 1.25 voxels it is 0.46 at a quarter of Nyquist, 0.046 at half,
//    4.5e-4 at Nyquist on an axis and 9e-11 at the grid's corner frequency, so what is cut off
//    at Nyquist (the aliasing that makes moire rings) is below what a float volume resolves,
//    while the blur (FWHM 2.9 voxels) still shows the phantom's small features.
// A Kaiser-Bessel window reaches exactly zero before Nyquist but its point spread has negative
// lobes that ring around every edge.
#include <fftw3.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <numbers>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "common/sysmem.hpp"
#include "fvr/error.hpp"
#include "fvr/geometry.hpp"
#include "fvr/phantom.hpp"

namespace fvr {
namespace {

using cplx = std::complex<double>;
constexpr double kPi = std::numbers::pi;

// The window's standard deviation in voxels of each axis (see the file comment).
constexpr double kWindowSigmaVoxels = 1.25;
// How far the window's point spread and a Gaussian's tails reach, in their sigmas: beyond 6
// sigma a Gaussian is below exp(-18) ~ 1.5e-8 of its peak, under float resolution.
constexpr double kReachSigmas = 6.0;
// The projection's grid is refined until the window at its Nyquist is below this (relative to
// the DC), so that the 2D inverse DFT is the continuous projection, not a truncated one.
constexpr double kProjectionCutoff = 1e-9;

// ---- RAII for double-precision FFTW (its own planner state, apart from the renderer's fftwf)

struct FftwFree {
  void operator()(void* p) const { fftw_free(p); }
};
using FftwBuffer = std::unique_ptr<fftw_complex[], FftwFree>;

FftwBuffer fftw_alloc_complex_checked(std::size_t count, const char* what) {
  auto* p = static_cast<fftw_complex*>(fftw_malloc(count * sizeof(fftw_complex)));
  if (!p) throw MemoryError(std::string("cannot allocate ") + what);
  return FftwBuffer(p);
}

struct FftwPlanFree {
  void operator()(fftw_plan p) const;
};
using FftwPlan = std::unique_ptr<std::remove_pointer_t<fftw_plan>, FftwPlanFree>;

// FFTW's planner (and plan destruction) is not thread-safe: one lock for this file's plans.
// These are the only double-precision plans in fvr, so no other lock guards this planner.
std::mutex& planner_mutex() {
  static std::mutex m;
  return m;
}

void FftwPlanFree::operator()(fftw_plan p) const {
  if (!p) return;
  std::lock_guard<std::mutex> lock(planner_mutex());
  fftw_destroy_plan(p);
}

// A c2r plan, in place, over the row-major grid n[0] x ... (n[rank-1] fastest, halved).
FftwPlan plan_c2r(int rank, const int* n, fftw_complex* data) {
  std::lock_guard<std::mutex> lock(planner_mutex());
  static bool threads_ready = false;
  if (!threads_ready) {
    if (fftw_init_threads() == 0) throw Error("band-limited phantom: FFTW threads failed");
    threads_ready = true;
  }
  fftw_plan_with_nthreads(std::max(1, omp_get_max_threads()));
  fftw_plan p = fftw_plan_dft_c2r(rank, n, data, reinterpret_cast<double*>(data), FFTW_ESTIMATE);
  if (!p) throw Error("band-limited phantom: FFTW could not plan the inverse transform");
  return FftwPlan(p);
}

// ---- sizes ------------------------------------------------------------------------------------

// The smallest n' >= n of the form 2^a 3^b 5^c 7^d (fast for FFTW).
std::int64_t good_size(std::int64_t n) {
  for (std::int64_t m = std::max<std::int64_t>(n, 1);; ++m) {
    std::int64_t r = m;
    for (std::int64_t p : {2, 3, 5, 7})
      while (r % p == 0) r /= p;
    if (r == 1) return m;
  }
}

std::string describe_grid(const Dims3& dims, const Vec3& spacing) {
  std::ostringstream os;
  os << dims[0] << " x " << dims[1] << " x " << dims[2] << " voxels of " << spacing[0] << " x "
     << spacing[1] << " x " << spacing[2];
  return os.str();
}

void check_spacing(const Vec3& spacing, const char* what) {
  for (int a = 0; a < 3; ++a)
    if (!(spacing[a] > 0.0) || !std::isfinite(spacing[a])) {
      std::ostringstream os;
      os << what << ": spacing must be positive, got " << spacing[0] << " x " << spacing[1] << " x "
         << spacing[2];
      throw ArgumentError(os.str());
    }
}

// ---- the analytic spectrum ----------------------------------------------------------------------

// The Fourier transform of the unit ball at |k| = rho, with q = 2 pi rho:
// 4 pi (sin q - q cos q) / q^3, by its series where that cancels.
double ball_transform(double q) {
  if (q < 0.1) {
    const double q2 = q * q;
    return 4.0 * kPi *
           (1.0 / 3.0 + q2 * (-1.0 / 30.0 + q2 * (1.0 / 840.0 + q2 * (-1.0 / 45360.0))));
  }
  return 4.0 * kPi * (std::sin(q) - q * std::cos(q)) / (q * q * q);
}

// An ellipsoid {c + M y : |y| <= 1}, M = rotation diag(semi_axes): its transform at k is
// density |det M| B(|M^T k|) e^{-2 pi i k.c}. mt = M^T, row-major.
struct EllipsoidSpectrum {
  double mt[9];
  double weight;  // density |det M|
  Vec3 c;
};

struct Spectrum {
  std::vector<EllipsoidSpectrum> ellipsoids;
  std::vector<Gaussian> gaussians;
  Vec3 window_sigma;  // physical

  explicit Spectrum(const Phantom& ph, const Vec3& spacing) {
    for (const Ellipsoid& e : ph.ellipsoids) {
      EllipsoidSpectrum s{};
      // M[r][j] = rotation[r][j] a_j; M^T[j][r] = M[r][j].
      for (int r = 0; r < 3; ++r)
        for (int j = 0; j < 3; ++j) s.mt[3 * j + r] = e.rotation[3 * r + j] * e.semi_axes[j];
      const double* m = s.mt;  // det M^T = det M
      const double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
                         m[2] * (m[3] * m[7] - m[4] * m[6]);
      s.weight = e.density * std::abs(det);
      s.c = e.centre;
      ellipsoids.push_back(s);
    }
    gaussians = ph.gaussians;
    for (int a = 0; a < 3; ++a) window_sigma[a] = kWindowSigmaVoxels * spacing[a];
  }

  double window(const Vec3& k) const {
    double q = 0.0;
    for (int a = 0; a < 3; ++a) q += window_sigma[a] * window_sigma[a] * k[a] * k[a];
    return std::exp(-2.0 * kPi * kPi * q);
  }

  // The windowed transform at k (cycles per unit length), e^{-2 pi i k.x} convention.
  cplx operator()(const Vec3& k) const {
    cplx sum = 0.0;
    for (const EllipsoidSpectrum& e : ellipsoids) {
      const double u0 = e.mt[0] * k[0] + e.mt[1] * k[1] + e.mt[2] * k[2];
      const double u1 = e.mt[3] * k[0] + e.mt[4] * k[1] + e.mt[5] * k[2];
      const double u2 = e.mt[6] * k[0] + e.mt[7] * k[1] + e.mt[8] * k[2];
      const double b =
          e.weight * ball_transform(2.0 * kPi * std::sqrt(u0 * u0 + u1 * u1 + u2 * u2));
      const double ph = -2.0 * kPi * (k[0] * e.c[0] + k[1] * e.c[1] + k[2] * e.c[2]);
      sum += b * cplx(std::cos(ph), std::sin(ph));
    }
    for (const Gaussian& g : gaussians) {
      double q = 0.0, ph = 0.0;
      for (int a = 0; a < 3; ++a) {
        q += g.sigma[a] * g.sigma[a] * k[a] * k[a];
        ph -= 2.0 * kPi * k[a] * g.centre[a];
      }
      const double amp = g.amplitude * std::pow(2.0 * kPi, 1.5) * g.sigma[0] * g.sigma[1] *
                         g.sigma[2] * std::exp(-2.0 * kPi * kPi * q);
      sum += amp * cplx(std::cos(ph), std::sin(ph));
    }
    return sum * window(k);
  }

  // The band-limited phantom's support, padded by the window's reach: per axis, [lo, hi].
  void bounds(Vec3& lo, Vec3& hi) const {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::numeric_limits<double>::infinity();
      hi[a] = -lo[a];
    }
    for (const EllipsoidSpectrum& e : ellipsoids) {
      for (int a = 0; a < 3; ++a) {  // half extent along a: |row a of M| = |column a of M^T|
        const double h =
            std::sqrt(e.mt[a] * e.mt[a] + e.mt[3 + a] * e.mt[3 + a] + e.mt[6 + a] * e.mt[6 + a]);
        lo[a] = std::min(lo[a], e.c[a] - h);
        hi[a] = std::max(hi[a], e.c[a] + h);
      }
    }
    for (const Gaussian& g : gaussians)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], g.centre[a] - kReachSigmas * g.sigma[a]);
        hi[a] = std::max(hi[a], g.centre[a] + kReachSigmas * g.sigma[a]);
      }
    for (int a = 0; a < 3; ++a) {
      if (lo[a] > hi[a]) lo[a] = hi[a] = 0.0;  // empty phantom
      lo[a] -= kReachSigmas * window_sigma[a];
      hi[a] += kReachSigmas * window_sigma[a];
    }
  }
};

// The DFT frequency of index j on a periodic grid of m samples over length len.
double frequency(std::int64_t j, std::int64_t m, double len) {
  return static_cast<double>(j <= (m - 1) / 2 ? j : j - m) / len;
}

// Grid size along one axis: the period len = size * step must exceed the distance from either
// end of the output samples [x0, x1] to the far end of the content [lo, hi], so that no periodic
// copy of the content reaches an output sample; at least `count` samples; capped at `cap`
// (content that far outside the output is not worth an unbounded grid; it may wrap in).
std::int64_t grid_size(double lo, double hi, double x0, double x1, double step, std::int64_t count,
                       std::int64_t cap) {
  const double need = std::max(hi - x0, x1 - lo) / step + 1.0;
  std::int64_t m = count;
  if (std::isfinite(need) && need > static_cast<double>(count))
    m = static_cast<std::int64_t>(std::min(std::ceil(need), static_cast<double>(cap)));
  return good_size(std::max(m, count));
}

}  // namespace

Volume sample_phantom_band_limited(const Phantom& ph, const Dims3& dims, const Vec3& spacing) {
  for (int a = 0; a < 3; ++a)
    if (dims[a] <= 0 || !(spacing[a] > 0.0) || !std::isfinite(spacing[a]))
      throw ArgumentError(
          "sample_phantom_band_limited: dimensions and spacing must be positive, "
          "got " +
          describe_grid(dims, spacing));
  const Spectrum spec(ph, spacing);
  Vec3 lo{}, hi{};
  spec.bounds(lo, hi);

  // The periodic box: voxel i of n sits at (i - n/2) s; the grid holds the content and the
  // window's tails without wrap, at most twice the volume plus the window's reach.
  std::int64_t m[3];
  const std::int64_t reach[3] = {
      static_cast<std::int64_t>(std::ceil(kReachSigmas * kWindowSigmaVoxels)),
      static_cast<std::int64_t>(std::ceil(kReachSigmas * kWindowSigmaVoxels)),
      static_cast<std::int64_t>(std::ceil(kReachSigmas * kWindowSigmaVoxels))};
  for (int a = 0; a < 3; ++a) {
    const double x0 = static_cast<double>(-(dims[a] / 2)) * spacing[a];
    const double x1 = static_cast<double>(dims[a] - 1 - dims[a] / 2) * spacing[a];
    m[a] = grid_size(lo[a], hi[a], x0, x1, spacing[a], dims[a], 2 * dims[a] + 2 * reach[a]);
  }
  const std::int64_t mx = m[0], my = m[1], mz = m[2], hx = mx / 2 + 1;
  if (std::max({mx, my, mz}) > std::numeric_limits<int>::max() / 2)
    throw ArgumentError("sample_phantom_band_limited: the volume is too large (" +
                        describe_grid(dims, spacing) + ")");

  const std::size_t cells = static_cast<std::size_t>(mz) * my * hx;
  const std::size_t voxels = static_cast<std::size_t>(dims[0]) * dims[1] * dims[2];
  std::ostringstream what;
  what << "the band-limited phantom (" << dims[0] << " x " << dims[1] << " x " << dims[2] << ", a "
       << mx << " x " << my << " x " << mz << " double FFT)";
  detail::require_host_memory(cells * sizeof(fftw_complex) + voxels * sizeof(float) +
                                  static_cast<std::size_t>(mx + my + mz) * 64 *
                                      (ph.ellipsoids.size() + ph.gaussians.size() + 1),
                              what.str());

  FftwBuffer buf = fftw_alloc_complex_checked(cells, "the band-limited phantom's spectrum");
  const int n[3] = {static_cast<int>(mz), static_cast<int>(my), static_cast<int>(mx)};
  FftwPlan plan = plan_c2r(3, n, buf.get());  // ESTIMATE: does not touch the buffer

  // Separable factors, one table per axis: frequencies, the window, each ellipsoid's and each
  // Gaussian's phase e^{-2 pi i k_a c_a} (times the Gaussian's own 1D factor). The periodic
  // samples of the band-limited phantom are (1/V) sum_k F(k) W(k) e^{2 pi i k.x}, V the box's
  // volume; 1/V goes into the window's x table.
  const double len[3] = {static_cast<double>(mx) * spacing[0], static_cast<double>(my) * spacing[1],
                         static_cast<double>(mz) * spacing[2]};
  const std::int64_t count[3] = {hx, my, mz};
  const std::size_t ne = spec.ellipsoids.size(), ng = spec.gaussians.size();
  std::vector<double> freq[3], win[3];
  std::vector<std::vector<cplx>> ephase[3], gfac[3];
  for (int a = 0; a < 3; ++a) {
    freq[a].resize(static_cast<std::size_t>(count[a]));
    win[a].resize(freq[a].size());
    ephase[a].assign(ne, std::vector<cplx>(freq[a].size()));
    gfac[a].assign(ng, std::vector<cplx>(freq[a].size()));
    for (std::int64_t j = 0; j < count[a]; ++j) {
      const std::size_t js = static_cast<std::size_t>(j);
      // Even sizes: the Nyquist plane's sign is ambiguous (k and -k alias); it is left at zero,
      // where the window is below 5e-4 anyway.
      const bool nyquist = m[a] % 2 == 0 && j == m[a] / 2;
      const double k = frequency(j, m[a], len[a]);
      freq[a][js] = k;
      const double s = spec.window_sigma[a];
      win[a][js] = nyquist ? 0.0 : std::exp(-2.0 * kPi * kPi * s * s * k * k);
      for (std::size_t e = 0; e < ne; ++e) {
        const double p = -2.0 * kPi * k * spec.ellipsoids[e].c[a];
        ephase[a][e][js] = cplx(std::cos(p), std::sin(p));
      }
      for (std::size_t g = 0; g < ng; ++g) {
        const Gaussian& ga = spec.gaussians[g];
        const double p = -2.0 * kPi * k * ga.centre[a];
        const double amp = std::sqrt(2.0 * kPi) * ga.sigma[a] *
                           std::exp(-2.0 * kPi * kPi * ga.sigma[a] * ga.sigma[a] * k * k) *
                           (a == 0 ? ga.amplitude : 1.0);
        gfac[a][g][js] = amp * cplx(std::cos(p), std::sin(p));
      }
    }
  }
  const double inv_volume = 1.0 / (len[0] * len[1] * len[2]);
  for (double& w : win[0]) w *= inv_volume;

#pragma omp parallel for schedule(static)
  for (std::int64_t zy = 0; zy < mz * my; ++zy) {
    const std::size_t z = static_cast<std::size_t>(zy / my), y = static_cast<std::size_t>(zy % my);
    fftw_complex* row = buf.get() + static_cast<std::size_t>(zy) * hx;
    const double wyz = win[1][y] * win[2][z];
    if (wyz == 0.0) {
      for (std::int64_t x = 0; x < hx; ++x) row[x][0] = row[x][1] = 0.0;
      continue;
    }
    const double ky = freq[1][y], kz = freq[2][z];
    std::vector<cplx> eyz(ne), gyz(ng);
    for (std::size_t e = 0; e < ne; ++e)
      eyz[e] = spec.ellipsoids[e].weight * ephase[1][e][y] * ephase[2][e][z];
    for (std::size_t g = 0; g < ng; ++g) gyz[g] = gfac[1][g][y] * gfac[2][g][z];
    for (std::int64_t x = 0; x < hx; ++x) {
      const std::size_t xs = static_cast<std::size_t>(x);
      const double w = win[0][xs] * wyz;
      cplx sum = 0.0;
      if (w != 0.0) {
        const double kx = freq[0][xs];
        for (std::size_t e = 0; e < ne; ++e) {
          const double* t = spec.ellipsoids[e].mt;
          const double u0 = t[0] * kx + t[1] * ky + t[2] * kz;
          const double u1 = t[3] * kx + t[4] * ky + t[5] * kz;
          const double u2 = t[6] * kx + t[7] * ky + t[8] * kz;
          const double b = ball_transform(2.0 * kPi * std::sqrt(u0 * u0 + u1 * u1 + u2 * u2));
          sum += b * eyz[e] * ephase[0][e][xs];
        }
        for (std::size_t g = 0; g < ng; ++g) sum += gyz[g] * gfac[0][g][xs];
        sum *= w;
      }
      row[x][0] = sum.real();
      row[x][1] = sum.imag();
    }
  }

  fftw_execute(plan.get());

  Volume v;
  v.dims = dims;
  v.spacing = spacing;
  for (int a = 0; a < 3; ++a) v.origin[a] = static_cast<double>(-(dims[a] / 2)) * spacing[a];
  v.data.assign(voxels, 0.0f);
  const double* real = reinterpret_cast<const double*>(buf.get());
  const std::int64_t stride = 2 * hx;  // padded rows of the in-place transform
  auto wrap = [](std::int64_t i, std::int64_t nn, std::int64_t mm) {
    const std::int64_t p = i - nn / 2;
    return p < 0 ? p + mm : p;
  };
#pragma omp parallel for schedule(static)
  for (std::int64_t k = 0; k < dims[2]; ++k) {
    const std::int64_t zk = wrap(k, dims[2], mz);
    for (std::int64_t j = 0; j < dims[1]; ++j) {
      const double* src = real + (zk * my + wrap(j, dims[1], my)) * stride;
      float* dst = v.data.data() + static_cast<std::size_t>((k * dims[1] + j) * dims[0]);
      for (std::int64_t i = 0; i < dims[0]; ++i)
        dst[i] = static_cast<float>(src[wrap(i, dims[0], mx)]);
    }
  }
  return v;
}

Image band_limited_projection(const Phantom& ph, const Vec3& spacing, const Mat3& r,
                              const Detector& d, const Vec3& centre) {
  validate_rotation(r);
  check_spacing(spacing, "band-limited projection");
  if (d.width <= 0 || d.height <= 0 || !(d.du > 0.0) || !(d.dv > 0.0) || !std::isfinite(d.du) ||
      !std::isfinite(d.dv)) {
    std::ostringstream os;
    os << "band-limited projection: the detector needs positive size and pixel pitch, got "
       << d.width << " x " << d.height << " pixels of " << d.du << " x " << d.dv;
    throw ArgumentError(os.str());
  }
  validate(d);
  const Spectrum spec(ph, spacing);
  const Vec3 cu = column(r, 0), cv = column(r, 1);

  // The content's extent on the detector: a sphere about the phantom origin holding the padded
  // bounding box, whose centre projects to -centre.(cu, cv).
  Vec3 lo{}, hi{};
  spec.bounds(lo, hi);
  Vec3 mid{};
  double radius = 0.0;
  for (int a = 0; a < 3; ++a) {
    mid[a] = 0.5 * (lo[a] + hi[a]) - centre[a];
    radius += 0.25 * (hi[a] - lo[a]) * (hi[a] - lo[a]);
  }
  radius = std::sqrt(radius);
  const double mu = mid[0] * cu[0] + mid[1] * cu[1] + mid[2] * cu[2];
  const double mv = mid[0] * cv[0] + mid[1] * cv[1] + mid[2] * cv[2];

  // Refine the pixel grid by q so that the window is below kProjectionCutoff at its Nyquist:
  // W(k) <= exp(-2 pi^2 sigma_min^2 |k|^2) on any plane.
  const double smin = std::min({spec.window_sigma[0], spec.window_sigma[1], spec.window_sigma[2]});
  auto refine = [&](double pitch) {
    const double need = pitch * std::sqrt(-2.0 * std::log(kProjectionCutoff)) / (kPi * smin);
    return static_cast<std::int64_t>(std::max(1.0, std::ceil(need)));
  };
  const std::int64_t qu = refine(d.du), qv = refine(d.dv);
  const double su = d.du / static_cast<double>(qu), sv = d.dv / static_cast<double>(qv);
  const std::int64_t w = d.width, h = d.height;
  const double u0 = static_cast<double>(-(w / 2)) * d.du,
               u1 = static_cast<double>(w - 1 - w / 2) * d.du;
  const double v0 = static_cast<double>(-(h / 2)) * d.dv,
               v1 = static_cast<double>(h - 1 - h / 2) * d.dv;
  const std::int64_t cap = 1 << 16;
  const std::int64_t mU = grid_size(mu - radius, mu + radius, u0, u1, su, qu * w, cap);
  const std::int64_t mV = grid_size(mv - radius, mv + radius, v0, v1, sv, qv * h, cap);
  const std::int64_t hu = mU / 2 + 1;
  const std::size_t cells = static_cast<std::size_t>(mV) * hu;
  std::ostringstream what;
  what << "the band-limited projection (a " << mU << " x " << mV << " double FFT)";
  detail::require_host_memory(
      cells * sizeof(fftw_complex) + static_cast<std::size_t>(w * h) * sizeof(float), what.str());

  FftwBuffer buf = fftw_alloc_complex_checked(cells, "the band-limited projection's spectrum");
  const int n[2] = {static_cast<int>(mV), static_cast<int>(mU)};
  FftwPlan plan = plan_c2r(2, n, buf.get());

  // P(u, v) = integral of f(centre + u cu + v cv + t d) dt has the transform
  // F(ku cu + kv cv) e^{2 pi i k.centre} (the Fourier slice theorem); 1 / (Lu Lv) normalises.
  const double lu = static_cast<double>(mU) * su, lv = static_cast<double>(mV) * sv;
  const double norm = 1.0 / (lu * lv);
#pragma omp parallel for schedule(dynamic, 4)
  for (std::int64_t b = 0; b < mV; ++b) {
    const double kv = frequency(b, mV, lv);
    const bool nyq_v = mV % 2 == 0 && b == mV / 2;
    for (std::int64_t a = 0; a < hu; ++a) {
      fftw_complex& out = buf.get()[static_cast<std::size_t>(b * hu + a)];
      if (nyq_v || (mU % 2 == 0 && a == mU / 2)) {
        out[0] = out[1] = 0.0;
        continue;
      }
      const double ku = frequency(a, mU, lu);
      const Vec3 k{ku * cu[0] + kv * cv[0], ku * cu[1] + kv * cv[1], ku * cu[2] + kv * cv[2]};
      const double p = 2.0 * kPi * (k[0] * centre[0] + k[1] * centre[1] + k[2] * centre[2]);
      const cplx val = spec(k) * cplx(std::cos(p), std::sin(p)) * norm;
      out[0] = val.real();
      out[1] = val.imag();
    }
  }
  fftw_execute(plan.get());

  Image img;
  img.width = d.width;
  img.height = d.height;
  img.du = d.du;
  img.dv = d.dv;
  img.pixels.assign(static_cast<std::size_t>(w * h), 0.0f);
  const double* real = reinterpret_cast<const double*>(buf.get());
  const std::int64_t stride = 2 * hu;
  for (std::int64_t b = 0; b < h; ++b) {
    std::int64_t fb = qv * (b - h / 2);
    if (fb < 0) fb += mV;
    for (std::int64_t a = 0; a < w; ++a) {
      std::int64_t fa = qu * (a - w / 2);
      if (fa < 0) fa += mU;
      img.pixels[static_cast<std::size_t>(a + w * b)] = static_cast<float>(real[fb * stride + fa]);
    }
  }
  return img;
}

}  // namespace fvr
