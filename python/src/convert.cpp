// The conversions of Python arguments, the checks of bound objects and the signatures of the
// definitions declared in bind.hpp, as far as they are not templates.
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "bind.hpp"

using namespace pybind11::literals;

namespace fvr::python {

// ---- arguments -------------------------------------------------------------------------------

static std::string type_name(py::handle h) { return Py_TYPE(h.ptr())->tp_name; }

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

static py::module_ numpy() { return py::module_::import("numpy"); }

static bool is_numpy_bool(py::handle h) {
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

double arg_real(py::handle h, const std::string& what, bool finite) {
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

std::string arg_path(py::handle h, const std::string& what) {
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

std::size_t checked_bytes(std::size_t n, std::size_t size, const std::string& what) {
  if (size != 0 && n > std::numeric_limits<std::size_t>::max() / size)
    throw fvr::MemoryError(what + " needs more memory than can be addressed");
  const std::size_t bytes = n * size;
  if (bytes >= (std::size_t{64} << 20)) fvr::require_host_memory(bytes, what);
  return bytes;
}

// A real array of the given shape (-1: any length) as float64, C order.
static py::array doubles_of_shape(py::handle h, const std::string& what, const std::string& expect,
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

fvr::Vec3 arg_spacing(py::handle h, const std::string& what) {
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

std::vector<fvr::Mat3> parse_views(py::handle obj, bool& single, const std::string& what) {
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

// ---- bound objects ---------------------------------------------------------------------------

bool initialised(const py::detail::value_and_holder& v_h) {
  return v_h.inst && v_h.holder_constructed() && v_h.value_ptr();
}

void seal(py::handle cls) {
#ifdef Py_TPFLAGS_IMMUTABLETYPE
  reinterpret_cast<PyTypeObject*>(cls.ptr())->tp_flags |= Py_TPFLAGS_IMMUTABLETYPE;
  PyType_Modified(reinterpret_cast<PyTypeObject*>(cls.ptr()));
#else
  (void)cls;
#endif
}

// ---- definitions -----------------------------------------------------------------------------

static std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(' ');
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(' ') - b + 1);
}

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

}  // namespace fvr::python
