// Arrays in GPU memory. Every build: the arrays of other libraries (a CUDA torch tensor, a CuPy
// array) where an argument must be in host memory. CUDA builds: fvr.DeviceArray, the rendered
// images in device memory, handed on through DLPack or the CUDA array interface, and the CUDA
// arrays that Renderer.render(out=...) writes into.
#include <dlpack/dlpack.h>

#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "bind.hpp"

using namespace pybind11::literals;

namespace fvr::python {
namespace {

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
    } catch (const py::cast_error&) {
      return false;
    }
  }
  return false;
}

}  // namespace

py::object host_array_of(py::handle h, const std::string& what) {
  if (!is_foreign_device_array(h)) return py::reinterpret_borrow<py::object>(h);
  try {
    return py::module_::import("fvr").attr("_to_host")(h);
  } catch (py::error_already_set& e) {
    rethrow_python(e, what + ": cannot copy it from the GPU");
  }
}

#if FVR_HAVE_CUDA
namespace {

// What a DLPack capsule owns: the tensor description and a reference to the buffer. No Python
// object is held, so consumers may call the deleter from any thread, with or without the GIL.
struct DlpackHolder {
  DLManagedTensor managed{};
  std::vector<std::int64_t> shape;
  std::shared_ptr<fvr::cuda::DeviceBuffer> buffer;
};

void dlpack_deleter(DLManagedTensor* self) { delete static_cast<DlpackHolder*>(self->manager_ctx); }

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
  t.device = {kDLCUDA, a.buffer->device()};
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

py::array_t<float> device_to_host(const DeviceArray& a) {
  std::size_t count = 1;
  for (auto s : a.shape) count *= static_cast<std::size_t>(s);
  checked_bytes(count, sizeof(float), "a copy of the DeviceArray");
  py::array_t<float> h(std::vector<py::ssize_t>(a.shape.begin(), a.shape.end()));
  py::gil_scoped_release nogil;
  a.buffer->copy_to_host(std::span<float>(h.mutable_data(), a.buffer->size()));
  return h;
}

}  // namespace

DeviceOut parse_cuda_array_interface(py::handle out, const std::vector<std::int64_t>& shape) {
  auto shape_str = [](const std::vector<std::int64_t>& s) {
    std::ostringstream os;
    os << "(";
    for (std::size_t i = 0; i < s.size(); ++i) os << (i ? ", " : "") << s[i];
    return os.str() + ")";
  };
  try {
    py::dict cai = out.attr("__cuda_array_interface__");
    auto got = py::cast<std::vector<std::int64_t>>(cai["shape"]);
    if (got != shape)
      throw ArgumentError("out has shape " + shape_str(got) + ", the views need " +
                          shape_str(shape));
    const std::string type = py::cast<std::string>(cai["typestr"]);
    if (type != "<f4")
      throw ArgumentError("out must be float32 (typestr '<f4'), got '" + type + "'");
    if (cai.contains("strides") && !cai["strides"].is_none()) {
      auto strides = py::cast<std::vector<std::int64_t>>(cai["strides"]);
      if (strides.size() != shape.size()) throw ArgumentError("out must be C-contiguous");
      std::int64_t expect = 4;
      for (std::size_t i = shape.size(); i-- > 0;) {
        if (shape[i] != 1 && strides[i] != expect) throw ArgumentError("out must be C-contiguous");
        expect *= shape[i];
      }
    }
    if (cai.contains("mask") && !cai["mask"].is_none())
      throw ArgumentError("out must have no mask");
    auto data = cai["data"].cast<py::tuple>();
    if (data.size() != 2)
      throw ArgumentError("out: __cuda_array_interface__ 'data' must be (ptr, read_only)");
    if (data[1].cast<bool>()) throw ArgumentError("out is read-only");
    DeviceOut d;
    d.ptr = reinterpret_cast<float*>(data[0].cast<std::uintptr_t>());
    if (cai.contains("stream") && !cai["stream"].is_none()) {
      const auto s = cai["stream"].cast<std::uintptr_t>();
      if (s == 0) throw ArgumentError("out: the CUDA array interface forbids stream 0");
      d.stream = s;
    }
    return d;
  } catch (const py::cast_error&) {
    throw ArgumentError("out has a malformed __cuda_array_interface__");
  } catch (py::error_already_set& e) {
    rethrow_python(e, "out has a malformed __cuda_array_interface__");
  }
}
#endif

void bind_devices(py::module_& m) {
#if FVR_HAVE_CUDA
  py::class_<DeviceArray> device_array(
      m, "DeviceArray",
      "Rendered images in GPU memory: torch.from_dlpack, cupy.from_dlpack or\n"
      "cupy.asarray take them without a copy; numpy() copies to the host.");
  def_init<DeviceArray>(device_array, "Not callable: device arrays come from Renderer.render.",
                        [](py::handle) {
                          throw ArgumentError(
                              "fvr.DeviceArray cannot be made directly: use "
                              "Renderer.render(rotations, device='cuda')");
                        });
  def_getter<DeviceArray>(device_array, "shape", "The shape of the images.",
                          [](DeviceArray& a, py::handle) { return py::tuple(py::cast(a.shape)); });
  def_getter<DeviceArray>(device_array, "dtype", "float32.",
                          [](DeviceArray&, py::handle) { return py::dtype::of<float>(); });
  def_getter<DeviceArray>(device_array, "ptr", "The device address of element 0.",
                          [](DeviceArray& a, py::handle) {
                            return reinterpret_cast<std::uintptr_t>(a.buffer->data());
                          });
  def_method<DeviceArray>(
      device_array, "__dlpack_device__", "(kDLCUDA, device index).", [](py::handle self) {
        const DeviceArray& a = self_of<DeviceArray>(self, "fvr.DeviceArray.__dlpack_device__");
        return py::make_tuple(static_cast<int>(kDLCUDA), a.buffer->device());
      });
  def_method<DeviceArray>(
      device_array, "__dlpack__",
      "An unversioned DLPack capsule ('dltensor'); the images are complete, so no stream waits.",
      [](py::handle self, py::handle stream, py::handle max_version, py::handle dl_device,
         py::handle copy) {
        const DeviceArray& a = self_of<DeviceArray>(self, "fvr.DeviceArray.__dlpack__");
        (void)max_version;  // we export the unversioned DLManagedTensor, which every consumer reads
        if (!stream.is_none()) {
          const auto s = arg_int(stream, "stream", -1, std::numeric_limits<std::int64_t>::max());
          if (s == 0)
            throw py::buffer_error("stream 0 is ambiguous for CUDA; pass 1, 2 or a stream");
          // The images are complete when render() returns: no stream has to wait for them.
        }
        if (!dl_device.is_none()) {
          auto d = items_of(dl_device, 2);
          if (!d || d->size() != 2) bad("dl_device", "(device_type, device_id)", dl_device);
          if (arg_int((*d)[0], "dl_device", 0, 1 << 20) != kDLCUDA ||
              arg_int((*d)[1], "dl_device", 0, 1 << 20) != a.buffer->device())
            throw py::buffer_error("fvr device arrays export to their own CUDA device only");
        }
        if (!copy.is_none() && arg_bool(copy, "copy"))
          throw py::buffer_error(
              "fvr device arrays are exported without a copy (copy=True refused)");
        return to_dlpack(a);
      },
      py::kw_only(), "stream"_a = py::none(), "max_version"_a = py::none(),
      "dl_device"_a = py::none(), "copy"_a = py::none());
  def_getter<DeviceArray>(
      device_array, "__cuda_array_interface__", "Version 3, no stream (the images are complete).",
      [](DeviceArray& a, py::handle) {
        return py::dict(
            "shape"_a = py::tuple(py::cast(a.shape)), "typestr"_a = "<f4",
            "data"_a = py::make_tuple(reinterpret_cast<std::uintptr_t>(a.buffer->data()), false),
            "strides"_a = py::none(), "version"_a = 3, "stream"_a = py::none());
      });
  def_method<DeviceArray>(device_array, "numpy", "A copy in host memory.", [](py::handle self) {
    return device_to_host(self_of<DeviceArray>(self, "fvr.DeviceArray.numpy"));
  });
  def_method<DeviceArray>(
      device_array, "__array__", "A copy in host memory (NumPy's protocol).",
      [](py::handle self, py::handle dtype, py::handle) {
        py::array h = device_to_host(self_of<DeviceArray>(self, "fvr.DeviceArray.__array__"));
        if (dtype.is_none()) return h;
        try {
          return py::array(h.attr("astype")(dtype));
        } catch (py::error_already_set& e) {
          rethrow_python(e, "dtype must be a NumPy dtype");
        }
      },
      "dtype"_a = py::none(), "copy"_a = py::none());
  def_method<DeviceArray>(device_array, "__repr__", "", [](py::handle self) {
    if (!initialised(holder_of<DeviceArray>(self)))
      return std::string("<fvr.DeviceArray (not initialised)>");
    const DeviceArray& a = self_of<DeviceArray>(self, "fvr.DeviceArray.__repr__");
    std::ostringstream os;
    os << "DeviceArray(shape=(";
    for (std::size_t i = 0; i < a.shape.size(); ++i) os << (i ? ", " : "") << a.shape[i];
    os << "), dtype=float32, device=cuda:0)";
    return os.str();
  });
  def_unpicklable<DeviceArray>(device_array);
  seal(device_array);
#else
  (void)m;  // no CUDA backend: no fvr.DeviceArray
#endif
}

}  // namespace fvr::python
