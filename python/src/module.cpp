// fvr._fvr: the Python binding of the fvr library (pybind11). It talks to the public API
// (include/fvr/) plus two private headers of src/: common/sysmem.hpp (the memory check made
// before a large allocation) and, when the CUDA backend is compiled in, the CUDA-free helpers
// of cuda/cuda_renderers.hpp (device buffers, device-pointer test, stream synchronisation).
//
// Conventions kept at this boundary (the Python docs in fvr/_fvr.pyi say the same):
//  - arrays are NumPy order: a volume is (nz, ny, nx), an image (H, W), a batch (B, H, W);
//  - every vector (spacing, origin, centre, a rotation's columns) is in (x, y, z) order, as in
//    geometry.hpp;
//  - every failure is an fvr.Error with one line, of the class of its C++ category
//    (include/fvr/error.hpp): fvr.ArgumentError and FormatError (bad input: ValueError),
//    FileError (OSError), OutOfMemoryError (MemoryError), DeviceError (RuntimeError);
//    ArgumentError for every argument this file refuses before any work; the GIL is released
//    while C++ works;
//  - no input kills the interpreter: every parameter arrives as a Python object and is
//    converted here (see "Arguments"), and no function trusts a bound object to have been
//    initialised (see "Bound objects").
#include <dlpack/dlpack.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <ios>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <regex>
#include <span>
#include <sstream>
#include <string>
#include <type_traits>
#include <typeinfo>
#include <utility>
#include <vector>

#include "common/message.hpp"
#include "common/sysmem.hpp"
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

using fvr::ArgumentError;
using fvr::Error;

// ---- exceptions ------------------------------------------------------------------------------

// The Python classes, made at import and kept for the life of the interpreter.
struct PyErrors {
  PyObject* error = nullptr;     // fvr.Error(Exception)
  PyObject* file = nullptr;      // fvr.FileError(Error, OSError)
  PyObject* format = nullptr;    // fvr.FormatError(Error, ValueError)
  PyObject* argument = nullptr;  // fvr.ArgumentError(Error, ValueError, TypeError)
  PyObject* memory = nullptr;    // fvr.OutOfMemoryError(Error, MemoryError)
  PyObject* device = nullptr;    // fvr.DeviceError(Error, RuntimeError)
};

PyErrors& py_errors() {
  static PyErrors errors;
  return errors;
}

// A message as one line (fvr's own are one already); those of other libraries (ITK, the C++
// runtime) lose object pointers and source locations and are cut short, as the readers do.
std::string one_line(const std::string& text, bool foreign) {
  std::string out =
      foreign ? fvr::detail::clean_library_message(text) : fvr::detail::one_line(text);
  if (out.size() > 2000) out = out.substr(0, 1997) + "...";
  return out.empty() ? std::string("unknown error") : out;
}

void raise(PyObject* type, const std::string& message) { PyErr_SetString(type, message.c_str()); }

// Most-derived class first. Whatever else escapes the library (an ITK exception, a
// std::filesystem error) is still an fvr.Error, never a RuntimeError.
void translate_exception(std::exception_ptr p) {
  const PyErrors& t = py_errors();
  try {
    std::rethrow_exception(p);
  } catch (const fvr::FileError& e) {
    raise(t.file, one_line(e.what(), false));
  } catch (const fvr::FormatError& e) {
    raise(t.format, one_line(e.what(), false));
  } catch (const fvr::ArgumentError& e) {
    raise(t.argument, one_line(e.what(), false));
  } catch (const fvr::MemoryError& e) {
    raise(t.memory, one_line(e.what(), false));
  } catch (const fvr::DeviceError& e) {
    raise(t.device, one_line(e.what(), false));
  } catch (const fvr::Error& e) {
    raise(t.error, one_line(e.what(), false));
  } catch (const py::cast_error& e) {
    // Only from a conversion this file forgot to check: still one line, still fvr's.
    raise(t.argument, "an argument has the wrong type (" + one_line(e.what(), true) + ")");
  } catch (const py::builtin_exception&) {
    throw;  // pybind11's own Python exceptions (BufferError for DLPack consumers)
  } catch (const std::bad_alloc&) {
    raise(t.memory, "out of memory: an allocation failed");
  } catch (const std::length_error& e) {
    raise(t.memory,
          "out of memory: a size too large to allocate (" + one_line(e.what(), true) + ")");
  } catch (const std::filesystem::filesystem_error& e) {
    raise(t.file, one_line(e.what(), true));
  } catch (const std::ios_base::failure& e) {
    raise(t.file, one_line(e.what(), true));
  } catch (const std::exception& e) {
    raise(t.error, one_line(e.what(), true));
  } catch (...) {
    raise(t.error, "unknown error inside the fvr library");
  }
}

PyObject* new_error_class(const char* name, const char* doc, std::vector<PyObject*> bases) {
  py::tuple b(bases.size());
  for (std::size_t i = 0; i < bases.size(); ++i)
    b[i] = py::reinterpret_borrow<py::object>(bases[i]);
  PyObject* cls = PyErr_NewExceptionWithDoc(name, doc, b.ptr(), nullptr);
  if (!cls) throw py::error_already_set();
  return cls;  // a new reference, kept for the life of the interpreter
}

// The first line of a Python exception's text, for folding into an fvr message.
std::string python_message(const py::error_already_set& e) {
  std::string s;
  try {
    s = py::str(e.value());
  } catch (...) {
    PyErr_Clear();
  }
  s = s.substr(0, s.find('\n'));
  if (s.size() > 160) s = s.substr(0, 157) + "...";
  if (s.empty()) s = Py_TYPE(e.value().ptr())->tp_name;
  return s;
}

// A Python exception raised by NumPy (or by the caller's own object) while an argument is
// converted: an interrupt stays what it is and an fvr.Error passes; MemoryError becomes
// fvr.OutOfMemoryError, any other fvr.ArgumentError with `context` and Python's first line.
// Call it from a catch block only.
[[noreturn]] void rethrow_python(py::error_already_set& e, const std::string& context) {
  if (!e.matches(PyExc_Exception)) throw;
  if (PyObject_IsInstance(e.value().ptr(), py_errors().error) == 1) throw;
  if (e.matches(PyExc_MemoryError)) throw fvr::MemoryError(context + ": not enough memory");
  throw ArgumentError(context + " (" + python_message(e) + ")");
}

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

// ---- arguments -------------------------------------------------------------------------------
// Every value from Python is converted here, so that a wrong type or value is one
// fvr.ArgumentError line naming the parameter, never pybind11's or NumPy's own exception.

std::string type_name(py::handle h) { return Py_TYPE(h.ptr())->tp_name; }

// A bad value as a message shows it: numbers and short strings as they are, others by type.
std::string shown(py::handle h) {
  PyObject* o = h.ptr();
  if (o == Py_None) return "None";
  if (PyBool_Check(o) || PyLong_Check(o) || PyFloat_Check(o) || PyUnicode_Check(o)) {
    PyObject* r = PyObject_Repr(o);  // fails for ints of more than 4300 digits
    if (!r) {
      PyErr_Clear();
      return "a huge " + type_name(h);
    }
    std::string s = py::reinterpret_steal<py::str>(r);
    if (s.size() > 40) s = s.substr(0, 37) + "...";
    return s;
  }
  return "a " + type_name(h);
}

[[noreturn]] void bad(const std::string& what, const std::string& expect, py::handle got) {
  throw ArgumentError(what + " must be " + expect + ", got " + shown(got));
}

py::module_ numpy() { return py::module_::import("numpy"); }

bool is_numpy_bool(py::handle h) {
  return PyObject_IsInstance(h.ptr(), numpy().attr("bool_").ptr()) == 1;
}

std::int64_t arg_int(py::handle h, const std::string& what, std::int64_t lo, std::int64_t hi) {
  const bool any = lo == std::numeric_limits<std::int64_t>::min() &&
                   hi == std::numeric_limits<std::int64_t>::max();
  const std::string expect =
      any ? "an integer" : "an integer from " + std::to_string(lo) + " to " + std::to_string(hi);
  if (PyFloat_Check(h.ptr()) || !PyIndex_Check(h.ptr())) bad(what, expect, h);
  auto i = py::reinterpret_steal<py::object>(PyNumber_Index(h.ptr()));
  if (!i) {
    PyErr_Clear();
    bad(what, expect, h);
  }
  int overflow = 0;
  const long long v = PyLong_AsLongLongAndOverflow(i.ptr(), &overflow);
  if (v == -1 && PyErr_Occurred()) {
    PyErr_Clear();
    bad(what, expect, h);
  }
  if (overflow != 0 || v < lo || v > hi) bad(what, expect, h);
  return v;
}

// A real number: int, float, a NumPy scalar, or anything with __float__ but not complex.
double arg_real(py::handle h, const std::string& what, bool finite = true) {
  PyObject* o = h.ptr();
  if (!PyFloat_Check(o) && !PyLong_Check(o)) {
    if (o == Py_None || PyUnicode_Check(o) || PyBytes_Check(o) || PyComplex_Check(o))
      bad(what, "a number", h);
    // NumPy's complex scalars convert with a warning, dropping the imaginary part.
    if (PyObject* dt = PyObject_GetAttrString(o, "dtype")) {
      auto dtype = py::reinterpret_steal<py::object>(dt);
      PyObject* kind = PyObject_GetAttrString(dt, "kind");
      if (kind) {
        const bool complex =
            PyUnicode_Check(kind) && PyUnicode_CompareWithASCIIString(kind, "c") == 0;
        Py_DECREF(kind);
        if (complex) bad(what, "a real number", h);
      } else {
        PyErr_Clear();
      }
    } else {
      PyErr_Clear();
    }
  }
  const double v = PyFloat_AsDouble(o);
  if (v == -1.0 && PyErr_Occurred()) {
    PyErr_Clear();
    bad(what, "a number", h);
  }
  if (finite && !std::isfinite(v)) throw ArgumentError(what + " must be finite, got " + shown(h));
  return v;
}

bool arg_bool(py::handle h, const std::string& what) {
  PyObject* o = h.ptr();
  if (o == Py_True) return true;
  if (o == Py_False) return false;
  if (PyLong_Check(o)) {
    int overflow = 0;
    const long v = PyLong_AsLongAndOverflow(o, &overflow);
    if (overflow == 0 && (v == 0 || v == 1)) return v == 1;
  } else if (is_numpy_bool(h)) {
    return PyObject_IsTrue(o) == 1;
  }
  bad(what, "True or False", h);
}

std::string arg_str(py::handle h, const std::string& what) {
  if (!PyUnicode_Check(h.ptr())) bad(what, "a string", h);
  Py_ssize_t n = 0;
  const char* s = PyUnicode_AsUTF8AndSize(h.ptr(), &n);
  if (!s) {
    PyErr_Clear();
    throw ArgumentError(what + " is not valid text (it holds unpaired surrogates)");
  }
  std::string r(s, static_cast<std::size_t>(n));
  if (r.find('\0') != std::string::npos) throw ArgumentError(what + " contains a NUL character");
  return r;
}

// A file path: str, bytes or os.PathLike (pathlib.Path), in the file system's encoding.
std::string arg_path(py::handle h, const std::string& what = "path") {
  auto p = py::reinterpret_steal<py::object>(PyOS_FSPath(h.ptr()));
  if (!p) {
    PyErr_Clear();
    bad(what, "a path (str, bytes or os.PathLike)", h);
  }
  py::object bytes = p;
  if (PyUnicode_Check(p.ptr())) {
    bytes = py::reinterpret_steal<py::object>(PyUnicode_EncodeFSDefault(p.ptr()));
    if (!bytes) {
      PyErr_Clear();
      throw ArgumentError(what + " cannot be encoded for the file system");
    }
  }
  std::string r(PyBytes_AS_STRING(bytes.ptr()),
                static_cast<std::size_t>(PyBytes_GET_SIZE(bytes.ptr())));
  if (r.empty()) throw ArgumentError(what + " is empty");
  if (r.find('\0') != std::string::npos) throw ArgumentError(what + " contains a NUL character");
  return r;
}

// The items of a scalar (itself), a tuple, a list or a 1-D array of at most `max_count`
// elements; nullopt for anything else (a string, a dict, a 2-D array).
std::optional<std::vector<py::object>> items_of(py::handle h, std::size_t max_count) {
  PyObject* o = h.ptr();
  std::vector<py::object> v;
  if (PyLong_Check(o) || PyFloat_Check(o) ||
      (!PyUnicode_Check(o) && !PySequence_Check(o) && !py::isinstance<py::array>(h))) {
    v.push_back(py::reinterpret_borrow<py::object>(h));
    return v;
  }
  py::object seq = py::reinterpret_borrow<py::object>(h);
  if (py::isinstance<py::array>(h)) {
    py::array a = py::reinterpret_borrow<py::array>(h);
    if (a.ndim() > 1 || static_cast<std::size_t>(a.size()) > max_count) return std::nullopt;
    seq = a.attr("tolist")();
    if (!PyList_Check(seq.ptr())) {
      v.push_back(seq);  // a 0-d array
      return v;
    }
  } else if (!PyTuple_Check(o) && !PyList_Check(o)) {
    return std::nullopt;
  }
  const Py_ssize_t n = PySequence_Size(seq.ptr());
  if (n < 0) {
    PyErr_Clear();
    return std::nullopt;
  }
  if (static_cast<std::size_t>(n) > max_count) return std::nullopt;
  for (Py_ssize_t i = 0; i < n; ++i)
    v.push_back(py::reinterpret_borrow<py::object>(PySequence_Fast_GET_ITEM(seq.ptr(), i)));
  return v;
}

std::string shape_text(const py::array& a) {
  std::ostringstream os;
  os << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) os << (i ? ", " : "") << a.shape(i);
  os << (a.ndim() == 1 ? ",)" : ")");
  return os.str();
}

// NumPy's view of the argument as an array (no copy of an array); its failures (a ragged list,
// an object that refuses) are ArgumentError naming the parameter.
py::array numpy_array(py::handle obj, const std::string& what, const std::string& expect) {
  if (py::isinstance<py::array>(obj)) return py::reinterpret_borrow<py::array>(obj);
  try {
    return py::reinterpret_borrow<py::array>(numpy().attr("asarray")(obj));
  } catch (py::error_already_set& e) {
    rethrow_python(e, what + " must be " + expect);
  }
}

bool real_kind(const py::array& a) {
  const char k = a.dtype().kind();
  return k == 'f' || k == 'i' || k == 'u' || k == 'b';
}

// A C-contiguous copy of `a` in `dtype` (no copy when it is one already).
py::array converted(const py::array& a, const char* dtype, const std::string& what) {
  // The common case without a call into Python (render() takes this path for every view).
  const bool f8 = std::strcmp(dtype, "float64") == 0;
  if ((a.flags() & py::array::c_style) &&
      a.dtype().is(f8 ? py::dtype::of<double>() : py::dtype::of<float>()))
    return a;
  try {
    return py::reinterpret_borrow<py::array>(
        numpy().attr("ascontiguousarray")(a, "dtype"_a = dtype));
  } catch (py::error_already_set& e) {
    rethrow_python(e, what + ": cannot convert it to " + dtype);
  }
}

// n elements of `size` bytes, checked for overflow; a large request is checked against the
// memory available before it is made (a small one that fails still becomes OutOfMemoryError,
// through guarded()).
std::size_t checked_bytes(std::size_t n, std::size_t size, const std::string& what) {
  if (size != 0 && n > std::numeric_limits<std::size_t>::max() / size)
    throw fvr::MemoryError(what + " needs more memory than can be addressed");
  const std::size_t bytes = n * size;
  if (bytes >= (std::size_t{64} << 20)) fvr::detail::require_host_memory(bytes, what);
  return bytes;
}

// A real array of the given shape (-1: any length) as float64, C order.
py::array doubles_of_shape(py::handle h, const std::string& what, const std::string& expect,
                           const std::vector<py::ssize_t>& shape) {
  py::array a = numpy_array(h, what, expect);
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  for (std::size_t i = 0; ok && i < shape.size(); ++i)
    ok = shape[i] < 0 || a.shape(static_cast<py::ssize_t>(i)) == shape[i];
  if (!ok) throw ArgumentError(what + " must be " + expect + ", got shape " + shape_text(a));
  if (!real_kind(a))
    throw ArgumentError(what + " must be " + expect + " of real numbers, got dtype " +
                        std::string(py::str(a.dtype())));
  checked_bytes(static_cast<std::size_t>(a.size()), sizeof(double), what);
  return converted(a, "float64", what);
}

fvr::Vec3 arg_vec3(py::handle h, const std::string& what) {
  const std::string expect = "three numbers (x, y, z)";
  fvr::Vec3 v{};
  auto plain = [](PyObject* o) { return PyFloat_Check(o) || PyLong_Check(o); };
  PyObject* o = h.ptr();
  if ((PyTuple_Check(o) || PyList_Check(o)) && PySequence_Size(o) == 3 &&
      plain(PySequence_Fast_GET_ITEM(o, 0)) && plain(PySequence_Fast_GET_ITEM(o, 1)) &&
      plain(PySequence_Fast_GET_ITEM(o, 2))) {
    for (int i = 0; i < 3; ++i)
      v[i] =
          arg_real(py::reinterpret_borrow<py::object>(PySequence_Fast_GET_ITEM(o, i)), what, false);
  } else {
    py::array a = numpy_array(h, what, expect);
    if (a.ndim() == 0) bad(what, expect, h);
    if (a.ndim() != 1 || a.shape(0) != 3) {
      const std::string got = a.ndim() == 1 ? std::to_string(a.shape(0)) : "shape " + shape_text(a);
      throw ArgumentError(what + " must be " + expect + ", got " + got);
    }
    if (!real_kind(a))
      throw ArgumentError(what + " must be " + expect + ", got dtype " +
                          std::string(py::str(a.dtype())));
    py::array d = converted(a, "float64", what);
    std::memcpy(v.data(), d.data(), sizeof(double) * 3);
  }
  for (double x : v)
    if (!std::isfinite(x)) throw ArgumentError(what + " must be finite");
  return v;
}

fvr::Vec3 arg_spacing(py::handle h, const std::string& what = "spacing") {
  const fvr::Vec3 s = arg_vec3(h, what);
  for (double x : s)
    if (!(x > 0))
      throw ArgumentError(what + " must be positive, got (" + std::to_string(s[0]) + ", " +
                          std::to_string(s[1]) + ", " + std::to_string(s[2]) + ")");
  return s;
}

fvr::Mat3 arg_mat3(py::handle h, const std::string& what) {
  py::array d = doubles_of_shape(h, what, "a 3x3 matrix", {3, 3});
  fvr::Mat3 m;
  std::memcpy(m.data(), d.data(), sizeof(double) * 9);
  for (double x : m)
    if (!std::isfinite(x)) throw ArgumentError(what + " must be finite");
  return m;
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

// ---- bound objects ---------------------------------------------------------------------------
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

bool initialised(const py::detail::value_and_holder& v_h) {
  return v_h.inst && v_h.holder_constructed() && v_h.value_ptr();
}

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
void seal(py::handle cls) {
#ifdef Py_TPFLAGS_IMMUTABLETYPE
  reinterpret_cast<PyTypeObject*>(cls.ptr())->tp_flags |= Py_TPFLAGS_IMMUTABLETYPE;
  PyType_Modified(reinterpret_cast<PyTypeObject*>(cls.ptr()));
#else
  (void)cls;
#endif
}

// ---- definitions -----------------------------------------------------------------------------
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

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(' ');
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(' ') - b + 1);
}

// From pybind11's "name(self: X, a: object, *, b: object = None) -> R".
Signature make_signature(const std::string& generated, const std::string& name,
                         const std::string& display_name, bool method) {
  std::vector<std::string> items;
  const std::size_t open = generated.find('(');
  int depth = 0;
  char quote = 0;
  std::string item;
  for (std::size_t i = open + 1; open != std::string::npos && i < generated.size(); ++i) {
    const char c = generated[i];
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '\'' || c == '"') {
      quote = c;
    } else if (c == '(' || c == '[' || c == '{') {
      ++depth;
    } else if (c == ')' || c == ']' || c == '}') {
      if (depth-- == 0) break;
    } else if (c == ',' && depth == 0) {
      items.push_back(trim(item));
      item.clear();
      continue;
    }
    item += c;
  }
  if (!trim(item).empty()) items.push_back(trim(item));
  if (method && !items.empty()) items.erase(items.begin());

  Signature s;
  std::string list;
  bool keyword_only = false;
  for (const std::string& it : items) {
    std::string shown_item;
    if (it == "*") {
      keyword_only = true;
      shown_item = "*";
    } else {
      Signature::Param p;
      p.name = trim(it.substr(0, it.find_first_of(":=")));
      const auto eq = it.find(" = ");
      p.has_default = eq != std::string::npos;
      shown_item = p.name + (p.has_default ? "=" + trim(it.substr(eq + 3)) : "");
      if (!keyword_only) ++s.positional;
      s.params.push_back(p);
    }
    list += (list.empty() ? "" : ", ") + shown_item;
  }
  s.display = display_name + "(" + list + ")";
  s.text =
      name + "(" + (method ? std::string("self") + (list.empty() ? "" : ", ") : "") + list + ")";
  return s;
}

std::string call_problem(const Signature& s, const py::args& args, const py::kwargs& kwargs) {
  const std::size_t n = args.size();
  if (n > s.positional)
    return "takes " +
           (s.positional == 0 ? std::string("no") : "at most " + std::to_string(s.positional)) +
           " positional argument" + (s.positional == 1 ? "" : "s") + ", got " + std::to_string(n);
  for (auto kv : kwargs) {
    std::string key = py::str(kv.first);
    if (key.size() > 40) key = key.substr(0, 37) + "...";
    auto it = std::find_if(s.params.begin(), s.params.end(),
                           [&](const Signature::Param& p) { return p.name == key; });
    if (it == s.params.end()) return "unexpected keyword argument '" + key + "'";
    if (static_cast<std::size_t>(it - s.params.begin()) < n)
      return "got two values for '" + key + "'";
  }
  for (std::size_t i = n; i < s.params.size(); ++i)
    if (!s.params[i].has_default && !kwargs.contains(s.params[i].name))
      return "missing argument '" + s.params[i].name + "'";
  return "wrong arguments";
}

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

// ---- devices ---------------------------------------------------------------------------------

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

// Device arrays are copied to the host by their own library (fvr._to_host in __init__.py).
py::object host_array_of(py::handle h, const std::string& what) {
  if (!is_foreign_device_array(h)) return py::reinterpret_borrow<py::object>(h);
  try {
    return py::module_::import("fvr").attr("_to_host")(h);
  } catch (py::error_already_set& e) {
    rethrow_python(e, what + ": cannot copy it from the GPU");
  }
}

// Rotations: one (3, 3) matrix or a batch (B, 3, 3) of real numbers, converted to float64.
// Every view is validated here, before any work, so a bad one leaves no partial output.
std::vector<fvr::Mat3> parse_views(py::handle obj, bool& single,
                                   const std::string& what = "rotations") {
  const std::string expect = "a (3, 3) or (B, 3, 3) array of numbers";
  py::object host = host_array_of(obj, what);
  py::array a = numpy_array(host, what, expect);
  if (a.ndim() == 0 && !real_kind(a)) bad(what, expect, obj);
  if (!real_kind(a))
    throw ArgumentError(what + " must be " + expect + ", got dtype " +
                        std::string(py::str(a.dtype())));
  const bool ok2 = a.ndim() == 2 && a.shape(0) == 3 && a.shape(1) == 3;
  const bool ok3 = a.ndim() == 3 && a.shape(1) == 3 && a.shape(2) == 3;
  if (!ok2 && !ok3)
    throw ArgumentError(what + " must have shape (3, 3) or (B, 3, 3), got " + shape_text(a));
  single = ok2;
  const std::size_t n = ok2 ? 1 : static_cast<std::size_t>(a.shape(0));
  checked_bytes(n, 2 * sizeof(fvr::Mat3), what);
  py::array d = converted(a, "float64", what);
  std::vector<fvr::Mat3> views(n);
  const double* p = static_cast<const double*>(d.data());
  for (std::size_t i = 0; i < n; ++i) {
    std::memcpy(views[i].data(), p + 9 * i, sizeof(double) * 9);
    try {
      fvr::validate_rotation(views[i]);
    } catch (const Error& e) {
      if (single) throw ArgumentError(e.what());
      throw ArgumentError("view " + std::to_string(i) + ": " + e.what());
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

template <>
struct Bound<fvr::Phantom> {
  static constexpr const char* name = "Phantom";
  static constexpr const char* make = "fvr.make_phantom(name, shape)";
};

// The voxels of a NumPy array as float32, C order. The rule: the array must be 3D (nz, ny, nx),
// not empty and C-contiguous; float32 in native byte order is read in place (no copy on the
// Python side); every other real dtype (bool, integers, float16, float64, non-native byte
// order) is converted by NumPy's astype(float32) (a copy, values rounded to the nearest
// float32). Complex and non-numeric dtypes are refused.
struct HostVoxels {
  py::array keep;  // holds the array (or its float32 copy) alive while C++ reads it
  const float* data = nullptr;
  fvr::Dims3 dims{0, 0, 0};
  std::size_t count = 0;
};

HostVoxels host_voxels(py::handle obj, const std::string& what) {
  const std::string expect = "a 3D array (nz, ny, nx)";
  py::object host = host_array_of(obj, what);
  py::array a = numpy_array(host, what, expect);
  if (a.ndim() != 3)
    throw ArgumentError(what + " must be " + expect + ", got shape " + shape_text(a));
  if (!real_kind(a))
    throw ArgumentError(what + " has dtype " + std::string(py::str(a.dtype())) +
                        ": expected a real numeric dtype (float32 is used as it is, others are "
                        "converted to float32)");
  if (a.size() == 0)
    throw ArgumentError(what + ": dimensions must be positive, got shape " + shape_text(a));
  if (!(a.flags() & py::array::c_style))
    throw ArgumentError(what + " must be C-contiguous (use numpy.ascontiguousarray)");
  HostVoxels v;
  v.count = static_cast<std::size_t>(a.size());
  const bool native_f4 = a.dtype().is(py::dtype::of<float>());
  // The library's own copy, and NumPy's float32 copy of any other dtype.
  checked_bytes(v.count, native_f4 ? sizeof(float) : 2 * sizeof(float),
                what + " of " + std::to_string(v.count) + " voxels");
  v.keep = native_f4 ? a : converted(a, "float32", what);
  v.data = static_cast<const float*>(v.keep.data());
  v.dims = {a.shape(2), a.shape(1), a.shape(0)};
  return v;
}

// A Volume from an array: copied, then validated (a plain fvr::Error of validate_volume is
// about the caller's array, so an ArgumentError).
fvr::Volume volume_of_array(py::handle array, const fvr::Vec3& spacing, const std::string& what) {
  HostVoxels hv = host_voxels(array, what);
  fvr::Volume v;
  v.dims = hv.dims;
  v.spacing = spacing;
  py::gil_scoped_release nogil;
  v.data.assign(hv.data, hv.data + hv.count);
  as_argument([&] { fvr::validate_volume(v, what); });
  return v;
}

std::shared_ptr<PyVolume> volume_from_array(py::handle array, py::handle spacing, py::handle origin,
                                            py::handle direction) {
  const fvr::Vec3 sp = spacing.is_none() ? fvr::Vec3{1, 1, 1} : arg_spacing(spacing);
  auto pv = std::make_shared<PyVolume>();
  if (!origin.is_none()) pv->volume.origin = arg_vec3(origin, "origin");
  if (!direction.is_none()) pv->volume.direction = arg_mat3(direction, "direction");
  const fvr::Vec3 o = pv->volume.origin;
  const fvr::Mat3 d = pv->volume.direction;
  pv->volume = volume_of_array(array, sp, "volume");
  pv->volume.origin = o;
  pv->volume.direction = d;
  pv->info.format = "array";
  pv->info.component_type = "float32";
  return pv;
}

// A zero-copy NumPy view of the volume's voxels; the Volume object stays alive as its base.
py::array volume_array(PyVolume& pv, py::handle self) {
  fvr::Volume& v = pv.volume;
  const py::ssize_t nx = v.dims[0], ny = v.dims[1], nz = v.dims[2];
  const py::ssize_t f = sizeof(float);
  return py::array_t<float>({nz, ny, nx}, {ny * nx * f, nx * f, f}, v.data.data(), self);
}

py::tuple files_tuple(const std::vector<std::string>& files) {
  py::tuple t(files.size());
  for (std::size_t i = 0; i < files.size(); ++i)
    t[i] = py::reinterpret_steal<py::object>(PyUnicode_DecodeFSDefaultAndSize(
        files[i].data(), static_cast<Py_ssize_t>(files[i].size())));
  return t;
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

template <>
struct Bound<DeviceArray> {
  static constexpr const char* name = "DeviceArray";
  static constexpr const char* make = "Renderer.render(rotations, device='cuda')";
};

// What a DLPack capsule owns: the tensor description and a reference to the buffer. No Python
// object is held, so consumers may call the deleter from any thread, with or without the GIL.
struct DlpackHolder {
  DLManagedTensor managed{};
  std::vector<std::int64_t> shape;
  std::shared_ptr<fvr::detail::DeviceFloats> buffer;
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

py::array_t<float> device_to_host(const DeviceArray& a) {
  std::size_t count = 1;
  for (auto s : a.shape) count *= static_cast<std::size_t>(s);
  checked_bytes(count, sizeof(float), "a copy of the DeviceArray");
  py::array_t<float> h(std::vector<py::ssize_t>(a.shape.begin(), a.shape.end()));
  py::gil_scoped_release nogil;
  a.buffer->copy_to_host(std::span<float>(h.mutable_data(), a.buffer->size()));
  return h;
}

// A writable device buffer described by the CUDA array interface (version 2 or 3).
struct DeviceOut {
  float* ptr = nullptr;
  std::optional<std::uintptr_t> stream;
};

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

class PyRenderer {
 public:
  explicit PyRenderer(std::unique_ptr<fvr::Renderer> r)
      : renderer_(std::move(r)), detector_(renderer_->detector()) {}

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
      throw ArgumentError("give either out= or device=, not both");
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
      if (count > 0 && !fvr::detail::is_device_pointer(d.ptr))
        throw ArgumentError("out is not device memory of the current CUDA device");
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

template <>
struct Bound<PyRenderer> {
  static constexpr const char* name = "Renderer";
  static constexpr const char* make = "fvr.Renderer(volume)";
};

constexpr std::int64_t max_views = 1000000;  // views of a turntable (as a rotation file)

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
  return std::make_unique<PyRenderer>(std::move(r));
}

// ---- images ----------------------------------------------------------------------------------

// A real array of `ndim` dimensions as float32, C order.
py::array_t<float> float_array(py::handle obj, int ndim, const std::string& what) {
  const std::string expect = std::to_string(ndim) + "D";
  py::array a = numpy_array(host_array_of(obj, what), what, "an array of numbers");
  if (!real_kind(a))
    throw ArgumentError(what + " must be an array of numbers, got dtype " +
                        std::string(py::str(a.dtype())));
  if (a.ndim() != ndim)
    throw ArgumentError(what + " must be " + expect + ", got shape " + shape_text(a));
  for (py::ssize_t i = 0; i < ndim; ++i)
    if (a.shape(i) < 1 || a.shape(i) > std::numeric_limits<int>::max())
      throw ArgumentError(what + " must not be empty, got shape " + shape_text(a));
  checked_bytes(static_cast<std::size_t>(a.size()), 2 * sizeof(float), what);
  return py::reinterpret_borrow<py::array_t<float>>(converted(a, "float32", what));
}

void pixel_size(py::handle pixel, double& du, double& dv) {
  if (holder_of<fvr::Detector>(pixel).inst) {
    const fvr::Detector& d = instance_of<fvr::Detector>(pixel, "pixel");
    du = d.du;
    dv = d.dv;
  } else {
    auto p = items_of(pixel, 2);
    if (!p || p->empty()) bad("pixel", "a number, (du, dv) or a fvr.Detector", pixel);
    du = arg_real((*p)[0], "pixel", false);
    dv = p->size() > 1 ? arg_real((*p)[1], "pixel", false) : du;
  }
  if (!(du > 0) || !(dv > 0) || !std::isfinite(du) || !std::isfinite(dv))
    throw ArgumentError("pixel sizes must be positive and finite");
}

fvr::Detector detector_arg(py::handle d) {
  const fvr::Detector& det = instance_of<fvr::Detector>(d, "detector");
  if (det.width <= 0 || det.height <= 0 || !(det.du > 0) || !(det.dv > 0))
    throw ArgumentError("detector must have every field set (width, height, du, dv positive)");
  return det;
}

// An image side or a detector field as fvr.Detector takes it (0: the default).
int detector_side(py::handle h, const char* what) {
  return static_cast<int>(arg_int(h, what, 0, fvr::max_detector_side));
}

double detector_pixel(py::handle h, const char* what) {
  const double v = arg_real(h, what);
  if (v < 0) throw ArgumentError(std::string(what) + " must be 0 (the default) or positive");
  return v;
}

// Shapes of phantoms and raw files: an integer n (n x n x n) or (nz, ny, nx).
fvr::Dims3 arg_dims(py::handle shape, const std::string& what) {
  const std::string expect = "an integer or (nz, ny, nx) of positive integers";
  auto s = items_of(shape, 3);
  if (!s || (s->size() != 1 && s->size() != 3)) bad(what, expect, shape);
  std::vector<std::int64_t> n;
  for (const py::object& x : *s) {
    if (PyFloat_Check(x.ptr()) || !PyIndex_Check(x.ptr())) bad(what, expect, shape);
    n.push_back(arg_int(x, what, 1, std::int64_t{1} << 31));
  }
  if (n.size() == 1) n = {n[0], n[0], n[0]};
  return fvr::Dims3{n[2], n[1], n[0]};
}

std::size_t voxel_count(const fvr::Dims3& d, const std::string& what) {
  std::size_t n = 1;
  for (auto x : d) {
    if (n > std::numeric_limits<std::size_t>::max() / static_cast<std::size_t>(x))
      throw fvr::MemoryError(what + " needs more memory than can be addressed");
    n *= static_cast<std::size_t>(x);
  }
  return n;
}

// ---- files -----------------------------------------------------------------------------------

#if FVR_PYTHON_IO
// ReadOptions from the keyword arguments of read_volume and read_volume_header.
fvr::ReadOptions read_options(py::handle allow_external_data, py::handle timeout) {
  fvr::ReadOptions o;
  o.allow_external_data = arg_bool(allow_external_data, "allow_external_data");
  if (!timeout.is_none()) {
    o.timeout_s = arg_real(timeout, "timeout");
    if (!(o.timeout_s > 0 && o.timeout_s <= fvr::max_read_timeout_s))  // None: automatic
      throw ArgumentError("timeout must be a positive number of seconds (at most " +
                          std::to_string(static_cast<long long>(fvr::max_read_timeout_s)) +
                          "), or None");
  }
  return o;
}

// "phantom:NAME[:N]" as the command line reads it: N^3 voxels of unit spacing, default 128.
std::optional<std::pair<std::string, std::int64_t>> phantom_path(const std::string& path) {
  const std::string prefix = "phantom:";
  if (path.rfind(prefix, 0) != 0) return std::nullopt;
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
      throw ArgumentError("phantom size in '" + path + "': '" + num + "' is not an integer");
    if (n < 2 || n > 4096)
      throw ArgumentError("phantom size in '" + path + "' must be between 2 and 4096 voxels");
  }
  if (name.empty())
    throw ArgumentError("'" + path +
                        "': name the phantom, e.g. phantom:gaussians or phantom:shepp-logan:256");
  return std::make_pair(name, n);
}

std::shared_ptr<PyVolume> read_any(const std::string& path, const fvr::ReadOptions& options) {
  auto pv = std::make_shared<PyVolume>();
  if (auto ph = phantom_path(path)) {
    const fvr::Dims3 dims{ph->second, ph->second, ph->second};
    checked_bytes(voxel_count(dims, path), sizeof(float), "'" + path + "'");
    py::gil_scoped_release nogil;
    fvr::Phantom p = as_argument([&] { return fvr::make_phantom(ph->first, dims, {1, 1, 1}); });
    pv->volume = fvr::phantom_volume(ph->first, p, dims, {1, 1, 1});  // as the CLI's
    pv->info.format = "analytic phantom";
    pv->info.component_type = "float32";
    return pv;
  }
  py::gil_scoped_release nogil;
  pv->volume = fvr::read_volume(path, &pv->info, options);
  return pv;
}

py::dict header_dict(const fvr::VolumeHeader& h) {
  return py::dict("format"_a = h.info.format, "component_type"_a = h.info.component_type,
                  "components"_a = h.info.components,
                  "shape"_a = py::make_tuple(h.dims[2], h.dims[1], h.dims[0]),
                  "spacing"_a = vec3_tuple(h.spacing), "origin"_a = vec3_tuple(h.origin),
                  "direction"_a = mat3_array(h.direction), "files"_a = files_tuple(h.info.files));
}
#else
[[noreturn]] void no_io() {
  throw ArgumentError("this build of the fvr module has no file formats (built without fvr_io)");
}
#endif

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

PYBIND11_MODULE(_fvr, m) {
  m.doc() = "fvr: Fourier volume rendering of parallel X-ray projections (C++ core).";
  // Docstrings carry text signatures of their own (see define()).
  py::options module_options;
  module_options.disable_function_signatures();

  PyErrors& errors = py_errors();
  errors.error = new_error_class(
      "fvr.Error",
      "Every problem fvr detects, with one line that says what is wrong. Its subclasses tell\n"
      "the categories apart, each also a built-in exception: ArgumentError and FormatError\n"
      "(bad input, ValueError), FileError (OSError), OutOfMemoryError (MemoryError),\n"
      "DeviceError (RuntimeError). An Error of no subclass is an internal failure.",
      {PyExc_Exception});
  errors.file = new_error_class(
      "fvr.FileError",
      "A file or folder is missing, unreadable, not a regular file, outside the folder it may\n"
      "be read from, or an output would overwrite an input. Also an OSError.",
      {errors.error, PyExc_OSError});
  errors.format = new_error_class(
      "fvr.FormatError",
      "A file's content is malformed, truncated, inconsistent or out of the documented bounds.\n"
      "Also a ValueError.",
      {errors.error, PyExc_ValueError});
  errors.argument = new_error_class(
      "fvr.ArgumentError",
      "An argument has the wrong type or value. Also a ValueError, and a TypeError, so code\n"
      "that caught pybind11's TypeError for a wrong type still does.",
      {errors.error, PyExc_ValueError, PyExc_TypeError});
  errors.memory = new_error_class(
      "fvr.OutOfMemoryError",
      "Not enough host or device memory for the work asked; the message names what needed\n"
      "how much. Also a MemoryError.",
      {errors.error, PyExc_MemoryError});
  errors.device = new_error_class(
      "fvr.DeviceError",
      "The GPU failed (a CUDA or cuFFT call; the message names it) or the CUDA backend has no\n"
      "usable device. Also a RuntimeError.",
      {errors.error, PyExc_RuntimeError});
  m.attr("Error") = py::handle(errors.error);
  m.attr("FileError") = py::handle(errors.file);
  m.attr("FormatError") = py::handle(errors.format);
  m.attr("ArgumentError") = py::handle(errors.argument);
  m.attr("OutOfMemoryError") = py::handle(errors.memory);
  m.attr("DeviceError") = py::handle(errors.device);
  // Local: exceptions of other pybind11 modules in the process stay theirs.
  py::register_local_exception_translator(translate_exception);

  m.attr("__version__") = FVR_VERSION;
  m.attr("has_cuda") = static_cast<bool>(FVR_HAVE_CUDA);
  m.attr("has_io") = static_cast<bool>(FVR_PYTHON_IO);

  def_function(m, "build_info",
               "What was compiled in (FFTW, ITK, CUDA, ...) and what devices are present.",
               [] { return fvr::build_info(); });
  def_function(
      m, "backend_available",
      "Whether backend ('cpu' or 'cuda') was compiled in and a device for it is present.",
      [](py::handle b) {
        return fvr::backend_available(
            as_argument([&] { return fvr::parse_backend(arg_str(b, "backend")); }));
      },
      "backend"_a);

  def_function(
      m, "_raise_cpp",
      "For the tests: throws a C++ exception of this kind with this message, to show what\n"
      "reaches Python ('Error', 'FileError', ..., 'bad_alloc', 'length_error',\n"
      "'filesystem_error', 'runtime_error' as ITK's exceptions are, 'int').",
      [](py::handle kind, py::handle message) {
        const std::string k = arg_str(kind, "kind"), text = arg_str(message, "message");
        if (k == "Error") throw Error(text);
        if (k == "FileError") throw fvr::FileError(text);
        if (k == "FormatError") throw fvr::FormatError(text);
        if (k == "ArgumentError") throw ArgumentError(text);
        if (k == "MemoryError") throw fvr::MemoryError(text);
        if (k == "DeviceError") throw fvr::DeviceError(text);
        if (k == "bad_alloc") throw std::bad_alloc();
        if (k == "length_error") throw std::length_error(text);
        if (k == "filesystem_error")
          throw std::filesystem::filesystem_error(
              text, std::make_error_code(std::errc::no_such_file_or_directory));
        if (k == "runtime_error") throw std::runtime_error(text);
        if (k == "int") throw 42;
        throw ArgumentError("kind: unknown '" + k.substr(0, 40) + "'");
      },
      "kind"_a, "message"_a = "");

  // ---- geometry ----
  py::class_<fvr::Detector> detector(
      m, "Detector", "width x height pixels of du x dv physical size (0: default).");
  def_init<fvr::Detector>(
      detector, "A detector; zero fields mean the renderer's default.",
      [](py::handle self, py::handle width, py::handle height, py::handle du, py::handle dv) {
        require_uninitialised<fvr::Detector>(self, "fvr.Detector");
        auto d = std::make_unique<fvr::Detector>(
            fvr::Detector{detector_side(width, "width"), detector_side(height, "height"),
                          detector_pixel(du, "du"), detector_pixel(dv, "dv")});
        install<fvr::Detector>(self, std::move(d), "fvr.Detector");
      },
      "width"_a = 0, "height"_a = 0, "du"_a = 0.0, "dv"_a = 0.0);
  auto detector_field = [&detector](const char* name, auto get, auto set) {
    const std::string qual = std::string("fvr.Detector.") + name;
    detector.def_property(
        name,
        py::cpp_function(guarded(
            qual,
            [qual, get](py::handle self) { return get(self_of<fvr::Detector>(self, qual)); })),
        py::cpp_function(guarded(qual, [qual, set, name](py::handle self, py::handle v) {
          set(self_of<fvr::Detector>(self, qual), v, name);
        })));
  };
  detector_field(
      "width", [](const fvr::Detector& d) { return d.width; },
      [](fvr::Detector& d, py::handle v, const char* n) { d.width = detector_side(v, n); });
  detector_field(
      "height", [](const fvr::Detector& d) { return d.height; },
      [](fvr::Detector& d, py::handle v, const char* n) { d.height = detector_side(v, n); });
  detector_field(
      "du", [](const fvr::Detector& d) { return d.du; },
      [](fvr::Detector& d, py::handle v, const char* n) { d.du = detector_pixel(v, n); });
  detector_field(
      "dv", [](const fvr::Detector& d) { return d.dv; },
      [](fvr::Detector& d, py::handle v, const char* n) { d.dv = detector_pixel(v, n); });
  def_getter<fvr::Detector>(
      detector, "shape", "(height, width): the shape of one rendered image.",
      [](const fvr::Detector& d, py::handle) { return py::make_tuple(d.height, d.width); });
  def_method<fvr::Detector>(
      detector, "__eq__", "Equal fields.",
      [](py::handle self, py::handle other) -> py::object {
        const fvr::Detector& a = self_of<fvr::Detector>(self, "fvr.Detector.__eq__");
        if (!holder_of<fvr::Detector>(other).inst)
          return py::reinterpret_borrow<py::object>(Py_NotImplemented);
        const fvr::Detector& b = instance_of<fvr::Detector>(other, "other");
        return py::bool_(a.width == b.width && a.height == b.height && a.du == b.du &&
                         a.dv == b.dv);
      },
      "other"_a);
  def_method<fvr::Detector>(detector, "__repr__", "", [](py::handle self) {
    if (!initialised(holder_of<fvr::Detector>(self)))
      return std::string("<fvr.Detector (not initialised)>");
    const fvr::Detector& d = self_of<fvr::Detector>(self, "fvr.Detector.__repr__");
    std::ostringstream os;
    os << "Detector(width=" << d.width << ", height=" << d.height << ", du=" << d.du
       << ", dv=" << d.dv << ")";
    return os.str();
  });
  def_method<fvr::Detector>(
      detector, "__reduce__", "Pickling and copying: the four fields.", [](py::handle self) {
        const fvr::Detector& d = self_of<fvr::Detector>(self, "fvr.Detector.__reduce__");
        return py::make_tuple(py::type::of(self), py::make_tuple(d.width, d.height, d.du, d.dv));
      });

  auto angle = [](py::handle h) { return arg_real(h, "deg"); };
  def_function(
      m, "rotation_x", "Rotation by deg degrees about x (right-handed), (3, 3) float64.",
      [angle](py::handle d) { return mat3_array(fvr::rotation_x(angle(d))); }, "deg"_a);
  def_function(
      m, "rotation_y", "Rotation by deg degrees about y (right-handed), (3, 3) float64.",
      [angle](py::handle d) { return mat3_array(fvr::rotation_y(angle(d))); }, "deg"_a);
  def_function(
      m, "rotation_z", "Rotation by deg degrees about z (right-handed), (3, 3) float64.",
      [angle](py::handle d) { return mat3_array(fvr::rotation_z(angle(d))); }, "deg"_a);
  def_function(
      m, "rotation_from_azimuth_elevation",
      "R = Ry(azimuth) Rx(elevation) Rz(roll); (0, 0) is the identity (u = +x, v = +y, rays +z).",
      [](py::handle az, py::handle el, py::handle roll) {
        return mat3_array(fvr::rotation_from_azimuth_elevation(
            arg_real(az, "azimuth"), arg_real(el, "elevation"), arg_real(roll, "roll")));
      },
      "azimuth"_a, "elevation"_a = 0.0, "roll"_a = 0.0);
  def_function(
      m, "rotation_from_euler_zyz",
      "Intrinsic ZYZ Euler angles (cryo-EM): R = Rz(alpha) Ry(beta) Rz(gamma).",
      [](py::handle a, py::handle b, py::handle g) {
        return mat3_array(fvr::rotation_from_euler_zyz(arg_real(a, "alpha"), arg_real(b, "beta"),
                                                       arg_real(g, "gamma")));
      },
      "alpha"_a, "beta"_a, "gamma"_a);
  def_function(
      m, "rotation_for_axis",
      "'z' = (u=x, v=y, ray +z), 'y' = (u=x, v=z, ray -y), 'x' = (u=y, v=z, ray +x); a leading\n"
      "'-' reverses the ray and u.",
      [](py::handle a) {
        return mat3_array(as_argument([&] { return fvr::rotation_for_axis(arg_str(a, "axis")); }));
      },
      "axis"_a);
  def_function(
      m, "grid_rotation_from_world",
      "Views given in a file header's world axes, in the grid axes fvr renders in:\n"
      "R_grid = direction^T R_world. (3, 3) in, (3, 3) out; (B, 3, 3) in, (B, 3, 3) out.",
      [](py::handle direction, py::handle r_world) {
        const fvr::Mat3 dm = arg_mat3(direction, "direction");
        bool single = false;
        std::vector<fvr::Mat3> rs = parse_views(r_world, single, "r_world");
        std::vector<fvr::Mat3> out;
        for (const auto& r : rs)
          out.push_back(as_argument([&] { return fvr::grid_rotation_from_world(dm, r); }));
        return single ? py::object(mat3_array(out[0])) : py::object(mats_array(out));
      },
      "direction"_a, "r_world"_a);
  def_function(
      m, "turntable",
      "n_views rotations (n_views, 3, 3) evenly spaced in azimuth over 360 degrees.",
      [](py::handle n, py::handle el) {
        const auto views = arg_int(n, "n_views", std::numeric_limits<std::int64_t>::min(),
                                   std::numeric_limits<std::int64_t>::max());
        if (views < 1 || views > max_views)
          throw ArgumentError("a turntable needs at least one view and at most " +
                              std::to_string(max_views) + ", got " + std::to_string(views));
        const double elevation = arg_real(el, "elevation");
        return mats_array(
            as_argument([&] { return fvr::turntable(static_cast<int>(views), elevation); }));
      },
      "n_views"_a, "elevation"_a = 0.0);
  def_function(
      m, "read_rotations", "Rotations from a text file, 9 numbers per view (row-major): (B, 3, 3).",
      [](py::handle path) {
        const std::string p = arg_path(path);
        std::vector<fvr::Mat3> r;
        {
          py::gil_scoped_release nogil;
          r = fvr::read_rotations(p);
        }
        return mats_array(r);
      },
      "path"_a);
  def_function(
      m, "validate_rotation",
      "Raises ArgumentError unless r is orthonormal with det +1 to within tol.",
      [](py::handle r, py::handle tol) {
        const fvr::Mat3 mm = arg_mat3(r, "a rotation");
        const double t = arg_real(tol, "tol");
        if (t < 0) throw ArgumentError("tol must not be negative");
        as_argument([&] { fvr::validate_rotation(mm, t); });
      },
      "r"_a, "tol"_a = 1e-6);
  def_function(
      m, "parse_filter",
      "The canonical name of a filter ('linear' -> 'trilinear', 'kb' -> 'kb:5'); ArgumentError if\n"
      "unknown.",
      [](py::handle s) {
        return fvr::filter_name(as_argument([&] { return fvr::parse_filter(arg_str(s, "text")); }));
      },
      "text"_a);

  // ---- volumes ----
  py::class_<PyVolume, std::shared_ptr<PyVolume>> volume(
      m, "Volume",
      "A float32 volume with its geometry; .array is a view (nz, ny, nx) without copy, every\n"
      "vector (spacing, origin) is (x, y, z).");
  def_init<PyVolume>(
      volume,
      "A Volume from an array (nz, ny, nx), copied (converted to float32 as Renderer says).",
      [](py::handle self, py::handle array, py::handle spacing, py::handle origin,
         py::handle direction) {
        require_uninitialised<PyVolume>(self, "fvr.Volume");
        install<PyVolume>(self, volume_from_array(array, spacing, origin, direction), "fvr.Volume");
      },
      "array"_a, "spacing"_a = py::none(), "origin"_a = py::none(), "direction"_a = py::none());
  def_getter<PyVolume>(volume, "array",
                       "The voxels (nz, ny, nx), C-contiguous float32: a view without copy that "
                       "keeps the Volume alive.",
                       [](PyVolume& p, py::handle self) { return volume_array(p, self); });
  def_method<PyVolume>(
      volume, "__array__",
      "The voxels as a NumPy array (a view unless dtype or copy asks otherwise).",
      [](py::handle self, py::handle dtype, py::handle copy) {
        py::array a = volume_array(self_of<PyVolume>(self, "fvr.Volume.__array__"), self);
        const bool want_copy = !copy.is_none() && arg_bool(copy, "copy");
        if (!dtype.is_none()) {
          try {
            return py::array(a.attr("astype")(dtype));
          } catch (py::error_already_set& e) {
            rethrow_python(e, "dtype must be a NumPy dtype");
          }
        }
        return want_copy ? py::array(a.attr("copy")()) : a;
      },
      "dtype"_a = py::none(), "copy"_a = py::none());
  def_getter<PyVolume>(volume, "shape", "(nz, ny, nx).", [](PyVolume& p, py::handle) {
    return py::make_tuple(p.volume.dims[2], p.volume.dims[1], p.volume.dims[0]);
  });
  def_getter<PyVolume>(volume, "spacing", "Voxel size along (x, y, z).",
                       [](PyVolume& p, py::handle) { return vec3_tuple(p.volume.spacing); });
  def_getter<PyVolume>(volume, "origin", "Physical position of voxel (0, 0, 0), (x, y, z).",
                       [](PyVolume& p, py::handle) { return vec3_tuple(p.volume.origin); });
  def_getter<PyVolume>(volume, "direction", "Header direction cosines (3, 3).",
                       [](PyVolume& p, py::handle) { return mat3_array(p.volume.direction); });
  def_getter<PyVolume>(volume, "format", "e.g. 'NRRD', 'array'.",
                       [](PyVolume& p, py::handle) { return p.info.format; });
  def_getter<PyVolume>(volume, "component_type", "The voxel type in the file, e.g. 'int16'.",
                       [](PyVolume& p, py::handle) { return p.info.component_type; });
  def_getter<PyVolume>(volume, "files", "Every file the read opened, header first.",
                       [](PyVolume& p, py::handle) { return files_tuple(p.info.files); });
  def_method<PyVolume>(volume, "__repr__", "", [](py::handle self) {
    if (!initialised(holder_of<PyVolume>(self)))
      return std::string("<fvr.Volume (not initialised)>");
    const PyVolume& p = self_of<PyVolume>(self, "fvr.Volume.__repr__");
    std::ostringstream os;
    const auto& v = p.volume;
    os << "Volume(shape=(" << v.dims[2] << ", " << v.dims[1] << ", " << v.dims[0] << "), spacing=("
       << v.spacing[0] << ", " << v.spacing[1] << ", " << v.spacing[2] << "), format='"
       << p.info.format << "', component_type='" << p.info.component_type << "')";
    return os.str();
  });
  def_method<PyVolume>(
      volume, "__reduce__", "Pickling and copying: the voxels, the geometry and the file info.",
      [](py::handle self) {
        PyVolume& p = self_of<PyVolume>(self, "fvr.Volume.__reduce__");
        // A function of fvr/__init__.py: pickle names functions by module and name, which it
        // cannot do for a pybind11 function.
        py::object make = py::module_::import("fvr").attr("_volume_from_state");
        py::list files;
        for (const auto& f : p.info.files) files.append(f);
        return py::make_tuple(
            make, py::make_tuple(volume_array(p, self), vec3_tuple(p.volume.spacing),
                                 vec3_tuple(p.volume.origin), mat3_array(p.volume.direction),
                                 p.info.format, p.info.component_type, files));
      });
  def_function(
      m, "_volume_from_state", "The inverse of Volume.__reduce__ (for pickle and copy).",
      [](py::handle array, py::handle spacing, py::handle origin, py::handle direction,
         py::handle format, py::handle component_type, py::handle files) {
        auto pv = volume_from_array(array, spacing, origin, direction);
        pv->info.format = arg_str(format, "format");
        pv->info.component_type = arg_str(component_type, "component_type");
        if (!PyList_Check(files.ptr()) && !PyTuple_Check(files.ptr()))
          bad("files", "a list of paths", files);
        for (const py::handle f : files) pv->info.files.push_back(arg_path(f, "files"));
        return pv;
      },
      "array"_a, "spacing"_a, "origin"_a, "direction"_a, "format"_a, "component_type"_a, "files"_a);

#if FVR_PYTHON_IO
  def_function(
      m, "read_volume",
      "Reads a volume as the command line does (NRRD, MetaImage, NIfTI, DICOM folder, TIFF,\n"
      "VTK, VTI, or 'phantom:NAME[:N]') into a fvr.Volume: .array (nz, ny, nx) float32.\n"
      "allow_external_data: let a header name data files outside its folder; timeout: seconds\n"
      "(None: 30 s plus 1 s per 50 MB).",
      [](py::handle path, py::handle allow_external_data, py::handle timeout) {
        const std::string p = arg_path(path);
        return read_any(p, read_options(allow_external_data, timeout));
      },
      "path"_a, py::kw_only(), "allow_external_data"_a = false, "timeout"_a = py::none());
  def_function(
      m, "read_volume_header",
      "Reads and checks only the header of a volume file (or DICOM folder), no voxels: a dict\n"
      "with format, component_type, components, shape (nz, ny, nx), spacing, origin, direction\n"
      "and files.",
      [](py::handle path, py::handle allow_external_data, py::handle timeout) {
        const std::string p = arg_path(path);
        const fvr::ReadOptions options = read_options(allow_external_data, timeout);
        fvr::VolumeHeader h;
        if (auto ph = phantom_path(p)) {
          h.dims = {ph->second, ph->second, ph->second};
          as_argument([&] { fvr::make_phantom(ph->first, h.dims, {1, 1, 1}); });  // the name
          h.info.format = "analytic phantom";
          h.info.component_type = "float32";
        } else {
          py::gil_scoped_release nogil;
          h = fvr::read_volume_header(p, options);
        }
        return header_dict(h);
      },
      "path"_a, py::kw_only(), "allow_external_data"_a = false, "timeout"_a = py::none());
  def_function(
      m, "release_protected_inputs",
      "Forgets the files read so far: fvr's writers refuse to replace any file this process has\n"
      "read (a volume, its detached data files), until this is called.",
      []() { fvr::release_protected_inputs(); });
  def_function(
      m, "read_raw",
      "Headerless raw voxels, x fastest; shape is (nz, ny, nx); dtype one of int8 uint8 int16\n"
      "uint16 int32 uint32 float32 float64.",
      [](py::handle path, py::handle shape, py::handle dtype, py::handle spacing,
         py::handle big_endian, py::handle header_bytes) {
        fvr::RawLayout layout;
        const std::string p = arg_path(path);
        layout.dims = arg_dims(shape, "shape");
        layout.voxel_type = arg_str(dtype, "dtype");
        layout.spacing = spacing.is_none() ? fvr::Vec3{1, 1, 1} : arg_spacing(spacing);
        layout.big_endian = arg_bool(big_endian, "big_endian");
        layout.header_bytes = static_cast<std::size_t>(
            arg_int(header_bytes, "header_bytes", 0, std::int64_t{1} << 62));
        checked_bytes(voxel_count(layout.dims, p), sizeof(float), p);
        auto pv = std::make_shared<PyVolume>();
        {
          py::gil_scoped_release nogil;
          pv->volume = fvr::read_raw(p, layout);
        }
        pv->info.format = "raw";
        pv->info.component_type = layout.voxel_type;
        return pv;
      },
      "path"_a, "shape"_a, "dtype"_a = "float32", "spacing"_a = py::none(), "big_endian"_a = false,
      "header_bytes"_a = 0);
  def_function(
      m, "write_volume",
      "Writes float32 NRRD, MetaImage, NIfTI or TIFF by extension (.raw: the voxels only).",
      [](py::handle path, py::handle volume, py::handle spacing) {
        const std::string p = arg_path(path);
        std::shared_ptr<PyVolume> pv;
        const PyVolume* v = nullptr;
        if (holder_of<PyVolume>(volume).inst) {
          v = &instance_of<PyVolume>(volume, "volume");
        } else {
          pv = volume_from_array(volume, spacing, py::none(), py::none());
          v = pv.get();
        }
        py::gil_scoped_release nogil;
        fvr::write_volume(v->volume, p);
      },
      "path"_a, "volume"_a, "spacing"_a = py::none());
  def_function(
      m, "write_image",
      "Writes an (H, W) image as float32 .nrrd/.nhdr/.mha/.mhd/.tif with its pixel size.",
      [](py::handle path, py::handle image, py::handle pixel) {
        const std::string p = arg_path(path);
        auto a = float_array(image, 2, "image");
        fvr::Image img;
        img.height = static_cast<int>(a.shape(0));
        img.width = static_cast<int>(a.shape(1));
        pixel_size(pixel, img.du, img.dv);
        img.pixels.assign(a.data(), a.data() + a.size());
        py::gil_scoped_release nogil;
        fvr::write_image(img, p);
      },
      "path"_a, "image"_a, "pixel"_a = 1.0);
  def_function(
      m, "write_stack", "Writes a (B, H, W) batch as one 3D float32 file (W x H x B).",
      [](py::handle path, py::handle stack, py::handle pixel) {
        const std::string p = arg_path(path);
        auto a = float_array(stack, 3, "stack");
        fvr::ImageStack s;
        s.count = static_cast<int>(a.shape(0));
        s.height = static_cast<int>(a.shape(1));
        s.width = static_cast<int>(a.shape(2));
        pixel_size(pixel, s.du, s.dv);
        s.pixels.assign(a.data(), a.data() + a.size());
        py::gil_scoped_release nogil;
        fvr::write_stack(s, p);
      },
      "path"_a, "stack"_a, "pixel"_a = 1.0);
  def_function(
      m, "write_png",
      "Writes display values in [0, 1] (H, W) as an 8- or 16-bit grey PNG, row 0 at the top.",
      [](py::handle path, py::handle values, py::handle bits) {
        const std::string p = arg_path(path);
        auto a = float_array(values, 2, "values");
        const int b = static_cast<int>(arg_int(bits, "bits", 8, 16));
        if (b != 8 && b != 16)
          throw ArgumentError("bits must be 8 or 16, got " + std::to_string(b));
        std::vector<float> v(a.data(), a.data() + a.size());
        const int w = static_cast<int>(a.shape(1)), h = static_cast<int>(a.shape(0));
        py::gil_scoped_release nogil;
        fvr::write_png(v, w, h, p, b);
      },
      "path"_a, "values"_a, "bits"_a = 8);
  def_function(
      m, "map_intensity",
      "Line integrals (H, W) to display values in [0, 1]: mode 'percentile' (or 'auto'),\n"
      "'scale' or 'window'; transmission first applies exp(-mu x).",
      [](py::handle image, py::handle mode, py::handle scale, py::handle window, py::handle level,
         py::handle p_low, py::handle p_high, py::handle transmission, py::handle mu,
         py::handle invert) {
        auto a = float_array(image, 2, "image");
        fvr::IntensityMap im;
        const std::string md = arg_str(mode, "mode");
        if (md == "percentile" || md == "auto")
          im.mode = fvr::MapMode::percentile;
        else if (md == "scale")
          im.mode = fvr::MapMode::scale;
        else if (md == "window")
          im.mode = fvr::MapMode::window;
        else
          throw ArgumentError("unknown intensity map '" + md.substr(0, 40) +
                              "': expected percentile, scale or window");
        im.scale = arg_real(scale, "scale");
        im.window = arg_real(window, "window");
        im.level = arg_real(level, "level");
        im.p_low = arg_real(p_low, "p_low");
        im.p_high = arg_real(p_high, "p_high");
        im.transmission = arg_bool(transmission, "transmission");
        im.mu = arg_real(mu, "mu");
        im.invert = arg_bool(invert, "invert");
        std::vector<float> px(a.data(), a.data() + a.size());
        for (float x : px)
          if (!std::isfinite(x)) throw ArgumentError("image has non-finite pixels");
        std::vector<float> y;
        {
          py::gil_scoped_release nogil;
          y = as_argument([&] { return fvr::map_intensity(px, im); });
        }
        py::array_t<float> r({a.shape(0), a.shape(1)});
        std::memcpy(r.mutable_data(), y.data(), y.size() * sizeof(float));
        return r;
      },
      "image"_a, "mode"_a = "percentile", "scale"_a = 1.0, "window"_a = 1.0, "level"_a = 0.5,
      "p_low"_a = 0.5, "p_high"_a = 99.5, "transmission"_a = false, "mu"_a = 1.0,
      "invert"_a = false);
#else
  auto io_stub = [&m](const char* name) { m.def(name, [](py::args, py::kwargs) { no_io(); }); };
  for (const char* name : {"read_volume", "read_volume_header", "release_protected_inputs",
                           "read_raw", "write_volume",
                           "write_image", "write_stack", "write_png", "map_intensity"})
    io_stub(name);
#endif

  // ---- phantoms ----
  py::class_<fvr::Phantom> phantom(m, "Phantom",
                                   "Gaussians and ellipsoids with exact line integrals.");
  def_init<fvr::Phantom>(
      phantom, "Not callable: phantoms come from fvr.make_phantom.", [](py::handle) {
        throw ArgumentError(
            "fvr.Phantom cannot be made directly: use fvr.make_phantom(name, shape)");
      });
  def_method<fvr::Phantom>(
      phantom, "value", "The phantom's value at a physical point (x, y, z).",
      [](py::handle self, py::handle x) {
        const fvr::Phantom& p = self_of<fvr::Phantom>(self, "fvr.Phantom.value");
        return p.value(arg_vec3(x, "point"));
      },
      "point"_a);
  def_method<fvr::Phantom>(
      phantom, "line_integral",
      "The exact integral along the line {point + t direction}; direction is a unit vector.",
      [](py::handle self, py::handle x, py::handle d) {
        const fvr::Phantom& p = self_of<fvr::Phantom>(self, "fvr.Phantom.line_integral");
        const fvr::Vec3 point = arg_vec3(x, "point");
        const fvr::Vec3 dir = arg_vec3(d, "direction");
        const double norm = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
        if (!(std::abs(norm - 1.0) <= 1e-6))
          throw ArgumentError("direction must be a unit vector, got length " +
                              std::to_string(norm));
        return p.line_integral(point, dir);
      },
      "point"_a, "direction"_a);
  def_getter<fvr::Phantom>(phantom, "gaussian_count", "How many Gaussians.",
                           [](const fvr::Phantom& p, py::handle) { return p.gaussians.size(); });
  def_getter<fvr::Phantom>(phantom, "ellipsoid_count", "How many ellipsoids.",
                           [](const fvr::Phantom& p, py::handle) { return p.ellipsoids.size(); });
  def_method<fvr::Phantom>(phantom, "__repr__", "", [](py::handle self) {
    if (!initialised(holder_of<fvr::Phantom>(self)))
      return std::string("<fvr.Phantom (not initialised)>");
    const fvr::Phantom& p = self_of<fvr::Phantom>(self, "fvr.Phantom.__repr__");
    return "Phantom(gaussians=" + std::to_string(p.gaussians.size()) +
           ", ellipsoids=" + std::to_string(p.ellipsoids.size()) + ")";
  });
  def_unpicklable<fvr::Phantom>(phantom);
  def_function(
      m, "make_phantom",
      "'gaussians', 'gaussians-box', 'shepp-logan' or 'shepp-logan-hard' (the same ellipsoids),\n"
      "fitted to a volume of this shape (nz, ny, nx) and spacing.",
      [](py::handle name, py::handle shape, py::handle spacing) {
        const std::string n = arg_str(name, "name");
        const fvr::Dims3 d = arg_dims(shape, "shape");
        const fvr::Vec3 sp = spacing.is_none() ? fvr::Vec3{1, 1, 1} : arg_spacing(spacing);
        return as_argument([&] { return fvr::make_phantom(n, d, sp); });
      },
      "name"_a, "shape"_a, "spacing"_a = py::none());
  def_function(
      m, "sample_phantom",
      "The phantom sampled at the voxel centres of a grid of this shape (nz, ny, nx).",
      [](py::handle phantom_obj, py::handle shape, py::handle spacing) {
        const fvr::Phantom& ph = instance_of<fvr::Phantom>(phantom_obj, "phantom");
        const fvr::Vec3 sp = spacing.is_none() ? fvr::Vec3{1, 1, 1} : arg_spacing(spacing);
        const fvr::Dims3 d = arg_dims(shape, "shape");
        checked_bytes(voxel_count(d, "the sampled phantom"), sizeof(float), "the sampled phantom");
        auto pv = std::make_shared<PyVolume>();
        {
          py::gil_scoped_release nogil;
          pv->volume = fvr::sample_phantom(ph, d, sp);
        }
        pv->info.format = "analytic phantom";
        pv->info.component_type = "float32";
        return pv;
      },
      "phantom"_a, "shape"_a, "spacing"_a = py::none());
  def_function(
      m, "analytic_projection",
      "Exact line integrals of the phantom: (3, 3) -> (H, W), (B, 3, 3) -> (B, H, W).",
      [](py::handle phantom_obj, py::handle rotations, py::handle detector_obj, py::handle centre) {
        const fvr::Phantom& ph = instance_of<fvr::Phantom>(phantom_obj, "phantom");
        bool single = false;
        std::vector<fvr::Mat3> views = parse_views(rotations, single);
        const fvr::Detector det = detector_arg(detector_obj);
        const fvr::Vec3 c = centre.is_none() ? fvr::Vec3{0, 0, 0} : arg_vec3(centre, "centre");
        const py::ssize_t h = det.height, w = det.width;
        checked_bytes(views.size() * static_cast<std::size_t>(h) * static_cast<std::size_t>(w),
                      2 * sizeof(float), "the projections");
        std::vector<py::ssize_t> shape = {h, w};
        if (!single) shape.insert(shape.begin(), static_cast<py::ssize_t>(views.size()));
        py::array_t<float> out(shape);
        float* o = out.mutable_data();
        {
          py::gil_scoped_release nogil;
          for (std::size_t i = 0; i < views.size(); ++i) {
            fvr::Image img = fvr::analytic_projection(ph, views[i], det, c);
            std::memcpy(o + i * img.pixels.size(), img.pixels.data(),
                        img.pixels.size() * sizeof(float));
          }
        }
        return out;
      },
      "phantom"_a, "rotations"_a, "detector"_a, "centre"_a = py::none());

  // ---- rendering ----
  py::class_<PyRenderer> renderer(
      m, "Renderer", "A prepared volume (the plan); render() gives any number of views.");
  def_renderer_init(renderer, std::make_index_sequence<kRendererOptionCount>());
  def_method<PyRenderer>(
      renderer, "render",
      "One rotation (3, 3) -> image (H, W) float32; a batch (B, 3, 3) -> (B, H, W).\n"
      "out: a float32 C-contiguous NumPy array of that shape, or (cuda backend) a CUDA\n"
      "array with __cuda_array_interface__ (PyTorch, CuPy), written in place and returned.\n"
      "device='cuda' (cuda backend): return a DeviceArray (DLPack, CUDA array interface).\n"
      "Every view is validated first: on error nothing is written.",
      [](py::handle self, py::handle rotations, py::handle out, py::handle device) {
        return self_of<PyRenderer>(self, "fvr.Renderer.render").render(rotations, out, device);
      },
      "rotations"_a, py::kw_only(), "out"_a = py::none(), "device"_a = py::none());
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
  def_method<DeviceArray>(device_array, "__dlpack_device__", "(kDLCUDA, 0).", [](py::handle self) {
    self_of<DeviceArray>(self, "fvr.DeviceArray.__dlpack_device__");
    return py::make_tuple(static_cast<int>(kDLCUDA), 0);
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
              arg_int((*d)[1], "dl_device", 0, 1 << 20) != 0)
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
#endif
  for (py::handle cls :
       {py::handle(detector), py::handle(volume), py::handle(phantom), py::handle(renderer)})
    seal(cls);
}
