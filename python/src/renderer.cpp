// fvr.Renderer: a prepared volume (the plan) whose render() gives views as NumPy arrays, in CUDA
// arrays (out=) or as fvr.DeviceArray; its keyword arguments are the table of RenderOptions
// fields below.
#include <array>
#include <chrono>
#include <cstdint>
#include <iterator>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "bind.hpp"

using namespace pybind11::literals;

namespace fvr::python {
namespace {

class PyRenderer {
 public:
  PyRenderer(std::unique_ptr<fvr::Renderer> r, int device)
      : renderer_(std::move(r)), detector_(renderer_->detector()), device_(device) {}

  const fvr::Detector& detector() const { return detector_; }
  std::string description() const { return renderer_->description(); }
  bool renders_to_device() const { return renderer_->renders_to_device(); }

  py::dict times() const {
    fvr::StageTimes t = renderer_->times();
    return py::dict("upload_ms"_a = t.upload_ms, "prepare_ms"_a = t.prepare_ms,
                    "fft3d_ms"_a = t.fft3d_ms, "slice_ms"_a = t.slice_ms,
                    "ifft2d_ms"_a = t.ifft2d_ms, "crop_ms"_a = t.crop_ms,
                    "total_ms"_a = t.total_ms);
  }

  py::dict memory() const {
    fvr::MemoryPlan m = renderer_->memory();
    return py::dict("padded"_a = py::make_tuple(m.padded[0], m.padded[1], m.padded[2]),
                    "fft_width"_a = m.fft_width, "fft_height"_a = m.fft_height,
                    "volume_bytes"_a = m.volume_bytes, "spectrum_bytes"_a = m.spectrum_bytes,
                    "per_view_bytes"_a = m.per_view_bytes, "total_bytes"_a = m.total_bytes);
  }

  py::object render(py::handle rotations, py::handle out, py::handle device, py::handle stream) {
    bool single = false;
    std::vector<fvr::Mat3> views = parse_views(rotations, single);
    const py::ssize_t h = detector_.height, w = detector_.width;
    std::vector<std::int64_t> shape = {h, w};
    if (!single) shape.insert(shape.begin(), static_cast<std::int64_t>(views.size()));
    const std::size_t count = views.size() * static_cast<std::size_t>(h * w);

    if (!out.is_none() && !device.is_none())
      throw ArgumentError("give either out= or device=, not both");
    if (!stream.is_none() && (out.is_none() || py::isinstance<py::array>(out)))
      throw ArgumentError(
          "stream= goes with out= (a CUDA array): the images of device='cuda' are complete "
          "when render() returns");
    std::string dev = device.is_none() ? "cpu" : arg_str(device, "device");
    if (dev == "gpu") dev = "cuda";
    if (dev != "cpu" && dev != "cuda")
      throw ArgumentError("device must be 'cpu' or 'cuda', got '" + dev.substr(0, 40) + "'");

    if (out.is_none() && dev == "cpu") {
      checked_bytes(count, sizeof(float),
                    "the images of " + std::to_string(views.size()) + " views");
      py::array_t<float> result(std::vector<py::ssize_t>(shape.begin(), shape.end()));
      render_host(views, single, std::span<float>(result.mutable_data(), count));
      return result;
    }
    if (!out.is_none() && py::isinstance<py::array>(out)) {
      py::array a = py::reinterpret_borrow<py::array>(out);
      if (!a.dtype().is(py::dtype::of<float>()))
        throw ArgumentError("out must be float32, got " + std::string(py::str(a.dtype())));
      if (!(a.flags() & py::array::c_style)) throw ArgumentError("out must be C-contiguous");
      if (!a.writeable()) throw ArgumentError("out is read-only");
      std::vector<std::int64_t> got(a.shape(), a.shape() + a.ndim());
      if (got != shape) {
        py::array want(py::dtype::of<float>(),
                       std::vector<py::ssize_t>(shape.begin(), shape.end()));
        throw ArgumentError("out has shape " + shape_text(a) + ", the views need " +
                            shape_text(want));
      }
      render_host(views, single, std::span<float>(static_cast<float*>(a.mutable_data()), count));
      return py::reinterpret_borrow<py::object>(out);
    }
    if (!out.is_none() && !py::hasattr(out, "__cuda_array_interface__"))
      throw ArgumentError(
          "out must be a NumPy array or a CUDA array with __cuda_array_interface__ "
          "(PyTorch, CuPy), got " +
          shown(out));
    require_device_output();
#if FVR_HAVE_CUDA
    if (!out.is_none()) {
      DeviceOut d = parse_cuda_array_interface(out, shape);
      if (!stream.is_none()) d.stream = stream_of(stream);
      if (count > 0) {
        const int owner = fvr::cuda::pointer_device(d.ptr);
        if (owner < 0) throw ArgumentError("out is not CUDA device memory");
        if (owner != device_)
          throw ArgumentError("out is memory of CUDA device " + std::to_string(owner) +
                              ", the renderer runs on device " + std::to_string(device_));
      }
      render_to_device(views, d.ptr, d.stream);
      return py::reinterpret_borrow<py::object>(out);
    }
    DeviceArray result;
    result.buffer = std::make_shared<fvr::cuda::DeviceBuffer>(count, device_);
    result.shape = shape;
    render_to_device(views, result.buffer->data(), std::nullopt);
    return py::cast(std::move(result));
#else
    return py::none();
#endif
  }

  // The C++ side of bench/python_overhead.py: the same renderer, view and output buffer, `n`
  // calls of Renderer::render timed in C++ with no Python in between. Returns seconds in all.
  double bench_cpp_loop(py::handle rotation, std::int64_t n) {
    bool single = false;
    std::vector<fvr::Mat3> views = parse_views(rotation, single, "rotation");
    if (!single) throw ArgumentError("_bench_cpp_loop takes one (3, 3) rotation");
    std::vector<float> out(static_cast<std::size_t>(detector_.width) * detector_.height);
    py::gil_scoped_release nogil;
    std::lock_guard<std::mutex> lock(mutex_);
    auto t0 = std::chrono::steady_clock::now();
    for (std::int64_t i = 0; i < n; ++i) renderer_->render(views[0], std::span<float>(out));
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

 private:
  void render_host(const std::vector<fvr::Mat3>& views, bool single, std::span<float> out) {
    if (views.empty()) return;
    py::gil_scoped_release nogil;
    std::lock_guard<std::mutex> lock(mutex_);
    if (single)
      renderer_->render(views[0], out);
    else
      renderer_->render_batch(std::span<const fvr::Mat3>(views), out);
  }

  void require_device_output() const {
#if !FVR_HAVE_CUDA
    throw ArgumentError("this build of fvr has no CUDA backend (rebuild with the CUDA toolkit)");
#else
    if (!renderer_->renders_to_device())
      throw ArgumentError(renderer_->description() +
                          " renders into host memory only; use backend='cuda' for device output");
#endif
  }

#if FVR_HAVE_CUDA
  // With a stream (stream=, or the one `out`'s CUDA array interface names): queued there,
  // after what its producer queued, without waiting (render_device_async); the caller's later
  // work on that stream sees the images. Without: the images are there when this returns.
  void render_to_device(const std::vector<fvr::Mat3>& views, float* d_out,
                        std::optional<std::uintptr_t> stream) {
    if (views.empty()) return;
    py::gil_scoped_release nogil;
    std::lock_guard<std::mutex> lock(mutex_);
    if (stream)
      renderer_->render_device_async(std::span<const fvr::Mat3>(views), d_out, *stream);
    else
      renderer_->render_device(std::span<const fvr::Mat3>(views), d_out);
  }

  // A CUDA stream from Python: an int (a cudaStream_t; 0 the legacy default stream, 1 and 2 as
  // the CUDA array interface means them), or an object with `cuda_stream` (PyTorch) or `ptr`
  // (CuPy).
  static std::uintptr_t stream_of(py::handle s) {
    py::handle v = s;
    py::object attr;
    if (!py::isinstance<py::int_>(s)) {
      if (py::hasattr(s, "cuda_stream"))
        attr = s.attr("cuda_stream");
      else if (py::hasattr(s, "ptr"))
        attr = s.attr("ptr");
      else
        throw ArgumentError(
            "stream must be an int (a cudaStream_t) or a PyTorch / CuPy stream, "
            "got " +
            shown(s));
      v = attr;
    }
    return static_cast<std::uintptr_t>(
        arg_int(v, "stream", 0, std::numeric_limits<std::int64_t>::max()));
  }
#endif

  std::unique_ptr<fvr::Renderer> renderer_;
  fvr::Detector detector_;
  int device_ = 0;    // RenderOptions::device
  std::mutex mutex_;  // a renderer's scratch buffers serve one call at a time
};

}  // namespace

template <>
struct Bound<PyRenderer> {
  static constexpr const char* name = "Renderer";
  static constexpr const char* make = "fvr.Renderer(volume)";
};

namespace {

// ---- the Renderer's options ------------------------------------------------------------------
// fvr.Renderer's keyword arguments, in signature order: each names a field of
// fvr::RenderOptions, takes its default from a default-constructed RenderOptions and converts
// a Python value into the field (types and the meaning of None here; every bound is
// fvr::validate()'s, called by make_renderer). The __init__ signature is made from this table.
struct RendererOption {
  const char* name;
  py::object (*default_value)(const fvr::RenderOptions& defaults);
  void (*set)(py::handle value, fvr::RenderOptions& opt);
};

constexpr RendererOption kRendererOptions[] = {
    {"pad", [](const fvr::RenderOptions& d) -> py::object { return py::float_(d.pad); },
     [](py::handle v, fvr::RenderOptions& o) { o.pad = arg_real(v, "pad"); }},
    {"filter",
     [](const fvr::RenderOptions& d) -> py::object { return py::str(fvr::filter_name(d.filter)); },
     [](py::handle v, fvr::RenderOptions& o) {
       if (v.is_none()) return;  // the default
       if (!PyUnicode_Check(v.ptr()))
         throw ArgumentError("filter must be a name such as 'trilinear', 'kb:6' or 'sinc:5', got " +
                             shown(v));
       o.filter = fvr::parse_filter(arg_str(v, "filter"));
     }},
    {"compensate",
     [](const fvr::RenderOptions& d) -> py::object { return py::bool_(d.compensate); },
     [](py::handle v, fvr::RenderOptions& o) { o.compensate = arg_bool(v, "compensate"); }},
    {"backend",
     [](const fvr::RenderOptions& d) -> py::object {
       return py::str(fvr::backend_name(d.backend));
     },
     [](py::handle v, fvr::RenderOptions& o) {
       o.backend = fvr::parse_backend(arg_str(v, "backend"));
     }},
    {"method",
     [](const fvr::RenderOptions& d) -> py::object { return py::str(fvr::method_name(d.method)); },
     [](py::handle v, fvr::RenderOptions& o) {
       o.method = fvr::parse_method(arg_str(v, "method"));
     }},
    {"size", [](const fvr::RenderOptions&) -> py::object { return py::none(); },  // 0 x 0: default
     [](py::handle v, fvr::RenderOptions& o) {
       if (v.is_none()) return;
       const std::string expect = "an integer or (width, height)";
       auto s = items_of(v, 2);
       if (!s || s->empty()) bad("size", expect, v);
       std::vector<int> px;
       for (const py::object& x : *s) {
         if (PyFloat_Check(x.ptr()) || !PyIndex_Check(x.ptr())) bad("size", expect, v);
         // 0 would mean the default: a given side is positive.
         px.push_back(
             static_cast<int>(arg_int(x, "size: pixels per side", 1, fvr::max_detector_side)));
       }
       o.detector.width = px[0];
       o.detector.height = px.size() > 1 ? px[1] : px[0];
     }},
    {"pixel", [](const fvr::RenderOptions&) -> py::object { return py::none(); },  // default
     [](py::handle v, fvr::RenderOptions& o) {
       if (v.is_none()) return;
       auto p = items_of(v, 2);
       if (!p || p->empty()) bad("pixel", "a number or (du, dv)", v);
       std::vector<double> d;
       for (const py::object& x : *p) {
         const double u = arg_real(x, "pixel", false);
         if (!(u > 0))
           throw ArgumentError("pixel sizes must be positive and finite");  // 0: default
         d.push_back(u);
       }
       o.detector.du = d[0];
       o.detector.dv = d.size() > 1 ? d[1] : d[0];
     }},
    {"centre", [](const fvr::RenderOptions&) -> py::object { return py::none(); },  // default
     [](py::handle v, fvr::RenderOptions& o) {
       if (!v.is_none()) o.centre = arg_vec3(v, "centre");
     }},
    {"full_period",
     [](const fvr::RenderOptions& d) -> py::object { return py::bool_(d.full_period); },
     [](py::handle v, fvr::RenderOptions& o) { o.full_period = arg_bool(v, "full_period"); }},
    {"ray_step", [](const fvr::RenderOptions& d) -> py::object { return py::float_(d.ray_step); },
     [](py::handle v, fvr::RenderOptions& o) { o.ray_step = arg_real(v, "ray_step"); }},
    {"threads", [](const fvr::RenderOptions& d) -> py::object { return py::int_(d.threads); },
     [](py::handle v, fvr::RenderOptions& o) {
       o.threads = static_cast<int>(arg_int(v, "threads", 0, fvr::max_threads));
     }},
    {"spectrum_order",
     [](const fvr::RenderOptions& d) -> py::object {
       return py::str(fvr::spectrum_order_name(d.spectrum_order));
     },
     [](py::handle v, fvr::RenderOptions& o) {
       o.spectrum_order = fvr::parse_spectrum_order(arg_str(v, "spectrum_order"));
     }},
    {"device", [](const fvr::RenderOptions& d) -> py::object { return py::int_(d.device); },
     [](py::handle v, fvr::RenderOptions& o) {
       o.device = static_cast<int>(arg_int(v, "device", 0, fvr::max_device));
     }},
};
constexpr std::size_t kRendererOptionCount = std::size(kRendererOptions);

// RenderOptions from the keyword arguments, in kRendererOptions' order.
fvr::RenderOptions render_options(const std::array<py::handle, kRendererOptionCount>& values) {
  fvr::RenderOptions opt;
  for (std::size_t i = 0; i < kRendererOptionCount; ++i) kRendererOptions[i].set(values[i], opt);
  fvr::validate(opt);  // before the volume is copied: make_renderer checks again, cheaply
  return opt;
}

std::unique_ptr<PyRenderer> new_renderer(
    py::handle volume, py::handle spacing,
    const std::array<py::handle, kRendererOptionCount>& values) {
  const fvr::RenderOptions opt = render_options(values);

  std::unique_ptr<fvr::Renderer> r;
  if (holder_of<PyVolume>(volume).inst) {
    PyVolume& pv = instance_of<PyVolume>(volume, "volume");
    if (spacing.is_none()) {
      py::gil_scoped_release nogil;
      r = fvr::make_renderer(pv.volume, opt);
    } else {
      const fvr::Vec3 sp = arg_spacing(spacing);
      checked_bytes(pv.volume.data.size(), sizeof(float), "a copy of the volume");
      py::gil_scoped_release nogil;
      fvr::Volume v = pv.volume;  // another spacing: a copy of the header and the voxels
      v.spacing = sp;
      r = fvr::make_renderer(v, opt);
    }
  } else {
    const fvr::Vec3 sp = spacing.is_none() ? fvr::Vec3{1, 1, 1} : arg_spacing(spacing);
    // fvr::Volume owns its voxels, so the library reads them from this one C++ copy, made
    // without the GIL and dropped as soon as the renderer is prepared.
    fvr::Volume v = volume_of_array(volume, sp, "volume");
    py::gil_scoped_release nogil;
    r = fvr::make_renderer(v, opt);
  }
  return std::make_unique<PyRenderer>(std::move(r), opt.device);
}

// fvr.Renderer(volume, spacing=None, *, ...): the keyword arguments and their defaults are
// kRendererOptions'.
template <std::size_t... I>
void def_renderer_init(py::class_<PyRenderer>& cls, std::index_sequence<I...>) {
  const fvr::RenderOptions defaults;
  def_init<PyRenderer>(
      cls,
      "Prepares a volume (a fvr.Volume, or an array (nz, ny, nx): float32 C-contiguous read\n"
      "in place, other real dtypes converted by astype(float32)) for rendering: pad,\n"
      "pre-compensate, 3D FFT, once. spacing, centre: (x, y, z); size: W or (W, H);\n"
      "pixel: du or (du, dv). See fvr/_fvr.pyi.",
      [](py::handle self, py::handle volume, py::handle spacing,
         std::conditional_t<true, py::handle, std::integral_constant<std::size_t, I>>... values) {
        require_uninitialised<PyRenderer>(self, "fvr.Renderer");
        auto r = new_renderer(volume, spacing, {values...});
        install<PyRenderer>(self, std::move(r), "fvr.Renderer");
      },
      "volume"_a, "spacing"_a = py::none(), py::kw_only(),
      py::arg_v(kRendererOptions[I].name, kRendererOptions[I].default_value(defaults))...);
}

}  // namespace

void bind_renderer(py::module_& m) {
  py::class_<PyRenderer> renderer(
      m, "Renderer", "A prepared volume (the plan); render() gives any number of views.");
  def_renderer_init(renderer, std::make_index_sequence<kRendererOptionCount>());
  def_method<PyRenderer>(
      renderer, "render",
      "One rotation (3, 3) -> image (H, W) float32; a batch (B, 3, 3) -> (B, H, W).\n"
      "out: a float32 C-contiguous NumPy array of that shape, or (cuda backend) a CUDA\n"
      "array with __cuda_array_interface__ (PyTorch, CuPy), written in place and returned.\n"
      "device='cuda' (cuda backend): return a DeviceArray (DLPack, CUDA array interface).\n"
      "stream (with a CUDA out): queue the views on this CUDA stream (an int, or a PyTorch or\n"
      "CuPy stream) after the work already there, and return without waiting; without it,\n"
      "the stream of out's __cuda_array_interface__ is used where it names one, else the\n"
      "images are complete when render() returns.\n"
      "Every view is validated first: on error nothing is written.",
      [](py::handle self, py::handle rotations, py::handle out, py::handle device,
         py::handle stream) {
        return self_of<PyRenderer>(self, "fvr.Renderer.render")
            .render(rotations, out, device, stream);
      },
      "rotations"_a, py::kw_only(), "out"_a = py::none(), "device"_a = py::none(),
      "stream"_a = py::none());
  def_method<PyRenderer>(
      renderer, "_bench_cpp_loop",
      "Seconds for n calls of the C++ render of one view, timed in C++ (for benchmarks).",
      [](py::handle self, py::handle rotation, py::handle n) {
        PyRenderer& r = self_of<PyRenderer>(self, "fvr.Renderer._bench_cpp_loop");
        return r.bench_cpp_loop(rotation, arg_int(n, "n", 0, 100000000));
      },
      "rotation"_a, "n"_a);
  def_getter<PyRenderer>(renderer, "detector", "The resolved detector every image has.",
                         [](PyRenderer& r, py::handle) { return r.detector(); });
  def_getter<PyRenderer>(renderer, "shape", "(H, W) of one image.", [](PyRenderer& r, py::handle) {
    return py::make_tuple(r.detector().height, r.detector().width);
  });
  def_getter<PyRenderer>(renderer, "description", "e.g. 'fourier/cpu kb:5 pad 2 (...)'.",
                         [](PyRenderer& r, py::handle) { return r.description(); });
  def_getter<PyRenderer>(renderer, "renders_to_device",
                         "Whether render(..., device='cuda') and CUDA out= work.",
                         [](PyRenderer& r, py::handle) { return r.renders_to_device(); });
  def_getter<PyRenderer>(renderer, "times", "Stage times in ms.",
                         [](PyRenderer& r, py::handle) { return r.times(); });
  def_getter<PyRenderer>(renderer, "memory", "The memory plan in bytes.",
                         [](PyRenderer& r, py::handle) { return r.memory(); });
  def_method<PyRenderer>(renderer, "__repr__", "", [](py::handle self) {
    if (!initialised(holder_of<PyRenderer>(self)))
      return std::string("<fvr.Renderer (not initialised)>");
    return "Renderer(" + self_of<PyRenderer>(self, "fvr.Renderer.__repr__").description() + ")";
  });
  def_unpicklable<PyRenderer>(renderer);
}

}  // namespace fvr::python
