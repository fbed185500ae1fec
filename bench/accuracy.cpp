// Accuracy table: relative L2 error of every filter, with and without compensation, at pad 1
// and 2, against the analytic line integrals of the Gaussian phantom, over oblique views.
// Prints the Markdown table that README.md's "Accuracy" section records.
//
//   fvr_accuracy [N] [backend]      (default 64 cpu)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "bench_util.hpp"
#include "fvr/fvr.hpp"

using fvr::bench::rel_l2;

int main(int argc, char** argv) {
  try {
    const std::int64_t n = argc > 1 ? std::atoll(argv[1]) : 64;
    const fvr::Backend backend = fvr::parse_backend(argc > 2 ? argv[2] : "cpu");
    const fvr::Dims3 dims = {n, n, n};
    const fvr::Vec3 spacing = {1, 1, 1};
    fvr::Phantom ph = fvr::gaussian_phantom(dims, spacing);
    fvr::Volume vol = fvr::sample_phantom(ph, dims, spacing);
    const std::vector<fvr::Mat3> views = {
        fvr::rotation_from_azimuth_elevation(30, 20),
        fvr::rotation_from_azimuth_elevation(45, 35.264),
        fvr::rotation_from_azimuth_elevation(73, -40, 15),
        fvr::rotation_from_azimuth_elevation(151, 12, -30),
        fvr::rotation_from_euler_zyz(200, 63, 11)};
    std::vector<fvr::Image> refs;
    fvr::Detector det = fvr::resolve_detector({}, vol);
    for (const auto& v : views) refs.push_back(fvr::analytic_projection(ph, v, det));

    std::printf("Gaussian phantom %lld^3, %zu oblique views, %s backend; worst (median) "
                "relative L2 error over the views\n\n",
                static_cast<long long>(n), views.size(), fvr::backend_name(backend).c_str());
    std::printf("| filter | pad 1, compensated | pad 1, raw | pad 2, compensated | pad 2, raw |\n");
    std::printf("|---|---|---|---|---|\n");
    const std::vector<std::string> filters = {"nearest", "trilinear", "sinc:5", "cubic",
                                              "kb:4",    "kb:6",      "kb:8"};
    for (const std::string& name : filters) {
      std::printf("| %s |", name.c_str());
      for (double pad : {1.0, 2.0}) {
        for (bool comp : {true, false}) {
          fvr::RenderOptions opt;
          opt.backend = backend;
          opt.filter = fvr::parse_filter(name);
          opt.pad = pad;
          opt.compensate = comp;
          auto r = fvr::make_renderer(vol, opt);
          std::vector<double> errs;
          for (std::size_t i = 0; i < views.size(); ++i)
            errs.push_back(rel_l2(r->render(views[i]).pixels, refs[i].pixels));
          std::sort(errs.begin(), errs.end());
          std::printf(" %.2e (%.2e) |", errs.back(), errs[errs.size() / 2]);
        }
      }
      std::printf("\n");
    }
    for (double step : {0.5, 0.25}) {
      fvr::RenderOptions opt;
      opt.backend = backend;
      opt.method = fvr::Method::raycast;
      opt.ray_step = step;
      auto r = fvr::make_renderer(vol, opt);
      std::vector<double> errs;
      for (std::size_t i = 0; i < views.size(); ++i)
        errs.push_back(rel_l2(r->render(views[i]).pixels, refs[i].pixels));
      std::sort(errs.begin(), errs.end());
      std::printf("| ray sum, step %.2f | %.2e (%.2e) | | | |\n", step, errs.back(),
                  errs[errs.size() / 2]);
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fvr_accuracy: error: %s\n", e.what());
    return 1;
  }
}
