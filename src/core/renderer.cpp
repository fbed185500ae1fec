#include "fvr/renderer.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <thread>

#include "core/backends.hpp"
#include "fvr/error.hpp"
#include "fvr_config.hpp"

namespace fvr {

Backend parse_backend(const std::string& s) {
  if (s == "cpu") return Backend::cpu;
  if (s == "cuda" || s == "gpu") return Backend::cuda;
  throw ArgumentError("unknown backend '" + s + "': expected cpu or cuda");
}

Method parse_method(const std::string& s) {
  if (s == "fourier" || s == "fvr") return Method::fourier;
  if (s == "raycast" || s == "raysum" || s == "ray") return Method::raycast;
  throw ArgumentError("unknown method '" + s + "': expected fourier or raycast");
}

std::string backend_name(Backend b) { return b == Backend::cpu ? "cpu" : "cuda"; }
std::string method_name(Method m) { return m == Method::fourier ? "fourier" : "raycast"; }

bool backend_available(Backend b) {
  if (b == Backend::cpu) return true;
#if FVR_HAVE_CUDA
  return detail::cuda_device_present();
#else
  return false;
#endif
}

SpectrumOrder parse_spectrum_order(const std::string& s) {
  if (s == "automatic" || s == "auto") return SpectrumOrder::automatic;
  if (s == "linear") return SpectrumOrder::linear;
  if (s == "bricked") return SpectrumOrder::bricked;
  throw ArgumentError("unknown spectrum order '" + s + "': expected automatic, linear or bricked");
}

std::string spectrum_order_name(SpectrumOrder o) {
  switch (o) {
    case SpectrumOrder::linear:
      return "linear";
    case SpectrumOrder::bricked:
      return "bricked";
    case SpectrumOrder::automatic:
      break;
  }
  return "automatic";
}

void Renderer::check_output(std::size_t views, std::span<float> out) const {
  const Detector& d = detector();
  std::size_t need = views * static_cast<std::size_t>(d.width) * static_cast<std::size_t>(d.height);
  if (out.size() != need)
    throw ArgumentError("output buffer holds " + std::to_string(out.size()) + " floats, " +
                        std::to_string(need) + " needed");
}

void Renderer::render_batch(std::span<const Mat3> views, std::span<float> out) {
  check_output(views.size(), out);
  std::size_t n = static_cast<std::size_t>(detector().width) * detector().height;
  for (std::size_t i = 0; i < views.size(); ++i) render(views[i], out.subspan(i * n, n));
}

void Renderer::render_device(std::span<const Mat3>, float*) {
  throw ArgumentError(description() +
                      " renders into host memory only; use the cuda backend for "
                      "device output");
}

void Renderer::render_device_async(std::span<const Mat3> views, float* d_out, DeviceStream) {
  render_device(views, d_out);  // throws: the CUDA renderers override both
}

Image Renderer::render(const Mat3& r) {
  const Detector& d = detector();
  Image img;
  img.width = d.width;
  img.height = d.height;
  img.du = d.du;
  img.dv = d.dv;
  img.pixels.resize(static_cast<std::size_t>(d.width) * d.height);
  render(r, std::span<float>(img.pixels));
  return img;
}

ImageStack Renderer::render_batch(std::span<const Mat3> views) {
  const Detector& d = detector();
  ImageStack s;
  s.width = d.width;
  s.height = d.height;
  s.count = static_cast<int>(views.size());
  s.du = d.du;
  s.dv = d.dv;
  s.pixels.resize(views.size() * static_cast<std::size_t>(d.width) * d.height);
  render_batch(views, std::span<float>(s.pixels));
  return s;
}

int resolve_threads(int requested) {
  if (requested < 0 || requested > max_threads)
    throw ArgumentError("threads must be 0 (all cores) to " + std::to_string(max_threads) +
                        ", got " + std::to_string(requested));
  if (requested > 0) return requested;
  return std::max(1u, std::thread::hardware_concurrency());
}

namespace {
// A number as %g: "1e-12", not std::to_string's "0.000000".
// Exponents without padding: "1e9", "1e-12".
std::string g6(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  std::string s = buf;
  if (auto e = s.find('e'); e != std::string::npos) {
    std::size_t d = e + 1;
    if (d < s.size() && s[d] == '+')
      s.erase(d, 1);
    else if (d < s.size() && s[d] == '-')
      ++d;
    while (d + 1 < s.size() && s[d] == '0') s.erase(d, 1);
  }
  return s;
}

// Values that would overflow float32 in the spectrum (or along a ray) give Inf/NaN images.
void check_value_range(const Volume& v) {
  double sum = 0.0;
  for (float x : v.data) sum += std::fabs(static_cast<double>(x));
  if (!(sum <= max_volume_sum)) {
    std::ostringstream os;
    os.precision(3);
    os << "the volume's values are too large for float32 rendering (the sum of |voxel| is " << sum
       << ", at most " << max_volume_sum << "); scale the volume down";
    throw ArgumentError(os.str());
  }
}

}  // namespace

void validate(const RenderOptions& opt) {
  if (opt.method != Method::fourier && opt.method != Method::raycast)
    throw ArgumentError("unknown method (" + std::to_string(static_cast<int>(opt.method)) + ")");
  if (opt.backend != Backend::cpu && opt.backend != Backend::cuda)
    throw ArgumentError("unknown backend (" + std::to_string(static_cast<int>(opt.backend)) + ")");
  if (opt.spectrum_order != SpectrumOrder::automatic &&
      opt.spectrum_order != SpectrumOrder::linear && opt.spectrum_order != SpectrumOrder::bricked)
    throw ArgumentError("unknown spectrum order (" +
                        std::to_string(static_cast<int>(opt.spectrum_order)) + ")");
  if (!(opt.pad >= min_pad && opt.pad <= max_pad))
    throw ArgumentError("padding factor must be between " + g6(min_pad) + " and " + g6(max_pad) +
                        ", got " + g6(opt.pad));
  try {
    resolve_filter(opt.filter, opt.pad);  // the width and beta bounds of parse_filter()
  } catch (const ArgumentError&) {
    throw;
  } catch (const Error& e) {
    throw ArgumentError(e.what());  // filter.cpp reports them as plain fvr::Error
  }
  if (opt.centre)
    for (double c : *opt.centre)
      if (!std::isfinite(c) || std::fabs(c) > max_centre_offset)
        throw ArgumentError("rotation centre must be finite and within " + g6(max_centre_offset) +
                            " voxels of the volume");
  validate(opt.detector);
  if (!(opt.ray_step >= min_ray_step && opt.ray_step <= max_ray_step))
    throw ArgumentError("ray step must be in [" + g6(min_ray_step) + ", " + g6(max_ray_step) +
                        "] smallest spacings, got " + g6(opt.ray_step));
  detail::resolve_threads(opt.threads);
  if (opt.device < 0 || opt.device > max_device)
    throw ArgumentError("CUDA device index must be 0 to " + std::to_string(max_device) + ", got " +
                        std::to_string(opt.device));
}

MemoryPlan plan_memory(const Dims3& dims, const Vec3& spacing, const RenderOptions& opt) {
  validate(opt);
  if (opt.backend == Backend::cuda) {
#if FVR_HAVE_CUDA
    return detail::plan_memory_cuda(dims, spacing, opt);
#else
    throw DeviceError("this build of fvr has no CUDA backend (rebuild with the CUDA toolkit)");
#endif
  }
  return detail::plan_memory_cpu(dims, spacing, opt);
}

std::unique_ptr<Renderer> make_renderer(const Volume& volume, const RenderOptions& opt) {
  validate(volume);
  validate(opt);
  check_value_range(volume);
  if (opt.backend == Backend::cuda) {
#if FVR_HAVE_CUDA
    const std::string& why = detail::cuda_unusable_reason(opt.device);
    if (!why.empty()) throw DeviceError(why);
    return opt.method == Method::fourier ? detail::make_fourier_cuda(volume, opt)
                                         : detail::make_raycast_cuda(volume, opt);
#else
    throw DeviceError("this build of fvr has no CUDA backend (rebuild with the CUDA toolkit)");
#endif
  }
  return opt.method == Method::fourier ? detail::make_fourier_cpu(volume, opt)
                                       : detail::make_raycast_cpu(volume, opt);
}

std::string build_info() {
  std::ostringstream os;
  os << "fvr " << FVR_VERSION << "\n";
  os << "CPU backend: " << detail::cpu_info() << "\n";
#if FVR_HAVE_ITK
  os << "ITK: " << FVR_ITK_VERSION << " (NRRD, MetaImage, NIfTI, DICOM, TIFF, VTK legacy)";
#else
  os << "ITK: not built in (no NRRD, MetaImage, NIfTI, DICOM, TIFF, VTK legacy)";
#endif
#if FVR_HAVE_PUGIXML
  os << "; VTK XML .vti through pugixml + zlib";
#else
  os << "; no VTK XML .vti (pugixml not built in)";
#endif
#if FVR_HAVE_PNG
  os << "; PNG through libpng\n";
#else
  os << "; no PNG (libpng not built in)\n";
#endif
#if FVR_HAVE_CUDA
  os << "CUDA backend: compiled in; " << detail::cuda_info() << "\n";
#else
  os << "CUDA backend: not compiled in\n";
#endif
  return os.str();
}

}  // namespace fvr
