#include "common/fourier_plan.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "fvr/error.hpp"

namespace fvr::detail {

std::int64_t good_fft_size(std::int64_t m) {
  if (m < 2) m = 2;
  for (std::int64_t n = m + (m % 2);; n += 2) {
    std::int64_t r = n;
    for (std::int64_t f : {2, 3, 5, 7})
      while (r % f == 0) r /= f;
    if (r == 1) return n;
  }
}

math::SpectrumLayout FourierPlan::layout() const {
  math::SpectrumLayout L;
  L.px = static_cast<int>(padded[0]);
  L.py = static_cast<int>(padded[1]);
  L.pz = static_cast<int>(padded[2]);
  L.hx = L.px / 2 + 1;
  return L;
}

std::size_t FourierPlan::spectrum_elements() const {
  return static_cast<std::size_t>(padded[0] / 2 + 1) * static_cast<std::size_t>(padded[1]) *
         static_cast<std::size_t>(padded[2]);
}

namespace {
// A number as %g: "1e-12", not std::to_string's "0.000000".
std::string g6(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}
// Padded sizes above this would not index in 32-bit ints inside the kernels.
constexpr std::int64_t kMaxPadded = 1 << 14;
}  // namespace

// `opt` has passed validate() (make_renderer, plan_memory); what depends on the volume is
// checked here.
FourierPlan make_fourier_plan(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt) {
  FourierPlan plan;
  plan.dims = dims;
  plan.spacing = spacing;
  plan.filter = resolve_filter(opt.filter, opt.pad);
  plan.compensate = opt.compensate;

  Vec3 centre = opt.centre ? *opt.centre : default_centre_index(dims);
  for (int a = 0; a < 3; ++a) {
    if (dims[a] <= 0 || dims[a] > kMaxPadded)
      throw ArgumentError("volume dimension " + std::to_string(dims[a]) + " along " + "xyz"[a] +
                          " is out of range (1 to " + std::to_string(kMaxPadded) + ")");
    if (!(std::isfinite(spacing[a]) && spacing[a] > 0))
      throw ArgumentError("voxel spacing must be positive and finite");
    const double want = std::ceil(opt.pad * static_cast<double>(dims[a]) - 1e-9);
    if (!(want <= static_cast<double>(kMaxPadded)))
      throw ArgumentError("padded size " + std::to_string(static_cast<long long>(want)) +
                          " along " + "xyz"[a] + " is too large (at most " +
                          std::to_string(kMaxPadded) + ")");
    std::int64_t p = good_fft_size(static_cast<std::int64_t>(want));
    if (p > kMaxPadded) throw ArgumentError("padded size " + std::to_string(p) + " is too large");
    plan.padded[a] = p;
    plan.origin[a] = static_cast<std::int64_t>(std::floor(centre[a]));
    plan.centre_frac_phys[a] = (centre[a] - std::floor(centre[a])) * spacing[a];
    // The whole volume must lie within half a period of the centre, or the DFT would wrap it.
    std::int64_t lo = -plan.origin[a], hi = dims[a] - 1 - plan.origin[a];
    if (lo < -p / 2 || hi >= p / 2) {
      std::ostringstream os;
      os << "rotation centre " << centre[a] << " on axis "
         << "xyz"[a] << " is too far from the volume for padding " << opt.pad
         << " (the volume must lie within half the padded size of it); increase the padding";
      throw ArgumentError(os.str());
    }
    auto& w = plan.weights[a];
    w.resize(static_cast<std::size_t>(dims[a]));
    for (std::int64_t i = 0; i < dims[a]; ++i) {
      double x = static_cast<double>(i - plan.origin[a]) / static_cast<double>(p);
      w[static_cast<std::size_t>(i)] =
          static_cast<float>(math::spatial_weight(plan.filter, x, opt.compensate));
    }
  }

  Volume shape;
  shape.dims = dims;
  shape.spacing = spacing;
  plan.detector = resolve_detector(opt.detector, shape);
  // Inverse-FFT period. The projection of the volume lies within r_max of the centre (the
  // farthest corner of the voxel box); its periodic copies must stay off the detector:
  // period >= half the detector + r_max (+ a few pixels for the tails of the band-limited
  // projection). With full_period, the period is the largest padded extent instead.
  double r_max = 0.0, extent = 0.0;
  for (int a = 0; a < 3; ++a) {
    double lo = (-0.5 - centre[a]) * spacing[a], hi = (dims[a] - 0.5 - centre[a]) * spacing[a];
    double far = std::max(std::fabs(lo), std::fabs(hi));
    r_max += far * far;
    extent = std::max(extent, static_cast<double>(plan.padded[a]) * spacing[a]);
  }
  r_max = std::sqrt(r_max);
  auto period = [&](int pixels, double size) {
    double need = opt.full_period ? extent / size : 0.5 * pixels + r_max / size + 4.0;
    // Bounded before the search: a pixel of 1e-12 would otherwise search for minutes.
    if (!(need <= static_cast<double>(kMaxPadded)))
      throw ArgumentError("the detector's pixels (" + g6(size) +
                          ") are too small for this volume: the inverse FFT would need " +
                          (std::isfinite(need) ? std::to_string(static_cast<long long>(need))
                                               : std::string("an unbounded number of")) +
                          " samples per side (at most " + std::to_string(kMaxPadded) + ")");
    std::int64_t n = static_cast<std::int64_t>(std::ceil(need - 1e-6));
    return static_cast<int>(good_fft_size(std::max<std::int64_t>(pixels, n)));
  };
  plan.mu = period(plan.detector.width, plan.detector.du);
  plan.mv = period(plan.detector.height, plan.detector.dv);
  if (plan.mu > kMaxPadded || plan.mv > kMaxPadded)
    throw ArgumentError("the detector's pixels are too small for this volume (inverse FFT of " +
                        std::to_string(plan.mu) + " x " + std::to_string(plan.mv) + ")");
  return plan;
}

math::SliceGeometry make_slice_geometry(const FourierPlan& plan, const Mat3& r) {
  validate_rotation(r);
  math::SliceGeometry G;
  const Detector& d = plan.detector;
  for (int i = 0; i < 3; ++i) {
    // Physical frequency of sample (p, q) is p / (mu du) * u + q / (mv dv) * v; grid
    // coordinate i is that times P_i s_i.
    double ext = static_cast<double>(plan.padded[i]) * plan.spacing[i];
    G.a0[i] = static_cast<float>(r[3 * i + 0] * ext / (plan.mu * d.du));
    G.a1[i] = static_cast<float>(r[3 * i + 1] * ext / (plan.mv * d.dv));
    G.band[i] = static_cast<float>(plan.padded[i] / 2);
    // The band-edge twin (slice_math.hpp, band_edge_weight): with the ray perpendicular to
    // axis i the slice holds both g_i = +P_i/2 and -P_i/2; they are one 2D DFT sample when the
    // twin's offset (mu du u_i / s_i, mv dv v_i / s_i) is a multiple of (mu, mv).
    const double ray = r[3 * i + 2];
    auto integer = [](double x) { return std::fabs(x - std::round(x)) < 1e-6; };
    const bool same_bin = integer(r[3 * i + 0] * d.du / plan.spacing[i]) &&
                          integer(r[3 * i + 1] * d.dv / plan.spacing[i]);
    G.edge[i] = (std::fabs(ray) < 1e-7 && !same_bin) ? 0.5f : 1.0f;
  }
  G.mu = plan.mu;
  G.mv = plan.mv;
  const Vec3& c = plan.centre_frac_phys;
  double du_shift = c[0] * r[0] + c[1] * r[3] + c[2] * r[6];
  double dv_shift = c[0] * r[1] + c[1] * r[4] + c[2] * r[7];
  G.shifted = (du_shift != 0.0 || dv_shift != 0.0);
  G.phase_u = static_cast<float>(du_shift / (plan.mu * d.du));
  G.phase_v = static_cast<float>(dv_shift / (plan.mv * d.dv));
  G.scale = static_cast<float>(plan.spacing[0] * plan.spacing[1] * plan.spacing[2] /
                               (plan.mu * d.du * plan.mv * d.dv));
  return G;
}

}  // namespace fvr::detail
