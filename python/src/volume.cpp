// fvr.Volume: a float32 volume with its geometry, from a NumPy array or a file (io.cpp); its
// .array is a view of the voxels without copy.
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "bind.hpp"

using namespace pybind11::literals;

namespace fvr::python {
namespace {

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

}  // namespace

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

namespace {

// A zero-copy NumPy view of the volume's voxels; the Volume object stays alive as its base.
py::array volume_array(PyVolume& pv, py::handle self) {
  fvr::Volume& v = pv.volume;
  const py::ssize_t nx = v.dims[0], ny = v.dims[1], nz = v.dims[2];
  const py::ssize_t f = sizeof(float);
  return py::array_t<float>({nz, ny, nx}, {ny * nx * f, nx * f, f}, v.data.data(), self);
}

}  // namespace

py::tuple files_tuple(const std::vector<std::string>& files) {
  py::tuple t(files.size());
  for (std::size_t i = 0; i < files.size(); ++i)
    t[i] = py::reinterpret_steal<py::object>(PyUnicode_DecodeFSDefaultAndSize(
        files[i].data(), static_cast<Py_ssize_t>(files[i].size())));
  return t;
}

void bind_volume(py::module_& m) {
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
}

}  // namespace fvr::python
