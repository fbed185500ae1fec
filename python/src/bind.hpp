#pragma once
// What the files of the module fvr._fvr share (python/src; private to it): the Python errors
// and the conversion of arguments, the checks of bound objects, the templates every public
// callable is defined with, and the types and helpers of more than one file, all in
// fvr::python. module.cpp says which conventions hold at this boundary; what one file alone
// uses stays in that file.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <new>
#include <optional>
#include <string>
#include <typeinfo>
#include <utility>
#include <vector>

#include "fvr/cuda.hpp"
#include "fvr/fvr.hpp"
#include "fvr_config.hpp"
#ifndef FVR_PYTHON_IO
#define FVR_PYTHON_IO 1  // file formats (ITK, pugixml, libpng); off for builds without them
#endif

namespace py = pybind11;

namespace fvr::python {

// ---- the parts of the module ---------------------------------------------------------------
// PYBIND11_MODULE (module.cpp) calls them in this order, which is the order of the module's
// attributes.

void bind_errors(py::module_& m);    // errors.cpp: fvr.Error and its subclasses
void bind_geometry(py::module_& m);  // geometry.cpp: fvr.Detector, rotations, filter names
void bind_volume(py::module_& m);    // volume.cpp: fvr.Volume
void bind_io(py::module_& m);        // io.cpp: reading and writing files (FVR_PYTHON_IO)
void bind_phantom(py::module_& m);   // phantom.cpp: fvr.Phantom and its exact projections
void bind_renderer(py::module_& m);  // renderer.cpp: fvr.Renderer
void bind_devices(py::module_& m);   // devices.cpp: fvr.DeviceArray (CUDA builds)

// ---- exceptions (errors.cpp) ---------------------------------------------------------------

// A Python exception raised by NumPy (or by the caller's own object) while an argument is
// converted: an interrupt stays what it is and an fvr.Error passes; MemoryError becomes
// fvr.OutOfMemoryError, any other fvr.ArgumentError with `context` and Python's first line.
// Call it from a catch block only.
[[noreturn]] void rethrow_python(py::error_already_set& e, const std::string& context);

// A plain fvr::Error of a library function that only checks what it was given (a name, a
// rotation) is about the caller's argument.
template <class F>
auto as_argument(F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Error& e) {
    if (typeid(e) == typeid(Error)) throw ArgumentError(e.what());
    throw;
  }
}

// ---- arguments (convert.cpp) ---------------------------------------------------------------
// Every value from Python is converted here, so that a wrong type or value is one
// fvr.ArgumentError line naming the parameter, never pybind11's or NumPy's own exception.

// A bad value as a message shows it: numbers and short strings as they are, others by type.
std::string shown(py::handle h);

[[noreturn]] void bad(const std::string& what, const std::string& expect, py::handle got);

std::int64_t arg_int(py::handle h, const std::string& what, std::int64_t lo, std::int64_t hi);

// A real number: int, float, a NumPy scalar, or anything with __float__ but not complex.
double arg_real(py::handle h, const std::string& what, bool finite = true);

bool arg_bool(py::handle h, const std::string& what);

std::string arg_str(py::handle h, const std::string& what);

// A file path: str, bytes or os.PathLike (pathlib.Path), in the file system's encoding.
std::string arg_path(py::handle h, const std::string& what = "path");

// The items of a scalar (itself), a tuple, a list or a 1-D array of at most `max_count`
// elements; nullopt for anything else (a string, a dict, a 2-D array).
std::optional<std::vector<py::object>> items_of(py::handle h, std::size_t max_count);

std::string shape_text(const py::array& a);

// NumPy's view of the argument as an array (no copy of an array); its failures (a ragged list,
// an object that refuses) are ArgumentError naming the parameter.
py::array numpy_array(py::handle obj, const std::string& what, const std::string& expect);

bool real_kind(const py::array& a);

// A C-contiguous copy of `a` in `dtype` (no copy when it is one already).
py::array converted(const py::array& a, const char* dtype, const std::string& what);

// n elements of `size` bytes, checked for overflow; a large request is checked against the
// memory available before it is made (a small one that fails still becomes OutOfMemoryError,
// through guarded()).
std::size_t checked_bytes(std::size_t n, std::size_t size, const std::string& what);

fvr::Vec3 arg_vec3(py::handle h, const std::string& what);
fvr::Vec3 arg_spacing(py::handle h, const std::string& what = "spacing");
fvr::Mat3 arg_mat3(py::handle h, const std::string& what);

py::tuple vec3_tuple(const fvr::Vec3& v);
py::array_t<double> mat3_array(const fvr::Mat3& m);
py::array_t<double> mats_array(const std::vector<fvr::Mat3>& ms);

// Rotations: one (3, 3) matrix or a batch (B, 3, 3) of real numbers, converted to float64.
// Every view is validated here, before any work, so a bad one leaves no partial output.
std::vector<fvr::Mat3> parse_views(py::handle obj, bool& single,
                                   const std::string& what = "rotations");

// Shapes of phantoms and raw files: an integer n (n x n x n) or (nz, ny, nx).
fvr::Dims3 arg_dims(py::handle shape, const std::string& what);

// The voxels of a grid of dims d, checked for overflow (MemoryError naming `what`).
std::size_t voxel_count(const fvr::Dims3& d, const std::string& what);

// ---- bound objects (templates here, initialised() and seal() in convert.cpp) ----------------
// Python can make an object without running __init__ (`fvr.Renderer.__new__(fvr.Renderer)`,
// a subclass whose __init__ skips the base's). pybind11 then hands a method a pointer to raw
// memory (it allocates the value lazily and never constructs it), and the method crashes. So
// no function here takes a bound object as a C++ reference or pointer: each takes the Python
// object and asks instance_of(), which checks the holder pybind11 constructs only together
// with the C++ object. __init__ is a plain method that puts the object in place itself
// (install()), so that a second call is refused instead of silently skipped.

template <class T>
struct Bound;  // name: the Python class; make: how to get an initialised one

template <class T>
py::detail::value_and_holder holder_of(py::handle obj) {
  const py::detail::type_info* ti = py::detail::get_type_info(typeid(T));
  if (!ti || !obj || !PyObject_TypeCheck(obj.ptr(), ti->type)) return {};
  return reinterpret_cast<py::detail::instance*>(obj.ptr())->get_value_and_holder(ti, false);
}

bool initialised(const py::detail::value_and_holder& v_h);

template <class T>
std::string not_initialised(const std::string& what) {
  return what + ": this fvr." + Bound<T>::name +
         " is not initialised (made without __init__); make one with " + Bound<T>::make;
}

// The C++ object of an argument that must be a T.
template <class T>
T& instance_of(py::handle obj, const std::string& what) {
  auto v_h = holder_of<T>(obj);
  if (!v_h.inst) bad(what, std::string("a fvr.") + Bound<T>::name, obj);
  if (!initialised(v_h)) throw ArgumentError(not_initialised<T>(what));
  return *v_h.template value_ptr<T>();
}

// The C++ object of a method's self; `what` is the method, e.g. "fvr.Renderer.render".
template <class T>
T& self_of(py::handle self, const std::string& what) {
  auto v_h = holder_of<T>(self);
  if (!v_h.inst)
    throw ArgumentError(what + " needs a fvr." + Bound<T>::name + " as self, got " + shown(self));
  if (!initialised(v_h)) throw ArgumentError(not_initialised<T>(what));
  return *v_h.template value_ptr<T>();
}

template <class T>
void require_uninitialised(py::handle self, const std::string& what) {
  auto v_h = holder_of<T>(self);
  if (!v_h.inst)
    throw ArgumentError(what + " needs a fvr." + Bound<T>::name + " as self, got " + shown(self));
  if (v_h.holder_constructed())
    throw ArgumentError(what + ": this fvr." + Bound<T>::name +
                        " is initialised already; make a new one instead");
}

// Puts the C++ object made by __init__ into `self` (what pybind11's py::init does).
template <class T, class Holder>
void install(py::handle self, Holder holder, const std::string& what) {
  require_uninitialised<T>(self, what);  // again: another thread may have been first
  auto v_h = holder_of<T>(self);
  if (v_h.value_ptr())  // raw memory of pybind11's lazy allocation, never constructed
    py::detail::call_operator_delete(v_h.value_ptr(), v_h.type->type_size, v_h.type->type_align);
  v_h.value_ptr() = holder.get();
  v_h.type->init_instance(v_h.inst, &holder);
}

// `obj.__class__ = fvr.Volume` on a Renderer passes CPython's layout check (all pybind11
// instances share one layout) and would make one C++ object pass for another; an immutable type
// refuses __class__ assignment to and from it (and, like a builtin type, new attributes).
// Called once a class is complete. Python before 3.10 has no such flag: there the assignment
// stays possible.
void seal(py::handle cls);

// ---- definitions (make_signature() and call_problem() in convert.cpp) -----------------------
// Every public callable is two pybind11 overloads: the function, whose parameters are all
// Python objects (so pybind11 never converts and never refuses a type: the function checks
// them itself), and a catch-all that answers a call with a wrong count or wrong names of
// arguments with one ArgumentError line, where pybind11 would raise a TypeError listing the
// overloads and the arguments' repr. The docstring starts with a text signature (what
// inspect.signature reads), made from pybind11's own.

struct Signature {
  struct Param {
    std::string name;
    bool has_default = false;
  };
  std::string display;  // "fvr.Renderer.render(rotations, *, out=None, device=None)"
  std::string text;     // "render(self, rotations, *, out=None, device=None)"
  std::vector<Param> params;
  std::size_t positional = 0;  // how many may be given by position
};

// From pybind11's "name(self: X, a: object, *, b: object = None) -> R".
Signature make_signature(const std::string& generated, const std::string& name,
                         const std::string& display_name, bool method);

std::string call_problem(const Signature& s, const py::args& args, const py::kwargs& kwargs);

// `f` with a std::bad_alloc or NumPy's MemoryError turned into fvr.OutOfMemoryError naming
// the call.
template <class F, class R, class... A>
auto guarded_impl(std::string what, F f, R (F::*)(A...) const) {
  return [what = std::move(what), f = std::move(f)](A... a) -> R {
    try {
      return f(std::forward<A>(a)...);
    } catch (const std::bad_alloc&) {
      throw fvr::MemoryError(what + ": out of memory (an allocation failed)");
    } catch (py::error_already_set& e) {
      if (e.matches(PyExc_MemoryError))
        throw fvr::MemoryError(what + ": out of memory (NumPy could not allocate an array)");
      throw;
    }
  };
}

template <class F>
auto guarded(std::string what, F f) {
  return guarded_impl(std::move(what), std::move(f), &F::operator());
}

template <class Scope, class F, class... Extra>
void define(Scope& scope, const char* name, const std::string& display_name, bool method,
            std::function<void(py::handle)> check_self, const char* doc, F f,
            const Extra&... extra) {
  {
    py::options o;
    o.enable_function_signatures();
    scope.def(name, guarded(display_name, std::move(f)), extra...);
  }
  const std::string generated = py::str(py::getattr(scope, name).attr("__doc__"));
  auto sig =
      std::make_shared<const Signature>(make_signature(generated, name, display_name, method));
  const std::string full_doc = sig->text + "\n--\n\n" + doc;
  py::options o;
  o.disable_function_signatures();
  if (method) {
    scope.def(
        name,
        [sig, check_self](py::handle self, py::args a, py::kwargs k) -> py::object {
          if (check_self) check_self(self);
          throw ArgumentError(sig->display + ": " + call_problem(*sig, a, k));
        },
        full_doc.c_str());
  } else {
    scope.def(
        name,
        [sig](py::args a, py::kwargs k) -> py::object {
          throw ArgumentError(sig->display + ": " + call_problem(*sig, a, k));
        },
        full_doc.c_str());
  }
}

template <class F, class... Extra>
void def_function(py::module_& m, const char* name, const char* doc, F f, const Extra&... extra) {
  define(m, name, std::string("fvr.") + name, false, {}, doc, std::move(f), extra...);
}

// A method: f(py::handle self, ...) asks self_of<T>(self, ...) for its object.
template <class T, class Cls, class F, class... Extra>
void def_method(Cls& cls, const char* name, const char* doc, F f, const Extra&... extra) {
  const std::string qual = std::string("fvr.") + Bound<T>::name + "." + name;
  define(
      cls, name, qual, true, [qual](py::handle self) { self_of<T>(self, qual); }, doc, std::move(f),
      extra...);
}

// __init__: f(py::handle self, ...) makes the object and install()s it. Bound under another
// name first: pybind11 treats every function named __init__ as its own kind of constructor.
template <class T, class Cls, class F, class... Extra>
void def_init(Cls& cls, const char* doc, F f, const Extra&... extra) {
  const std::string qual = std::string("fvr.") + Bound<T>::name;
  define(cls, "_init", qual, true, {}, doc, std::move(f), extra...);
  py::object init = cls.attr("__dict__")["_init"];
  py::setattr(cls, "__init__", init);
  py::delattr(cls, "_init");
}

// A read-only property: get(T&, py::handle self).
template <class T, class Cls, class F>
void def_getter(Cls& cls, const char* name, const char* doc, F get) {
  const std::string qual = std::string("fvr.") + Bound<T>::name + "." + name;
  cls.def_property_readonly(
      name,
      py::cpp_function(guarded(
          qual, [qual, get](py::handle self) { return get(self_of<T>(self, qual), self); })),
      doc);
}

// The usual dunders: a repr that works on any object, and pickling refused with one line.
template <class T, class Cls>
void def_unpicklable(Cls& cls) {
  def_method<T>(cls, "__reduce__", "Refused: this object holds C++ state that is not copied.",
                [](py::handle self) -> py::object {
                  self_of<T>(self, std::string("fvr.") + Bound<T>::name + ".__reduce__");
                  throw ArgumentError(std::string("fvr.") + Bound<T>::name +
                                      " objects cannot be pickled or copied");
                });
}

// ---- volumes (volume.cpp) and detectors (geometry.cpp) ---------------------------------------

// A volume with what its file header said. The voxels are owned here; Volume.array is a view.
struct PyVolume {
  fvr::Volume volume;
  fvr::VolumeFileInfo info;
};

template <>
struct Bound<PyVolume> {
  static constexpr const char* name = "Volume";
  static constexpr const char* make = "fvr.Volume(array) or fvr.read_volume(path)";
};

template <>
struct Bound<fvr::Detector> {
  static constexpr const char* name = "Detector";
  static constexpr const char* make = "fvr.Detector(width, height, du, dv)";
};
// A Volume from an array: copied, then validated (a plain fvr::Error of validate_volume is
// about the caller's array, so an ArgumentError).
fvr::Volume volume_of_array(py::handle array, const fvr::Vec3& spacing, const std::string& what);

std::shared_ptr<PyVolume> volume_from_array(py::handle array, py::handle spacing, py::handle origin,
                                            py::handle direction);

// The files of a read as a tuple of str (decoded as the file system encodes names).
py::tuple files_tuple(const std::vector<std::string>& files);

// ---- devices (devices.cpp) -----------------------------------------------------------------

// Device arrays are copied to the host by their own library (fvr._to_host in __init__.py).
py::object host_array_of(py::handle h, const std::string& what);

#if FVR_HAVE_CUDA
// Rendered images in device memory, handed to PyTorch, CuPy, ... through DLPack or the CUDA
// array interface, without a copy. The buffer lives as long as this object or any consumer's
// tensor does (the DLPack deleter holds a reference).
struct DeviceArray {
  std::shared_ptr<fvr::cuda::DeviceBuffer> buffer;
  std::vector<std::int64_t> shape;
};

template <>
struct Bound<DeviceArray> {
  static constexpr const char* name = "DeviceArray";
  static constexpr const char* make = "Renderer.render(rotations, device='cuda')";
};

// A writable device buffer described by the CUDA array interface (version 2 or 3).
struct DeviceOut {
  float* ptr = nullptr;
  std::optional<std::uintptr_t> stream;
};

DeviceOut parse_cuda_array_interface(py::handle out, const std::vector<std::int64_t>& shape);
#endif

}  // namespace fvr::python
