// fvr._fvr: the Python binding of the fvr library (pybind11). It talks to the public API only
// (include/fvr/; device buffers, pointers and streams through fvr/cuda.hpp).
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
//    converted by the functions of bind.hpp (see "arguments" there), and no function trusts a
//    bound object to have been initialised (see "bound objects" there).
//
// This file assembles the module: one bind_<part> per file of python/src (bind.hpp lists them),
// in the order of the module's attributes.
#include <filesystem>
#include <new>
#include <stdexcept>
#include <string>
#include <system_error>

#include "bind.hpp"

using namespace pybind11::literals;

namespace fvr::python {
namespace {

// What this build has (version, CUDA, file formats, devices), and _raise_cpp for the tests of
// the exception translation.
void bind_build(py::module_& m) {
  m.attr("__version__") = FVR_VERSION;
  m.attr("has_cuda") = static_cast<bool>(FVR_HAVE_CUDA);
  m.attr("has_io") = static_cast<bool>(FVR_PYTHON_IO);

  def_function(m, "build_info",
               "What was compiled in (FFTW, ITK, CUDA, ...) and what devices are present.",
               [] { return fvr::build_info(); });
  def_function(m, "cuda_device_count",
               "How many CUDA devices there are (0 without the CUDA backend, a driver or a GPU);\n"
               "Renderer(..., backend='cuda', device=i) renders on device i.",
               [] { return fvr::cuda::device_count(); });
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
}

}  // namespace
}  // namespace fvr::python

PYBIND11_MODULE(_fvr, m) {
  using namespace fvr::python;
  m.doc() = "fvr: Fourier volume rendering of parallel X-ray projections (C++ core).";
  // Docstrings carry text signatures of their own (see define()).
  py::options module_options;
  module_options.disable_function_signatures();

  bind_errors(m);
  bind_build(m);
  bind_geometry(m);
  bind_volume(m);
  bind_io(m);
  bind_phantom(m);
  bind_renderer(m);
  bind_devices(m);  // seals fvr.DeviceArray itself
  for (const char* name : {"Detector", "Volume", "Phantom", "Renderer"}) seal(m.attr(name));
}
