// fvr._fvr: the Python binding of the fvr library (pybind11). It talks to the public API
// (include/fvr/) only, plus, when the CUDA backend is compiled in, the CUDA-free helpers of
// src/cuda/cuda_renderers.hpp (device buffers, device-pointer test, stream synchronisation).
//
// Conventions kept at this boundary (the Python docs in fvr/_fvr.pyi say the same):
//  - arrays are NumPy order: a volume is (nz, ny, nx), an image (H, W), a batch (B, H, W);
//  - every vector (spacing, origin, centre, a rotation's columns) is in (x, y, z) order, as in
//    geometry.hpp;
//  - every failure fvr detects is an fvr::Error, raised in Python as fvr.Error (a ValueError)
//    with the library's one-line message; the GIL is released while C++ works.
#include <dlpack/dlpack.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "fvr/fvr.hpp"
#include "fvr_config.hpp"
#if FVR_HAVE_CUDA
#include "cuda/cuda_renderers.hpp"
#endif
#ifndef FVR_PYTHON_IO
#define FVR_PYTHON_IO 1  // file formats (ITK, pugixml, libpng); off for builds without them
#endif

namespace py = pybind11;
using namespace pybind11::literals;

namespace {

using fvr::Error;

std::string shape_text(const py::array& a) {
  std::ostringstream os;
  os << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) os << (i ? ", " : "") << a.shape(i);
  os << (a.ndim() == 1 ? ",)" : ")");
  return os.str();
}

// ---- small values ----------------------------------------------------------------------------

fvr::Vec3 to_vec3(py::handle h, const std::string& what) {
  std::vector<double> v;
  try {
    v = py::cast<std::vector<double>>(h);
  } catch (const py::cast_error&) {
    throw Error(what + " must be three numbers (x, y, z)");
  }
  if (v.size() != 3) throw Error(what + " must be three numbers (x, y, z), got " +
                                 std::to_string(v.size()));
  for (double x : v)
    if (!std::isfinite(x)) throw Error(what + " must be finite");
  return {v[0], v[1], v[2]};
}

py::tuple vec3_tuple(const fvr::Vec3& v) { return py::make_tuple(v[0], v[1], v[2]); }

py::array_t<double> mat3_array(const fvr::Mat3& m) {
  py::array_t<double> a({3, 3});
  std::memcpy(a.mutable_data(), m.data(), sizeof(double) * 9);
  return a;
}

py::array_t<double> mats_array(const std::vector<fvr::Mat3>& ms) {
  py::array_t<double> a({static_cast<py::ssize_t>(ms.size()), py::ssize_t{3}, py::ssize_t{3}});
  for (std::size_t i = 0; i < ms.size(); ++i)
    std::memcpy(a.mutable_data() + 9 * i, ms[i].data(), sizeof(double) * 9);
  return a;
}

// Objects that live in GPU memory (a CUDA torch tensor, a CuPy array) but are not NumPy arrays.
bool is_foreign_device_array(py::handle h) {
  if (py::isinstance<py::array>(h)) return false;
  if (py::hasattr(h, "__cuda_array_interface__")) return true;
  if (py::hasattr(h, "__dlpack_device__")) {
    try {
      auto dev = h.attr("__dlpack_device__")().cast<py::tuple>();
      return dev[0].cast<int>() != kDLCPU;
    } catch (const py::error_already_set&) {
      return false;
    }
  }
  return false;
}

// Device arrays are copied to the host by their own library (fvr._to_host in __init__.py).
py::object host_array_of(py::handle h) {
  if (is_foreign_device_array(h)) return py::module_::import("fvr").attr("_to_host")(h);
  return py::reinterpret_borrow<py::object>(h);
}

// Rotations: one (3, 3) matrix or a batch (B, 3, 3), any real dtype, converted to float64.
// Every view is validated here, before any work, so a bad one leaves no partial output.
std::vector<fvr::Mat3> parse_views(py::handle obj, bool& single) {
  py::object host = host_array_of(obj);
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(host);
  if (!a) {
    PyErr_Clear();
    throw Error("rotations must be a (3, 3) or (B, 3, 3) array of numbers");
  }
  const bool ok2 = a.ndim() == 2 && a.shape(0) == 3 && a.shape(1) == 3;
  const bool ok3 = a.ndim() == 3 && a.shape(1) == 3 && a.shape(2) == 3;
  if (!ok2 && !ok3)
    throw Error("rotations must have shape (3, 3) or (B, 3, 3), got " + shape_text(a));
  single = ok2;
  const std::size_t n = ok2 ? 1 : static_cast<std::size_t>(a.shape(0));
  std::vector<fvr::Mat3> views(n);
  const double* p = a.data();
  for (std::size_t i = 0; i < n; ++i) {
    std::memcpy(views[i].data(), p + 9 * i, sizeof(double) * 9);
    try {
      fvr::validate_rotation(views[i]);
    } catch (const Error& e) {
      if (single) throw;
      throw Error("view " + std::to_string(i) + ": " + e.what());
    }
  }
  return views;
}

// ---- volumes ---------------------------------------------------------------------------------

// A volume with what its file header said. The voxels are owned here; Volume.array is a view.
struct PyVolume {
  fvr::Volume volume;
  fvr::VolumeFileInfo info;
};

// The voxels of a NumPy array as float32, C order. The rule: the array must be 3D (nz, ny, nx)
// and C-contiguous; float32 in native byte order is read in place (no copy on the Python side);
// every other real dtype (bool, integers, float16, float64, non-native byte order) is converted
// by NumPy's astype(float32) (a copy, values rounded to the nearest float32). Complex and
// non-numeric dtypes are refused.
struct HostVoxels {
  py::array keep;  // holds the array (or its float32 copy) alive while C++ reads it
  const float* data = nullptr;
  fvr::Dims3 dims{0, 0, 0};
};

HostVoxels host_voxels(py::handle obj, const std::string& what) {
  py::object host = host_array_of(obj);
  // Anything NumPy reads as an array (a CPU tensor: without a copy; nested lists: a new one).
  if (!py::isinstance<py::array>(host)) {
    try {
      host = py::module_::import("numpy").attr("asarray")(host);
    } catch (py::error_already_set& e) {
      throw Error(what + " is not an array (nz, ny, nx): " + std::string(py::str(e.value())));
    }
  }
  py::array a = py::reinterpret_borrow<py::array>(host);
  if (a.ndim() != 3)
    throw Error(what + " must be a 3D array (nz, ny, nx), got shape " + shape_text(a));
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u' && kind != 'b')
    throw Error(what + " has dtype " + std::string(py::str(a.dtype())) +
                ": expected a real numeric dtype (float32 is used as it is, others are "
                "converted to float32)");
  if (!(a.flags() & py::array::c_style))
    throw Error(what + " must be C-contiguous (use numpy.ascontiguousarray)");
  HostVoxels v;
  const bool native_f4 = a.dtype().is(py::dtype::of<float>());
  v.keep = native_f4 ? a : py::array(a.attr("astype")("float32"));
  v.data = static_cast<const float*>(v.keep.data());
  v.dims = {a.shape(2), a.shape(1), a.shape(0)};
  return v;
}

std::shared_ptr<PyVolume> volume_from_array(py::handle array, py::handle spacing,
                                            py::handle origin, py::handle direction) {
  auto pv = std::make_shared<PyVolume>();
  HostVoxels hv = host_voxels(array, "volume");
  fvr::Volume& v = pv->volume;
  v.dims = hv.dims;
  if (!spacing.is_none()) v.spacing = to_vec3(spacing, "spacing");
  if (!origin.is_none()) v.origin = to_vec3(origin, "origin");
  if (!direction.is_none()) {
    auto d = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(direction);
    if (!d || d.ndim() != 2 || d.shape(0) != 3 || d.shape(1) != 3) {
      PyErr_Clear();
      throw Error("direction must be a 3x3 matrix");
    }
    std::memcpy(v.direction.data(), d.data(), sizeof(double) * 9);
  }
  {
    py::gil_scoped_release nogil;
    v.data.assign(hv.data, hv.data + v.voxel_count());
    fvr::validate_volume(v);
  }
  pv->info.format = "array";
  pv->info.component_type = "float32";
  return pv;
}

// A zero-copy NumPy view of the volume's voxels; the Volume object stays alive as its base.
py::array volume_array(const std::shared_ptr<PyVolume>& pv) {
  fvr::Volume& v = pv->volume;
  const py::ssize_t nx = v.dims[0], ny = v.dims[1], nz = v.dims[2];
  const py::ssize_t f = sizeof(float);
  return py::array_t<float>({nz, ny, nx}, {ny * nx * f, nx * f, f}, v.data.data(), py::cast(pv));
}

// ---- rendering -------------------------------------------------------------------------------

#if FVR_HAVE_CUDA
// Rendered images in device memory, handed to PyTorch, CuPy, ... through DLPack or the CUDA
// array interface, without a copy. The buffer lives as long as this object or any consumer's
// tensor does (the DLPack deleter holds a reference).
struct DeviceArray {
  std::shared_ptr<fvr::detail::DeviceFloats> buffer;
  std::vector<std::int64_t> shape;
};

// What a DLPack capsule owns: the tensor description and a reference to the buffer. No Python
// object is held, so consumers may call the deleter from any thread, with or without the GIL.
struct DlpackHolder {
  DLManagedTensor managed{};
  std::vector<std::int64_t> shape;
  std::shared_ptr<fvr::detail::DeviceFloats> buffer;
};

void dlpack_deleter(DLManagedTensor* self) {
  delete static_cast<DlpackHolder*>(self->manager_ctx);
}

void capsule_destructor(PyObject* capsule) {
  // A consumer renames the capsule to "used_dltensor" and owns the tensor from then on.
  if (PyCapsule_IsValid(capsule, "dltensor")) {
    auto* m = static_cast<DLManagedTensor*>(PyCapsule_GetPointer(capsule, "dltensor"));
    if (m && m->deleter) m->deleter(m);
  } else {
    PyErr_Clear();
  }
}

py::capsule to_dlpack(const DeviceArray& a) {
  auto* h = new DlpackHolder;
  h->shape = a.shape;
  h->buffer = a.buffer;
  DLTensor& t = h->managed.dl_tensor;
  t.data = a.buffer->data();
  t.device = {kDLCUDA, 0};
  t.ndim = static_cast<int>(h->shape.size());
  t.dtype = {kDLFloat, 32, 1};
  t.shape = h->shape.data();
  t.strides = nullptr;  // C-contiguous
  t.byte_offset = 0;
  h->managed.manager_ctx = h;
  h->managed.deleter = dlpack_deleter;
  PyObject* c = PyCapsule_New(&h->managed, "dltensor", capsule_destructor);
  if (!c) {
    delete h;
    throw py::error_already_set();
  }
  return py::reinterpret_steal<py::capsule>(c);
}
#endif

#if FVR_HAVE_CUDA
// A writable device buffer described by the CUDA array interface (version 2 or 3).
struct DeviceOut {
  float* ptr = nullptr;
  std::optional<std::uintptr_t> stream;
};

DeviceOut parse_cuda_array_interface(py::handle out, const std::vector<std::int64_t>& shape) {
  py::dict cai = out.attr("__cuda_array_interface__");
  auto shape_str = [&] {
    std::ostringstream os;
    os << "(";
    for (std::size_t i = 0; i < shape.size(); ++i) os << (i ? ", " : "") << shape[i];
    return os.str() + ")";
  };
  auto got = py::cast<std::vector<std::int64_t>>(cai["shape"]);
  if (got != shape) {
    std::ostringstream os;
    os << "out has shape (";
    for (std::size_t i = 0; i < got.size(); ++i) os << (i ? ", " : "") << got[i];
    os << "), the views need " << shape_str();
    throw Error(os.str());
  }
  const std::string type = py::cast<std::string>(cai["typestr"]);
  if (type != "<f4") throw Error("out must be float32 (typestr '<f4'), got '" + type + "'");
  if (cai.contains("strides") && !cai["strides"].is_none()) {
    auto strides = py::cast<std::vector<std::int64_t>>(cai["strides"]);
    std::int64_t expect = 4;
    for (std::size_t i = shape.size(); i-- > 0;) {
      if (shape[i] != 1 && strides[i] != expect) throw Error("out must be C-contiguous");
      expect *= shape[i];
    }
  }
  if (cai.contains("mask") && !cai["mask"].is_none()) throw Error("out must have no mask");
  auto data = cai["data"].cast<py::tuple>();
  if (data[1].cast<bool>()) throw Error("out is read-only");
  DeviceOut d;
  d.ptr = reinterpret_cast<float*>(data[0].cast<std::uintptr_t>());
  if (cai.contains("stream") && !cai["stream"].is_none()) {
    const auto s = cai["stream"].cast<std::uintptr_t>();
    if (s == 0) throw Error("out: the CUDA array interface forbids stream 0");
    d.stream = s;
  }
  return d;
}
#endif

class PyRenderer {
 public:
  PyRenderer(py::handle volume, py::handle spacing, double pad, py::handle filter, bool compensate,
             const std::string& backend, const std::string& method, py::handle size,
             py::handle pixel, py::handle centre, bool full_period, double ray_step, int threads,
             const std::string& spectrum_order) {
    fvr::RenderOptions opt;
    opt.backend = fvr::parse_backend(backend);
    opt.method = fvr::parse_method(method);
    opt.pad = pad;
    if (!filter.is_none()) {
      if (!py::isinstance<py::str>(filter))
        throw Error("filter must be a name such as 'trilinear', 'kb:6' or 'sinc:5'");
      opt.filter = fvr::parse_filter(py::cast<std::string>(filter));
    }
    opt.compensate = compensate;
    opt.full_period = full_period;
    opt.ray_step = ray_step;
    opt.threads = threads;
    opt.spectrum_order = fvr::parse_spectrum_order(spectrum_order);
    if (!size.is_none()) {
      std::vector<int> s;
      if (py::isinstance<py::int_>(size)) s = {size.cast<int>()};
      else {
        try {
          s = py::cast<std::vector<int>>(size);
        } catch (const py::cast_error&) {
          throw Error("size must be an integer or (width, height)");
        }
      }
      if (s.empty() || s.size() > 2) throw Error("size must be an integer or (width, height)");
      for (int x : s)
        if (x < 1 || x > 16384)
          throw Error("size: pixels per side must be 1 to 16384, got " + std::to_string(x));
      opt.detector.width = s[0];
      opt.detector.height = s.size() > 1 ? s[1] : s[0];
    }
    if (!pixel.is_none()) {
      std::vector<double> p;
      if (py::isinstance<py::float_>(pixel) || py::isinstance<py::int_>(pixel))
        p = {pixel.cast<double>()};
      else {
        try {
          p = py::cast<std::vector<double>>(pixel);
        } catch (const py::cast_error&) {
          throw Error("pixel must be a number or (du, dv)");
        }
      }
      if (p.empty() || p.size() > 2) throw Error("pixel must be a number or (du, dv)");
      for (double x : p)
        if (!(x > 0) || !std::isfinite(x)) throw Error("pixel sizes must be positive and finite");
      opt.detector.du = p[0];
      opt.detector.dv = p.size() > 1 ? p[1] : p[0];
    }
    if (!centre.is_none()) opt.centre = to_vec3(centre, "centre");

    if (py::isinstance<PyVolume>(volume)) {
      auto pv = volume.cast<std::shared_ptr<PyVolume>>();
      if (spacing.is_none()) {
        py::gil_scoped_release nogil;
        renderer_ = fvr::make_renderer(pv->volume, opt);
      } else {
        const fvr::Vec3 sp = to_vec3(spacing, "spacing");
        py::gil_scoped_release nogil;
        fvr::Volume v = pv->volume;  // another spacing: a copy of the header and the voxels
        v.spacing = sp;
        renderer_ = fvr::make_renderer(v, opt);
      }
    } else {
      HostVoxels hv = host_voxels(volume, "volume");
      fvr::Volume v;
      v.dims = hv.dims;
      if (!spacing.is_none()) v.spacing = to_vec3(spacing, "spacing");
      py::gil_scoped_release nogil;
      // fvr::Volume owns its voxels, so the library reads them from this one C++ copy, made
      // without the GIL and dropped as soon as the renderer is prepared.
      v.data.assign(hv.data, hv.data + v.voxel_count());
      renderer_ = fvr::make_renderer(v, opt);
    }
    detector_ = renderer_->detector();
  }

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

  py::object render(py::handle rotations, py::handle out, py::handle device) {
    bool single = false;
    std::vector<fvr::Mat3> views = parse_views(rotations, single);
    const py::ssize_t h = detector_.height, w = detector_.width;
    std::vector<std::int64_t> shape = {h, w};
    if (!single) shape.insert(shape.begin(), static_cast<std::int64_t>(views.size()));
    const std::size_t count = views.size() * static_cast<std::size_t>(h * w);

    if (!out.is_none() && !device.is_none())
      throw Error("give either out= or device=, not both");
    std::string dev = device.is_none() ? "cpu" : std::string(py::str(device));
    if (dev == "gpu") dev = "cuda";
    if (dev != "cpu" && dev != "cuda")
      throw Error("device must be 'cpu' or 'cuda', got '" + dev + "'");

    if (out.is_none() && dev == "cpu") {
      py::array_t<float> result(std::vector<py::ssize_t>(shape.begin(), shape.end()));
      render_host(views, single, std::span<float>(result.mutable_data(), count));
      return result;
    }
    if (!out.is_none() && py::isinstance<py::array>(out)) {
      py::array a = py::reinterpret_borrow<py::array>(out);
      if (!a.dtype().is(py::dtype::of<float>()))
        throw Error("out must be float32, got " + std::string(py::str(a.dtype())));
      if (!(a.flags() & py::array::c_style)) throw Error("out must be C-contiguous");
      if (!a.writeable()) throw Error("out is read-only");
      std::vector<std::int64_t> got(a.shape(), a.shape() + a.ndim());
      if (got != shape) {
        py::array want(py::dtype::of<float>(), std::vector<py::ssize_t>(shape.begin(), shape.end()));
        throw Error("out has shape " + shape_text(a) + ", the views need " + shape_text(want));
      }
      render_host(views, single, std::span<float>(static_cast<float*>(a.mutable_data()), count));
      return py::reinterpret_borrow<py::object>(out);
    }
    if (!out.is_none() && !py::hasattr(out, "__cuda_array_interface__"))
      throw Error("out must be a NumPy array or a CUDA array with __cuda_array_interface__ "
                  "(PyTorch, CuPy)");
    require_device_output();
#if FVR_HAVE_CUDA
    if (!out.is_none()) {
      DeviceOut d = parse_cuda_array_interface(out, shape);
      if (count > 0 && !fvr::detail::is_device_pointer(d.ptr))
        throw Error("out is not device memory of the current CUDA device");
      render_to_device(views, d.ptr, d.stream);
      return py::reinterpret_borrow<py::object>(out);
    }
    DeviceArray result;
    result.buffer = std::make_shared<fvr::detail::DeviceFloats>(count);
    result.shape = shape;
    render_to_device(views, result.buffer->data(), std::nullopt);
    return py::cast(std::move(result));
#else
    return py::none();
#endif
  }

  // The C++ side of bench/python_overhead.py: the same renderer, view and output buffer, `n`
  // calls of Renderer::render timed in C++ with no Python in between. Returns seconds in all.
  double bench_cpp_loop(py::handle rotation, int n) {
    bool single = false;
    std::vector<fvr::Mat3> views = parse_views(rotation, single);
    if (!single) throw Error("_bench_cpp_loop takes one (3, 3) rotation");
    std::vector<float> out(static_cast<std::size_t>(detector_.width) * detector_.height);
    py::gil_scoped_release nogil;
    std::lock_guard<std::mutex> lock(mutex_);
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < n; ++i) renderer_->render(views[0], std::span<float>(out));
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

 private:
  void render_host(const std::vector<fvr::Mat3>& views, bool single, std::span<float> out) {
    if (views.empty()) return;
    py::gil_scoped_release nogil;
    std::lock_guard<std::mutex> lock(mutex_);
    if (single) renderer_->render(views[0], out);
    else renderer_->render_batch(std::span<const fvr::Mat3>(views), out);
  }

  void require_device_output() const {
#if !FVR_HAVE_CUDA
    throw Error("this build of fvr has no CUDA backend (rebuild with the CUDA toolkit)");
#else
    if (!renderer_->renders_to_device())
      throw Error(renderer_->description() +
                  " renders into host memory only; use backend='cuda' for device output");
#endif
  }

#if FVR_HAVE_CUDA
  void render_to_device(const std::vector<fvr::Mat3>& views, float* d_out,
                        std::optional<std::uintptr_t> stream) {
    py::gil_scoped_release nogil;
    // The producer of `out` may still be writing it (or allocating it) on its stream.
    if (stream) fvr::detail::synchronize_stream(*stream);
    if (views.empty()) return;
    std::lock_guard<std::mutex> lock(mutex_);
    renderer_->render_device(std::span<const fvr::Mat3>(views), d_out);
  }
#endif

  std::unique_ptr<fvr::Renderer> renderer_;
  fvr::Detector detector_;
  std::mutex mutex_;  // a renderer's scratch buffers serve one call at a time
};

// ---- images ----------------------------------------------------------------------------------

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

FloatArray float_array(py::handle obj, int ndim, const std::string& what) {
  auto a = FloatArray::ensure(host_array_of(obj));
  if (!a) {
    PyErr_Clear();
    throw Error(what + " must be an array of numbers");
  }
  if (a.ndim() != ndim)
    throw Error(what + " must be " + std::to_string(ndim) + "D, got shape " + shape_text(a));
  return a;
}

void pixel_size(py::handle pixel, double& du, double& dv) {
  if (py::isinstance<fvr::Detector>(pixel)) {
    auto d = pixel.cast<fvr::Detector>();
    du = d.du;
    dv = d.dv;
  } else if (py::isinstance<py::float_>(pixel) || py::isinstance<py::int_>(pixel)) {
    du = dv = pixel.cast<double>();
  } else {
    auto p = py::cast<std::vector<double>>(pixel);
    if (p.size() != 2) throw Error("pixel must be a number, (du, dv) or a fvr.Detector");
    du = p[0];
    dv = p[1];
  }
  if (!(du > 0) || !(dv > 0) || !std::isfinite(du) || !std::isfinite(dv))
    throw Error("pixel sizes must be positive and finite");
}

fvr::Detector detector_arg(py::handle d) {
  if (!py::isinstance<fvr::Detector>(d))
    throw Error("detector must be a fvr.Detector (e.g. Renderer.detector)");
  fvr::Detector det = d.cast<fvr::Detector>();
  if (det.width <= 0 || det.height <= 0 || !(det.du > 0) || !(det.dv > 0))
    throw Error("detector must have every field set (width, height, du, dv positive)");
  return det;
}

#if FVR_PYTHON_IO
std::shared_ptr<PyVolume> read_any(const std::string& path) {
  auto pv = std::make_shared<PyVolume>();
  py::gil_scoped_release nogil;
  // "phantom:NAME[:N]" as the command line reads it: N^3 voxels of unit spacing, default 128.
  const std::string prefix = "phantom:";
  if (path.rfind(prefix, 0) == 0) {
    std::string name = path.substr(prefix.size());
    std::int64_t n = 128;
    if (auto c = name.find(':'); c != std::string::npos) {
      const std::string num = name.substr(c + 1);
      name.resize(c);
      std::size_t used = 0;
      try {
        n = std::stoll(num, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != num.size())
        throw Error("phantom size in '" + path + "': '" + num + "' is not an integer");
      if (n < 2 || n > 4096)
        throw Error("phantom size in '" + path + "' must be between 2 and 4096 voxels");
    }
    if (name.empty())
      throw Error("'" + path + "': name the phantom, e.g. phantom:gaussians or phantom:shepp-logan:256");
    const fvr::Dims3 dims{n, n, n};
    fvr::Phantom ph = fvr::make_phantom(name, dims, {1, 1, 1});
    pv->volume = fvr::sample_phantom(ph, dims, {1, 1, 1});
    pv->info.format = "analytic phantom";
    pv->info.component_type = "float32";
    return pv;
  }
  pv->volume = fvr::read_volume(path, &pv->info);
  return pv;
}
#else
[[noreturn]] void no_io() {
  throw Error("this build of the fvr module has no file formats (built without fvr_io)");
}
#endif

}  // namespace

PYBIND11_MODULE(_fvr, m) {
  m.doc() = "fvr: Fourier volume rendering of parallel X-ray projections (C++ core).";
  py::register_exception<fvr::Error>(m, "Error", PyExc_ValueError);
  m.attr("__version__") = FVR_VERSION;
  m.attr("has_cuda") = static_cast<bool>(FVR_HAVE_CUDA);
  m.attr("has_io") = static_cast<bool>(FVR_PYTHON_IO);

  m.def("build_info", &fvr::build_info);
  m.def("backend_available", [](const std::string& b) {
    return fvr::backend_available(fvr::parse_backend(b));
  }, "backend"_a);

  // ---- geometry ----
  py::class_<fvr::Detector>(m, "Detector",
                            "width x height pixels of du x dv physical size (0: default).")
      .def(py::init([](int width, int height, double du, double dv) {
             return fvr::Detector{width, height, du, dv};
           }),
           "width"_a = 0, "height"_a = 0, "du"_a = 0.0, "dv"_a = 0.0)
      .def_readwrite("width", &fvr::Detector::width)
      .def_readwrite("height", &fvr::Detector::height)
      .def_readwrite("du", &fvr::Detector::du)
      .def_readwrite("dv", &fvr::Detector::dv)
      .def_property_readonly("shape", [](const fvr::Detector& d) {
        return py::make_tuple(d.height, d.width);
      })
      .def("__eq__", [](const fvr::Detector& a, const fvr::Detector& b) {
        return a.width == b.width && a.height == b.height && a.du == b.du && a.dv == b.dv;
      })
      .def("__repr__", [](const fvr::Detector& d) {
        std::ostringstream os;
        os << "Detector(width=" << d.width << ", height=" << d.height << ", du=" << d.du
           << ", dv=" << d.dv << ")";
        return os.str();
      });

  m.def("rotation_x", [](double d) { return mat3_array(fvr::rotation_x(d)); }, "deg"_a);
  m.def("rotation_y", [](double d) { return mat3_array(fvr::rotation_y(d)); }, "deg"_a);
  m.def("rotation_z", [](double d) { return mat3_array(fvr::rotation_z(d)); }, "deg"_a);
  m.def("rotation_from_azimuth_elevation", [](double az, double el, double roll) {
    return mat3_array(fvr::rotation_from_azimuth_elevation(az, el, roll));
  }, "azimuth"_a, "elevation"_a = 0.0, "roll"_a = 0.0);
  m.def("rotation_from_euler_zyz", [](double a, double b, double g) {
    return mat3_array(fvr::rotation_from_euler_zyz(a, b, g));
  }, "alpha"_a, "beta"_a, "gamma"_a);
  m.def("rotation_for_axis", [](const std::string& a) {
    return mat3_array(fvr::rotation_for_axis(a));
  }, "axis"_a);
  m.def("grid_rotation_from_world", [](py::handle direction, py::handle r_world) {
    bool s1 = false, s2 = false;
    auto d = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(direction);
    if (!d || d.ndim() != 2 || d.shape(0) != 3 || d.shape(1) != 3) {
      PyErr_Clear();
      throw Error("direction must be a 3x3 matrix");
    }
    fvr::Mat3 dm;
    std::memcpy(dm.data(), d.data(), sizeof(double) * 9);
    (void)s1;
    std::vector<fvr::Mat3> rs = parse_views(r_world, s2);
    std::vector<fvr::Mat3> out;
    for (const auto& r : rs) out.push_back(fvr::grid_rotation_from_world(dm, r));
    return s2 ? py::object(mat3_array(out[0])) : py::object(mats_array(out));
  }, "direction"_a, "r_world"_a);
  m.def("turntable", [](int n, double el) { return mats_array(fvr::turntable(n, el)); },
        "n_views"_a, "elevation"_a = 0.0);
  m.def("read_rotations", [](const std::string& path) {
    return mats_array(fvr::read_rotations(path));
  }, "path"_a);
  m.def("validate_rotation", [](py::handle r, double tol) {
    auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(r);
    if (!a || a.ndim() != 2 || a.shape(0) != 3 || a.shape(1) != 3) {
      PyErr_Clear();
      throw Error("a rotation must be a 3x3 matrix");
    }
    fvr::Mat3 mm;
    std::memcpy(mm.data(), a.data(), sizeof(double) * 9);
    fvr::validate_rotation(mm, tol);
  }, "r"_a, "tol"_a = 1e-6);
  m.def("parse_filter", [](const std::string& s) {
    return fvr::filter_name(fvr::parse_filter(s));
  }, "text"_a);

  // ---- volumes ----
  py::class_<PyVolume, std::shared_ptr<PyVolume>>(
      m, "Volume",
      "A float32 volume with its geometry; .array is a view (nz, ny, nx) without copy, every\n"
      "vector (spacing, origin) is (x, y, z).")
      .def(py::init(&volume_from_array), "array"_a, "spacing"_a = py::none(),
           "origin"_a = py::none(), "direction"_a = py::none())
      .def_property_readonly("array", &volume_array)
      .def("__array__", [](const std::shared_ptr<PyVolume>& pv, py::handle dtype, py::handle) {
        py::array a = volume_array(pv);
        return dtype.is_none() ? a : py::array(a.attr("astype")(dtype));
      }, "dtype"_a = py::none(), "copy"_a = py::none())
      .def_property_readonly("shape", [](const PyVolume& p) {
        return py::make_tuple(p.volume.dims[2], p.volume.dims[1], p.volume.dims[0]);
      })
      .def_property_readonly("spacing", [](const PyVolume& p) { return vec3_tuple(p.volume.spacing); })
      .def_property_readonly("origin", [](const PyVolume& p) { return vec3_tuple(p.volume.origin); })
      .def_property_readonly("direction", [](const PyVolume& p) { return mat3_array(p.volume.direction); })
      .def_property_readonly("format", [](const PyVolume& p) { return p.info.format; })
      .def_property_readonly("component_type", [](const PyVolume& p) { return p.info.component_type; })
      .def("__repr__", [](const PyVolume& p) {
        std::ostringstream os;
        const auto& v = p.volume;
        os << "Volume(shape=(" << v.dims[2] << ", " << v.dims[1] << ", " << v.dims[0]
           << "), spacing=(" << v.spacing[0] << ", " << v.spacing[1] << ", " << v.spacing[2]
           << "), format='" << p.info.format << "', component_type='" << p.info.component_type
           << "')";
        return os.str();
      });

#if FVR_PYTHON_IO
  m.def("read_volume", &read_any,
        "Reads a volume as the command line does (NRRD, MetaImage, NIfTI, DICOM folder, TIFF,\n"
        "VTK, VTI, or 'phantom:NAME[:N]') into a fvr.Volume: .array (nz, ny, nx) float32.",
        "path"_a);
  m.def("read_raw", [](const std::string& path, py::handle shape, const std::string& dtype,
                       py::handle spacing, bool big_endian, std::size_t header_bytes) {
    auto s = py::cast<std::vector<std::int64_t>>(shape);
    if (s.size() != 3) throw Error("shape must be (nz, ny, nx)");
    fvr::RawLayout layout;
    layout.dims = {s[2], s[1], s[0]};
    layout.voxel_type = dtype;
    layout.spacing = spacing.is_none() ? fvr::Vec3{1, 1, 1} : to_vec3(spacing, "spacing");
    layout.big_endian = big_endian;
    layout.header_bytes = header_bytes;
    auto pv = std::make_shared<PyVolume>();
    {
      py::gil_scoped_release nogil;
      pv->volume = fvr::read_raw(path, layout);
    }
    pv->info.format = "raw";
    pv->info.component_type = dtype;
    return pv;
  }, "path"_a, "shape"_a, "dtype"_a = "float32", "spacing"_a = py::none(),
     "big_endian"_a = false, "header_bytes"_a = 0);
  m.def("write_volume", [](const std::string& path, py::handle volume, py::handle spacing) {
    std::shared_ptr<PyVolume> pv = py::isinstance<PyVolume>(volume)
                                       ? volume.cast<std::shared_ptr<PyVolume>>()
                                       : volume_from_array(volume, spacing, py::none(), py::none());
    py::gil_scoped_release nogil;
    fvr::write_volume(pv->volume, path);
  }, "path"_a, "volume"_a, "spacing"_a = py::none());
  m.def("write_image", [](const std::string& path, py::handle image, py::handle pixel) {
    FloatArray a = float_array(image, 2, "image");
    fvr::Image img;
    img.height = static_cast<int>(a.shape(0));
    img.width = static_cast<int>(a.shape(1));
    pixel_size(pixel, img.du, img.dv);
    img.pixels.assign(a.data(), a.data() + a.size());
    py::gil_scoped_release nogil;
    fvr::write_image(img, path);
  }, "path"_a, "image"_a, "pixel"_a = 1.0);
  m.def("write_stack", [](const std::string& path, py::handle stack, py::handle pixel) {
    FloatArray a = float_array(stack, 3, "stack");
    fvr::ImageStack s;
    s.count = static_cast<int>(a.shape(0));
    s.height = static_cast<int>(a.shape(1));
    s.width = static_cast<int>(a.shape(2));
    pixel_size(pixel, s.du, s.dv);
    s.pixels.assign(a.data(), a.data() + a.size());
    py::gil_scoped_release nogil;
    fvr::write_stack(s, path);
  }, "path"_a, "stack"_a, "pixel"_a = 1.0);
  m.def("write_png", [](const std::string& path, py::handle values, int bits) {
    FloatArray a = float_array(values, 2, "values");
    std::vector<float> v(a.data(), a.data() + a.size());
    const int w = static_cast<int>(a.shape(1)), h = static_cast<int>(a.shape(0));
    py::gil_scoped_release nogil;
    fvr::write_png(v, w, h, path, bits);
  }, "path"_a, "values"_a, "bits"_a = 8);
  m.def("map_intensity", [](py::handle image, const std::string& mode, double scale,
                            double window, double level, double p_low, double p_high,
                            bool transmission, double mu, bool invert) {
    FloatArray a = float_array(image, 2, "image");
    fvr::IntensityMap im;
    if (mode == "percentile" || mode == "auto") im.mode = fvr::MapMode::percentile;
    else if (mode == "scale") im.mode = fvr::MapMode::scale;
    else if (mode == "window") im.mode = fvr::MapMode::window;
    else throw Error("unknown intensity map '" + mode + "': expected percentile, scale or window");
    im.scale = scale;
    im.window = window;
    im.level = level;
    im.p_low = p_low;
    im.p_high = p_high;
    im.transmission = transmission;
    im.mu = mu;
    im.invert = invert;
    std::vector<float> px(a.data(), a.data() + a.size());
    for (float x : px)
      if (!std::isfinite(x)) throw Error("image has non-finite pixels");
    std::vector<float> y;
    {
      py::gil_scoped_release nogil;
      y = fvr::map_intensity(px, im);
    }
    py::array_t<float> r({a.shape(0), a.shape(1)});
    std::memcpy(r.mutable_data(), y.data(), y.size() * sizeof(float));
    return r;
  }, "image"_a, "mode"_a = "percentile", "scale"_a = 1.0, "window"_a = 1.0, "level"_a = 0.5,
     "p_low"_a = 0.5, "p_high"_a = 99.5, "transmission"_a = false, "mu"_a = 1.0,
     "invert"_a = false);

#else
  m.def("read_volume", [](const std::string&) { no_io(); }, "path"_a);
  m.def("read_raw", [](py::args, py::kwargs) { no_io(); });
  m.def("write_volume", [](py::args, py::kwargs) { no_io(); });
  m.def("write_image", [](py::args, py::kwargs) { no_io(); });
  m.def("write_stack", [](py::args, py::kwargs) { no_io(); });
  m.def("write_png", [](py::args, py::kwargs) { no_io(); });
  m.def("map_intensity", [](py::args, py::kwargs) { no_io(); });
#endif

  // ---- phantoms ----
  py::class_<fvr::Phantom>(m, "Phantom", "Gaussians and ellipsoids with exact line integrals.")
      .def("value", [](const fvr::Phantom& p, py::handle x) {
        return p.value(to_vec3(x, "point"));
      }, "point"_a)
      .def("line_integral", [](const fvr::Phantom& p, py::handle x, py::handle d) {
        return p.line_integral(to_vec3(x, "point"), to_vec3(d, "direction"));
      }, "point"_a, "direction"_a)
      .def_property_readonly("gaussian_count", [](const fvr::Phantom& p) { return p.gaussians.size(); })
      .def_property_readonly("ellipsoid_count", [](const fvr::Phantom& p) { return p.ellipsoids.size(); })
      .def("__repr__", [](const fvr::Phantom& p) {
        return "Phantom(gaussians=" + std::to_string(p.gaussians.size()) +
               ", ellipsoids=" + std::to_string(p.ellipsoids.size()) + ")";
      });
  auto dims_of = [](py::handle shape) {
    std::vector<std::int64_t> s;
    if (py::isinstance<py::int_>(shape)) s = {shape.cast<std::int64_t>()};
    else s = py::cast<std::vector<std::int64_t>>(shape);
    if (s.size() == 1) s = {s[0], s[0], s[0]};
    if (s.size() != 3) throw Error("shape must be an integer or (nz, ny, nx)");
    for (auto x : s)
      if (x < 1) throw Error("shape must be positive");
    return fvr::Dims3{s[2], s[1], s[0]};
  };
  m.def("make_phantom", [dims_of](const std::string& name, py::handle shape, py::handle spacing) {
    fvr::Vec3 sp = spacing.is_none() ? fvr::Vec3{1, 1, 1} : to_vec3(spacing, "spacing");
    return fvr::make_phantom(name, dims_of(shape), sp);
  }, "name"_a, "shape"_a, "spacing"_a = py::none());
  m.def("sample_phantom", [dims_of](const fvr::Phantom& ph, py::handle shape, py::handle spacing) {
    fvr::Vec3 sp = spacing.is_none() ? fvr::Vec3{1, 1, 1} : to_vec3(spacing, "spacing");
    fvr::Dims3 d = dims_of(shape);
    auto pv = std::make_shared<PyVolume>();
    {
      py::gil_scoped_release nogil;
      pv->volume = fvr::sample_phantom(ph, d, sp);
    }
    pv->info.format = "analytic phantom";
    pv->info.component_type = "float32";
    return pv;
  }, "phantom"_a, "shape"_a, "spacing"_a = py::none());
  m.def("analytic_projection", [](const fvr::Phantom& ph, py::handle rotations,
                                  py::handle detector, py::handle centre) {
    bool single = false;
    std::vector<fvr::Mat3> views = parse_views(rotations, single);
    fvr::Detector det = detector_arg(detector);
    fvr::Vec3 c = centre.is_none() ? fvr::Vec3{0, 0, 0} : to_vec3(centre, "centre");
    const py::ssize_t h = det.height, w = det.width;
    std::vector<py::ssize_t> shape = {h, w};
    if (!single) shape.insert(shape.begin(), static_cast<py::ssize_t>(views.size()));
    py::array_t<float> out(shape);
    float* o = out.mutable_data();
    {
      py::gil_scoped_release nogil;
      for (std::size_t i = 0; i < views.size(); ++i) {
        fvr::Image img = fvr::analytic_projection(ph, views[i], det, c);
        std::memcpy(o + i * img.pixels.size(), img.pixels.data(), img.pixels.size() * sizeof(float));
      }
    }
    return out;
  }, "Exact line integrals of the phantom: (3, 3) -> (H, W), (B, 3, 3) -> (B, H, W).",
     "phantom"_a, "rotations"_a, "detector"_a, "centre"_a = py::none());

  // ---- rendering ----
  py::class_<PyRenderer>(m, "Renderer",
                         "A prepared volume (the plan); render() gives any number of views.")
      .def(py::init<py::handle, py::handle, double, py::handle, bool, const std::string&,
                    const std::string&, py::handle, py::handle, py::handle, bool, double, int,
                    const std::string&>(),
           "volume"_a, "spacing"_a = py::none(), py::kw_only(), "pad"_a = 2.0,
           "filter"_a = "trilinear", "compensate"_a = true, "backend"_a = "cpu",
           "method"_a = "fourier", "size"_a = py::none(), "pixel"_a = py::none(),
           "centre"_a = py::none(), "full_period"_a = false, "ray_step"_a = 0.5,
           "threads"_a = 0, "spectrum_order"_a = "automatic",
           "Prepares a volume (a fvr.Volume, or an array (nz, ny, nx): float32 C-contiguous read\n"
           "in place, other real dtypes converted by astype(float32)) for rendering: pad,\n"
           "pre-compensate, 3D FFT, once. spacing, centre: (x, y, z); size: W or (W, H);\n"
           "pixel: du or (du, dv). See fvr/_fvr.pyi.")
      .def("render", &PyRenderer::render,
           "One rotation (3, 3) -> image (H, W) float32; a batch (B, 3, 3) -> (B, H, W).\n"
           "out: a float32 C-contiguous NumPy array of that shape, or (cuda backend) a CUDA\n"
           "array with __cuda_array_interface__ (PyTorch, CuPy), written in place and returned.\n"
           "device='cuda' (cuda backend): return a DeviceArray (DLPack, CUDA array interface).\n"
           "Every view is validated first: on error nothing is written.",
           "rotations"_a, py::kw_only(), "out"_a = py::none(), "device"_a = py::none())
      .def("_bench_cpp_loop", &PyRenderer::bench_cpp_loop, "rotation"_a, "n"_a)
      .def_property_readonly("detector", &PyRenderer::detector)
      .def_property_readonly("shape", [](const PyRenderer& r) {
        return py::make_tuple(r.detector().height, r.detector().width);
      })
      .def_property_readonly("description", &PyRenderer::description)
      .def_property_readonly("renders_to_device", &PyRenderer::renders_to_device)
      .def_property_readonly("times", &PyRenderer::times)
      .def_property_readonly("memory", &PyRenderer::memory)
      .def("__repr__", [](const PyRenderer& r) { return "Renderer(" + r.description() + ")"; });

#if FVR_HAVE_CUDA
  py::class_<DeviceArray>(m, "DeviceArray",
                          "Rendered images in GPU memory: torch.from_dlpack, cupy.from_dlpack or\n"
                          "cupy.asarray take them without a copy; numpy() copies to the host.")
      .def_property_readonly("shape", [](const DeviceArray& a) { return py::tuple(py::cast(a.shape)); })
      .def_property_readonly("dtype", [](const DeviceArray&) { return py::dtype::of<float>(); })
      .def_property_readonly("ptr", [](const DeviceArray& a) {
        return reinterpret_cast<std::uintptr_t>(a.buffer->data());
      })
      .def("__dlpack_device__", [](const DeviceArray&) {
        return py::make_tuple(static_cast<int>(kDLCUDA), 0);
      })
      .def("__dlpack__", [](const DeviceArray& a, py::handle stream, py::handle max_version,
                            py::handle dl_device, py::handle copy) {
        (void)max_version;  // we export the unversioned DLManagedTensor, which every consumer reads
        if (!stream.is_none()) {
          const auto s = stream.cast<std::int64_t>();
          if (s == 0) throw py::buffer_error("stream 0 is ambiguous for CUDA; pass 1, 2 or a stream");
          // The images are complete when render() returns: no stream has to wait for them.
        }
        if (!dl_device.is_none()) {
          auto d = dl_device.cast<py::tuple>();
          if (d[0].cast<int>() != kDLCUDA || d[1].cast<int>() != 0)
            throw py::buffer_error("fvr device arrays export to their own CUDA device only");
        }
        if (!copy.is_none() && copy.cast<bool>())
          throw py::buffer_error("fvr device arrays are exported without a copy (copy=True refused)");
        return to_dlpack(a);
      }, py::kw_only(), "stream"_a = py::none(), "max_version"_a = py::none(),
         "dl_device"_a = py::none(), "copy"_a = py::none())
      .def_property_readonly("__cuda_array_interface__", [](const DeviceArray& a) {
        return py::dict("shape"_a = py::tuple(py::cast(a.shape)), "typestr"_a = "<f4",
                        "data"_a = py::make_tuple(reinterpret_cast<std::uintptr_t>(a.buffer->data()), false),
                        "strides"_a = py::none(), "version"_a = 3, "stream"_a = py::none());
      })
      .def("numpy", [](const DeviceArray& a) {
        py::array_t<float> h(std::vector<py::ssize_t>(a.shape.begin(), a.shape.end()));
        py::gil_scoped_release nogil;
        a.buffer->copy_to_host(std::span<float>(h.mutable_data(), a.buffer->size()));
        return h;
      })
      .def("__array__", [](const DeviceArray& a, py::handle dtype, py::handle) {
        py::array_t<float> h(std::vector<py::ssize_t>(a.shape.begin(), a.shape.end()));
        {
          py::gil_scoped_release nogil;
          a.buffer->copy_to_host(std::span<float>(h.mutable_data(), a.buffer->size()));
        }
        return dtype.is_none() ? py::array(h) : py::array(h.attr("astype")(dtype));
      }, "dtype"_a = py::none(), "copy"_a = py::none())
      .def("__repr__", [](const DeviceArray& a) {
        std::ostringstream os;
        os << "DeviceArray(shape=(";
        for (std::size_t i = 0; i < a.shape.size(); ++i) os << (i ? ", " : "") << a.shape[i];
        os << "), dtype=float32, device=cuda:0)";
        return os.str();
      });
#endif
}
