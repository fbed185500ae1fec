// fvr.Error and its subclasses: the Python classes, made at import, and the translation of
// every C++ exception that reaches Python into one of them, with one line.
#include <exception>
#include <filesystem>
#include <ios>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

#include "bind.hpp"

namespace fvr::python {
namespace {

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
  std::string out = foreign ? fvr::clean_library_message(text) : fvr::one_line_message(text);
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

}  // namespace

[[noreturn]] void rethrow_python(py::error_already_set& e, const std::string& context) {
  if (!e.matches(PyExc_Exception)) throw;
  if (PyObject_IsInstance(e.value().ptr(), py_errors().error) == 1) throw;
  if (e.matches(PyExc_MemoryError)) throw fvr::MemoryError(context + ": not enough memory");
  throw ArgumentError(context + " (" + python_message(e) + ")");
}

void bind_errors(py::module_& m) {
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
}

}  // namespace fvr::python
