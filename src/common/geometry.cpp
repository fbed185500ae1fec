#include "fvr/geometry.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "fvr/error.hpp"
#include "fvr/volume.hpp"

namespace fvr {

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string format_matrix(const Mat3& r) {
  std::ostringstream os;
  os.precision(6);
  os << "[";
  for (int i = 0; i < 9; ++i) os << (i ? (i % 3 ? ", " : "; ") : "") << r[i];
  os << "]";
  return os.str();
}
}  // namespace

Mat3 multiply(const Mat3& a, const Mat3& b) {
  Mat3 c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) c[3 * i + j] += a[3 * i + k] * b[3 * k + j];
  return c;
}

Mat3 transpose(const Mat3& a) {
  return {a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]};
}

double determinant(const Mat3& a) {
  return a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6]) +
         a[2] * (a[3] * a[7] - a[4] * a[6]);
}

void validate_rotation(const Mat3& r, double tol) {
  for (double x : r)
    if (!std::isfinite(x)) throw Error("invalid rotation " + format_matrix(r) + ": not finite");
  Mat3 rtr = multiply(transpose(r), r);
  double dev = 0.0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) dev = std::max(dev, std::fabs(rtr[3 * i + j] - (i == j ? 1.0 : 0.0)));
  if (dev > tol)
    throw Error("invalid rotation " + format_matrix(r) + ": not orthonormal (|R^T R - I| = " +
                std::to_string(dev) + ")");
  double det = determinant(r);
  if (std::fabs(det - 1.0) > tol)
    throw Error("invalid rotation " + format_matrix(r) + ": determinant " + std::to_string(det) +
                ", must be +1 (a reflection is not a rotation)");
}

Mat3 rotation_x(double deg) {
  double c = std::cos(deg * kDeg), s = std::sin(deg * kDeg);
  return {1, 0, 0, 0, c, -s, 0, s, c};
}
Mat3 rotation_y(double deg) {
  double c = std::cos(deg * kDeg), s = std::sin(deg * kDeg);
  return {c, 0, s, 0, 1, 0, -s, 0, c};
}
Mat3 rotation_z(double deg) {
  double c = std::cos(deg * kDeg), s = std::sin(deg * kDeg);
  return {c, -s, 0, s, c, 0, 0, 0, 1};
}

Mat3 rotation_from_azimuth_elevation(double azimuth_deg, double elevation_deg, double roll_deg) {
  return multiply(multiply(rotation_y(azimuth_deg), rotation_x(elevation_deg)),
                  rotation_z(roll_deg));
}

Mat3 rotation_from_euler_zyz(double alpha_deg, double beta_deg, double gamma_deg) {
  return multiply(multiply(rotation_z(alpha_deg), rotation_y(beta_deg)), rotation_z(gamma_deg));
}

Mat3 rotation_for_axis(const std::string& axis) {
  std::string a = axis;
  bool reverse = false;
  if (!a.empty() && (a[0] == '-' || a[0] == '+')) {
    reverse = a[0] == '-';
    a = a.substr(1);
  }
  std::transform(a.begin(), a.end(), a.begin(), [](unsigned char c) { return std::tolower(c); });
  Mat3 r;
  if (a == "z")
    r = {1, 0, 0, 0, 1, 0, 0, 0, 1};  // u = x, v = y, ray = +z
  else if (a == "y")
    r = {1, 0, 0, 0, 0, -1, 0, 1, 0};  // u = x, v = z, ray = -y
  else if (a == "x")
    r = {0, 0, 1, 1, 0, 0, 0, 1, 0};  // u = y, v = z, ray = +x
  else
    throw Error("unknown axis '" + axis + "': expected x, y, z, -x, -y or -z");
  if (reverse)  // negate u and the ray: still a rotation
    for (int i = 0; i < 3; ++i) {
      r[3 * i + 0] = -r[3 * i + 0];
      r[3 * i + 2] = -r[3 * i + 2];
    }
  return r;
}

Mat3 grid_rotation_from_world(const Mat3& direction, const Mat3& r_world) {
  Mat3 r = multiply(transpose(direction), r_world);
  if (determinant(r) < 0)
    throw Error("the header's direction matrix is a reflection; flip a view axis to use world "
                "coordinates");
  validate_rotation(r, 1e-4);
  return r;
}

std::vector<Mat3> turntable(int n_views, double elevation_deg) {
  if (n_views <= 0) throw Error("a turntable needs at least one view, got " + std::to_string(n_views));
  std::vector<Mat3> out;
  out.reserve(static_cast<std::size_t>(n_views));
  for (int i = 0; i < n_views; ++i)
    out.push_back(rotation_from_azimuth_elevation(360.0 * i / n_views, elevation_deg));
  return out;
}

std::vector<Mat3> read_rotations(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw Error("cannot open rotation file '" + path + "'");
  std::vector<double> numbers;
  std::string line;
  int line_no = 0;
  while (std::getline(f, line)) {
    ++line_no;
    if (auto h = line.find('#'); h != std::string::npos) line.resize(h);
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream is(line);
    std::string tok;
    while (is >> tok) {
      try {
        std::size_t used = 0;
        double v = std::stod(tok, &used);
        if (used != tok.size()) throw std::invalid_argument(tok);
        numbers.push_back(v);
      } catch (const std::exception&) {
        throw Error("rotation file '" + path + "' line " + std::to_string(line_no) +
                    ": not a number: '" + tok + "'");
      }
    }
  }
  if (numbers.empty()) throw Error("rotation file '" + path + "' holds no rotations");
  if (numbers.size() % 9)
    throw Error("rotation file '" + path + "' holds " + std::to_string(numbers.size()) +
                " numbers, not a multiple of 9 (one row-major 3x3 matrix per view)");
  std::vector<Mat3> out(numbers.size() / 9);
  for (std::size_t v = 0; v < out.size(); ++v) {
    std::copy_n(numbers.begin() + static_cast<std::ptrdiff_t>(9 * v), 9, out[v].begin());
    try {
      validate_rotation(out[v], 1e-5);
    } catch (const Error& e) {
      throw Error("rotation file '" + path + "' view " + std::to_string(v) + ": " + e.what());
    }
  }
  return out;
}

Detector resolve_detector(const Detector& d, const Volume& v) {
  if (d.width < 0 || d.height < 0) throw Error("detector size must be positive");
  if (d.du < 0 || d.dv < 0 || !std::isfinite(d.du) || !std::isfinite(d.dv))
    throw Error("detector pixel spacing must be positive and finite");
  Detector r = d;
  double smin = std::min({v.spacing[0], v.spacing[1], v.spacing[2]});
  if (r.du == 0 && r.dv == 0) r.du = r.dv = smin;
  else if (r.du == 0) r.du = r.dv;
  else if (r.dv == 0) r.dv = r.du;
  Vec3 ext = physical_extent(v);
  double emax = std::max({ext[0], ext[1], ext[2]});
  if (r.width == 0) r.width = static_cast<int>(std::ceil(emax / r.du - 1e-9));
  if (r.height == 0) r.height = static_cast<int>(std::ceil(emax / r.dv - 1e-9));
  if (r.width > 16384 || r.height > 16384)
    throw Error("detector of " + std::to_string(r.width) + " x " + std::to_string(r.height) +
                " pixels is too large (at most 16384 per side)");
  return r;
}

}  // namespace fvr
