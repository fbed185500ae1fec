// `fvr phantom`: writes a sampled analytic phantom as a volume file.
#include <iostream>
#include <memory>

#include "cli/cli_common.hpp"
#include "fvr/error.hpp"
#include "fvr/io.hpp"
#include "fvr/phantom.hpp"
#include "fvr/system.hpp"

namespace fvr::cli {

namespace {

struct PhantomArgs {
  std::string name, output;
  std::int64_t size = 128;
  std::string dims, spacing;
  bool quiet = false;
};

int run_phantom(const PhantomArgs& a) {
  Dims3 dims{a.size, a.size, a.size};
  if (!a.dims.empty()) {
    std::vector<std::int64_t> d = parse_integers(a.dims, "--dims", 3, 3, true);
    dims = {d[0], d[1], d[2]};
  }
  for (std::int64_t d : dims)
    if (d < 2 || d > 4096)
      throw ArgumentError("phantom dimensions must be 2 to 4096 voxels, got " + dims_text(dims));
  Vec3 spacing{1.0, 1.0, 1.0};
  if (!a.spacing.empty()) {
    std::vector<double> s = parse_numbers(a.spacing, "--spacing", 1, 3);
    spacing = s.size() == 3 ? Vec3{s[0], s[1], s[2]} : Vec3{s[0], s[0], s[0]};
    for (double v : spacing)
      if (!(v > 0))
        throw ArgumentError("--spacing: voxel spacing must be positive, got " + a.spacing);
  }
  check_writable(a.output);
  Phantom ph = make_phantom(a.name, dims, spacing);
  require_host_memory(float_bytes(static_cast<std::size_t>(dims[0] * dims[1] * dims[2])),
                      "the phantom (" + dims_text(dims) + ")");
  Volume v = phantom_volume(a.name, ph, dims, spacing);  // as phantom:NAME inputs
  write_volume(v, a.output);
  if (!a.quiet)
    std::cout << "wrote " << a.output << ": " << a.name << " phantom, " << dims_text(dims)
              << " voxels, spacing " << vec_text(spacing) << "\n";
  return 0;
}

}  // namespace

Command add_phantom_command(CLI::App& parent) {
  auto a = std::make_shared<PhantomArgs>();
  CLI::App* app = parent.add_subcommand("phantom", "Write an analytic phantom as a volume file");
  app->add_option("NAME", a->name,
                  "gaussians, gaussians-box, shepp-logan (band-limited) or shepp-logan-hard")
      ->required();
  app->add_option("-o,--output", a->output,
                  "volume file (.nrrd .nhdr .mha .mhd .nii .nii.gz .tif .raw)")
      ->type_name("OUT")
      ->required();
  CLI::Option* size =
      app->add_option("--size", a->size, "voxels per side")->type_name("N")->capture_default_str();
  app->add_option("--dims", a->dims, "voxels along x, y, z")->type_name("X,Y,Z")->excludes(size);
  app->add_option("--spacing", a->spacing, "voxel spacing (one value or three)")
      ->type_name("A,B,C");
  app->add_flag("-q,--quiet", a->quiet, "print nothing on success");
  return {app, [a] { return run_phantom(*a); }};
}

}  // namespace fvr::cli
