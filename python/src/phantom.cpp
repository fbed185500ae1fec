// fvr.Phantom: analytic phantoms (Gaussians, ellipsoids) with exact line integrals, sampled into
// volumes or projected exactly (the references the tests compare renders with).
#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "bind.hpp"

using namespace pybind11::literals;

namespace fvr::python {

template <>
struct Bound<fvr::Phantom> {
  static constexpr const char* name = "Phantom";
  static constexpr const char* make = "fvr.make_phantom(name, shape)";
};

namespace {

fvr::Detector detector_arg(py::handle d) {
  const fvr::Detector& det = instance_of<fvr::Detector>(d, "detector");
  if (det.width <= 0 || det.height <= 0 || !(det.du > 0) || !(det.dv > 0))
    throw ArgumentError("detector must have every field set (width, height, du, dv positive)");
  return det;
}

}  // namespace

void bind_phantom(py::module_& m) {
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
}

}  // namespace fvr::python
