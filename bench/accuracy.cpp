// Accuracy table: relative L2 error of every filter, with and without compensation, at pad 1
// and 2, against the analytic line integrals of the Gaussian phantom, over oblique views.
// Prints the Markdown tables that README.md's "Accuracy" section records. The second table is
// the error against the converged render (kb:8, pad 3) on content that fills its box: the
// box-filling Gaussians on an odd, anisotropic grid, and the real CTs of DATA_DIR (skipped when
// absent), over 6 axis and 4 oblique views.
//
//   fvr_accuracy [N] [backend] [DATA_DIR]      (default 64 cpu, no real data)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_util.hpp"
#include "fvr/fvr.hpp"

using fvr::bench::rel_l2;
using fvr::bench::stats;

namespace {

// Worst error over 6 axis and 4 oblique views of each filter (pad 2, compensated) against the
// converged render of the same volume, one row per filter, one column per volume.
void converged_table(const std::vector<std::pair<std::string, fvr::Volume>>& vols,
                     fvr::Backend backend) {
  std::vector<fvr::Mat3> views;
  for (const char* a : {"x", "y", "z", "-x", "-y", "-z"})
    views.push_back(fvr::rotation_for_axis(a));
  views.push_back(fvr::rotation_from_azimuth_elevation(30, 20));
  views.push_back(fvr::rotation_from_azimuth_elevation(45, 35.264));
  views.push_back(fvr::rotation_from_azimuth_elevation(90, 0));
  views.push_back(fvr::rotation_from_euler_zyz(200, 63, 11));
  const std::vector<std::string> filters = {"trilinear", "cubic", "kb:4", "kb:5", "kb:6"};
  std::vector<std::vector<double>> worst(filters.size(), std::vector<double>(vols.size(), 0.0));
  for (std::size_t c = 0; c < vols.size(); ++c) {
    fvr::RenderOptions ro;
    ro.backend = backend;
    ro.filter = fvr::parse_filter("kb:8");
    ro.pad = 3;
    std::vector<fvr::Image> refs;
    {
      auto ref = fvr::make_renderer(vols[c].second, ro);
      for (const auto& v : views) refs.push_back(ref->render(v));
    }
    for (std::size_t f = 0; f < filters.size(); ++f) {
      fvr::RenderOptions opt;
      opt.backend = backend;
      opt.filter = fvr::parse_filter(filters[f]);
      auto r = fvr::make_renderer(vols[c].second, opt);
      for (std::size_t i = 0; i < views.size(); ++i)
        worst[f][c] = std::max(worst[f][c], rel_l2(r->render(views[i]).pixels, refs[i].pixels));
    }
  }
  std::printf(
      "\nAgainst the converged render (kb:8, pad 3): worst relative L2 over 6 axis and 4 "
      "oblique views, pad 2, compensated, %s backend\n\n| filter |",
      fvr::backend_name(backend).c_str());
  for (const auto& v : vols) std::printf(" %s |", v.first.c_str());
  std::printf("\n|---|");
  for (std::size_t c = 0; c < vols.size(); ++c) std::printf("---|");
  std::printf("\n");
  for (std::size_t f = 0; f < filters.size(); ++f) {
    std::printf("| %s%s |", filters[f].c_str(), filters[f] == "kb:5" ? " (default)" : "");
    for (double e : worst[f]) std::printf(" %.2e |", e);
    std::printf("\n");
  }
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::int64_t n = argc > 1 ? std::atoll(argv[1]) : 64;
    const fvr::Backend backend = fvr::parse_backend(argc > 2 ? argv[2] : "cpu");
    const fvr::Dims3 dims = {n, n, n};
    const fvr::Vec3 spacing = {1, 1, 1};
    fvr::Phantom ph = fvr::gaussian_phantom(dims, spacing);
    fvr::Volume vol = fvr::sample_phantom(ph, dims, spacing);
    const std::vector<fvr::Mat3> views = {fvr::rotation_from_azimuth_elevation(30, 20),
                                          fvr::rotation_from_azimuth_elevation(45, 35.264),
                                          fvr::rotation_from_azimuth_elevation(73, -40, 15),
                                          fvr::rotation_from_azimuth_elevation(151, 12, -30),
                                          fvr::rotation_from_euler_zyz(200, 63, 11)};
    std::vector<fvr::Image> refs;
    fvr::Detector det = fvr::resolve_detector({}, vol);
    for (const auto& v : views) refs.push_back(fvr::analytic_projection(ph, v, det));

    std::printf(
        "Gaussian phantom %lld^3, %zu oblique views, %s backend; worst (median) "
        "relative L2 error over the views\n\n",
        static_cast<long long>(n), views.size(), fvr::backend_name(backend).c_str());
    std::printf("| filter | pad 1, compensated | pad 1, raw | pad 2, compensated | pad 2, raw |\n");
    std::printf("|---|---|---|---|---|\n");
    const std::vector<std::string> filters = {"nearest", "trilinear", "sinc:5", "cubic",
                                              "kb:4",    "kb:5",      "kb:6",   "kb:8"};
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
          const fvr::bench::Stats e = stats(errs);
          std::printf(" %.2e (%.2e) |", e.max, e.median);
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
      const fvr::bench::Stats e = stats(errs);
      std::printf("| ray sum, step %.2f | %.2e (%.2e) | | | |\n", step, e.max, e.median);
    }

    std::vector<std::pair<std::string, fvr::Volume>> vols;
    const fvr::Dims3 bd = {45, 38, 51};
    const fvr::Vec3 bs = {1.0, 1.3, 0.7};
    vols.emplace_back("gaussians-box 45x38x51 (1, 1.3, 0.7)",
                      fvr::sample_phantom(fvr::box_gaussian_phantom(bd, bs), bd, bs));
    const std::string dir = argc > 3 ? argv[3] : "";
    const std::pair<const char*, const char*> cts[] = {
        {"CT head", "ct_head_vtk_quarter/quarter.nhdr"},
        {"tooth", "ct_tooth/tooth.nrrd"},
        {"chest", "ct_chest_lidc2/LIDC2.mha"},
        {"bonsai", "ct_bonsai/bonsai.vti"}};
    for (const auto& [name, rel] : cts) {
      const std::string path = dir + "/" + rel;
      if (!dir.empty() && std::filesystem::exists(path)) {
        fvr::Volume v = fvr::read_volume(path);
        char label[128];
        std::snprintf(label, sizeof label, "%s %lldx%lldx%lld", name,
                      static_cast<long long>(v.dims[0]), static_cast<long long>(v.dims[1]),
                      static_cast<long long>(v.dims[2]));
        vols.emplace_back(label, std::move(v));
      }
    }
    converged_table(vols, backend);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fvr_accuracy: error: %s\n", e.what());
    return 1;
  }
}
