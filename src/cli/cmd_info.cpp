// `fvr info`: what a volume file holds, what rendering it needs, and what this build can do.
#include <algorithm>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>

#include "cli/cli_common.hpp"
#include "fvr/error.hpp"
#include "fvr/geometry.hpp"
#include "fvr/system.hpp"

namespace fvr::cli {

namespace {

struct InfoArgs {
  InputArgs input;
  RendererArgs renderer;
};

// Everything goes to `os` first and is printed at the end, so that an error prints only its line.
void print_row(std::ostream& os, const std::string& key, const std::string& value, int indent = 0) {
  std::string k =
      std::string(static_cast<std::size_t>(indent), ' ') + key + (key.empty() ? "" : ":");
  if (k.size() < 18) k.resize(18, ' ');
  os << k << " " << value << "\n";
}

std::string matrix_row(const Mat3& m, int r) {
  std::ostringstream os;
  os.precision(6);
  os << "[" << m[3 * r] << ", " << m[3 * r + 1] << ", " << m[3 * r + 2] << "]";
  return os.str();
}

void print_volume(std::ostream& os, const LoadedInput& in, const RenderOptions& opt) {
  const Volume& v = in.volume;
  print_row(os, "input", in.name);
  print_row(os, "format", in.info.format);
  print_row(os, "component type",
            in.info.component_type +
                (in.info.components > 1 ? " (" + std::to_string(in.info.components) + " components)"
                                        : ""));
  print_row(os, "dims", dims_text(v.dims) + " voxels");
  print_row(os, "spacing", vec_text(v.spacing));
  print_row(os, "origin", vec_text(v.origin));
  for (int r = 0; r < 3; ++r) print_row(os, r == 0 ? "direction" : "", matrix_row(v.direction, r));
  Vec3 e = physical_extent(v);
  print_row(os, "extent", vec_text(e));

  double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum = 0.0;
  for (float x : v.data) {
    lo = std::min<double>(lo, x);
    hi = std::max<double>(hi, x);
    sum += x;
  }
  std::ostringstream vr;
  vr.precision(6);
  vr << "min " << lo << ", max " << hi << ", mean "
     << (v.data.empty() ? 0.0 : sum / static_cast<double>(v.data.size()));
  print_row(os, "values", vr.str());
  if (in.info.files.size() > 1)
    print_row(os, "files", std::to_string(in.info.files.size()) + " (header and data)");

  // A volume that cannot be rendered with these options is still described.
  Detector d;
  MemoryPlan m;
  try {
    d = resolve_detector(opt.detector, v);
    m = plan_memory(v.dims, v.spacing, opt);
  } catch (const ArgumentError& e) {
    print_row(os, "renderable", std::string("no, with these options: ") + e.what());
    return;
  }
  std::ostringstream ds;
  ds.precision(6);
  ds << d.width << " x " << d.height << " pixels of " << d.du << " x " << d.dv;
  print_row(os, "detector", ds.str());

  os << "memory (" << method_name(opt.method) << "/" << backend_name(opt.backend);
  if (opt.method == Method::fourier) os << ", " << filter_name(opt.filter) << ", pad " << opt.pad;
  os << (opt.backend == Backend::cuda ? ", device memory" : "") << "):\n";
  if (opt.method == Method::fourier) {
    print_row(os, "padded grid", dims_text(m.padded), 2);
    print_row(os, "image FFT", std::to_string(m.fft_width) + " x " + std::to_string(m.fft_height),
              2);
  }
  print_row(os, "volume", format_bytes(m.volume_bytes), 2);
  if (opt.method == Method::fourier) {
    print_row(os, "spectrum", format_bytes(m.spectrum_bytes), 2);
    print_row(os, "per view", format_bytes(m.per_view_bytes), 2);
  }
  for (const auto& [stage, bytes] : m.stages) print_row(os, stage, format_bytes(bytes), 4);
  print_row(os, "total", format_bytes(m.total_bytes), 2);
  const std::size_t avail = available_host_memory();
  print_row(os, "available host", format_bytes(avail), 2);
  if (opt.backend == Backend::cpu)
    print_row(
        os, "fits",
        m.total_bytes <= avail ? "yes" : "no: " + format_bytes(m.total_bytes - avail) + " short",
        2);
  else
    print_row(os, "fits", "checked against the device when rendering", 2);
}

int run_info(const InfoArgs& a) {
  std::ostringstream os;
  if (!a.input.input.empty() || !a.input.raw_dims.empty()) {
    const RenderOptions opt = make_render_options(a.renderer);
    LoadedInput in = load_input(a.input, nullptr);
    print_volume(os, in, opt);
  }
  os << "build:\n";
  std::istringstream bi(build_info());
  for (std::string line; std::getline(bi, line);)
    if (!line.empty()) os << "  " << line << "\n";
  os << "backends:\n";
  for (Backend b : {Backend::cpu, Backend::cuda})
    print_row(os, backend_name(b), backend_available(b) ? "available" : "not available", 2);
  std::cout << os.str();
  return 0;
}

}  // namespace

Command add_info_command(CLI::App& parent) {
  auto a = std::make_shared<InfoArgs>();
  CLI::App* app = parent.add_subcommand(
      "info", "Describe a volume and the memory rendering it needs; show what fvr was built with");
  add_input_options(*app, a->input, "volume file or folder, or phantom:NAME[:N] (optional)");
  add_renderer_options(*app, a->renderer);
  return {app, [a] { return run_info(*a); }};
}

}  // namespace fvr::cli
