// Renders one view of a Gaussian phantom through the installed fvr package and checks it
// against the phantom's exact projection. Exit 0 when both checks pass.
//   relative L2 error of the image < 1e-3 (the default kb:5 at pad 2 reaches ~5e-5 on these
//   band-limited Gaussians, README "Accuracy"; 1e-3 is kb:4's level, so a wrong geometry, a
//   missing compensation or a broken FFT all fail);
//   the image's total (sum x pixel area) within 1e-3 of the phantom's analytic integral
//   sum_g amplitude (2 pi)^(3/2) sx sy sz (every blob lies inside the detector).
#include <cmath>
#include <cstdio>
#include <exception>
#include <numbers>

#include <fvr/fvr.hpp>

int main() {
  try {
    const fvr::Dims3 dims{48, 48, 48};
    const fvr::Vec3 spacing{1.0, 1.0, 1.0};
    const fvr::Phantom ph = fvr::gaussian_phantom(dims, spacing);
    const fvr::Volume vol = fvr::sample_phantom(ph, dims, spacing);

    fvr::RenderOptions opt;  // Fourier, CPU, kb:5, pad 2, compensated
    opt.threads = 2;
    // The check a front end makes before a large allocation (fvr/system.hpp).
    fvr::require_host_memory(fvr::plan_memory(dims, spacing, opt).total_bytes, "the renderer");
    auto renderer = fvr::make_renderer(vol, opt);
    const fvr::Mat3 r = fvr::rotation_from_azimuth_elevation(30, 20);
    const fvr::Image img = renderer->render(r);
    const fvr::Image ref = fvr::analytic_projection(ph, r, renderer->detector());

    double num = 0, den = 0, total = 0;
    for (std::size_t i = 0; i < img.pixels.size(); ++i) {
      const double d = double(img.pixels[i]) - ref.pixels[i];
      num += d * d;
      den += double(ref.pixels[i]) * ref.pixels[i];
      total += img.pixels[i];
    }
    total *= img.du * img.dv;
    double exact = 0;
    for (const fvr::Gaussian& g : ph.gaussians)
      exact +=
          g.amplitude * std::pow(2 * std::numbers::pi, 1.5) * g.sigma[0] * g.sigma[1] * g.sigma[2];
    const double rel_l2 = std::sqrt(num / den), rel_total = std::abs(total - exact) / exact;
    std::printf(
        "fvr consumer: %dx%d view, rel. L2 error %.3g (limit 1e-3), total %.6g vs %.6g "
        "(rel. %.3g, limit 1e-3)\n",
        img.width, img.height, rel_l2, total, exact, rel_total);
    if (!(rel_l2 < 1e-3) || !(rel_total < 1e-3)) {
      std::printf("fvr consumer: FAILED\n");
      return 1;
    }
    std::printf("fvr consumer: ok\n");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fvr consumer: error: %s\n", e.what());
    return 1;
  }
}
