#pragma once
// Arcball rotation (Shoemake's virtual sphere), pure math: no GL, testable on its own.
//
// Screen frame: x to the right, y down (window pixels, as GLFW reports them), z into the screen.
// fvr's image is shown with row 0 at the top, so this frame is the view's own (u, v, ray): a
// vector s in screen coordinates is R * s in the volume's axes.
//
// The sphere has its centre at the window centre and a radius of half the smaller window side.
// A window point inside the circle lies on the sphere's front half (z <= 0, toward the viewer);
// one outside lies on the rim. A drag from p0 to p1 turns the volume by the rotation Q that
// takes the sphere point under p0 to the one under p1 (the shortest arc: the point grabbed stays
// under the cursor). What the viewer sees in screen coordinates turns by Q, so the view becomes
//   R' = R * Q^T.
// Example (tested): from the identity view, a drag from the centre to the right by r sin(theta)
// gives R' = Ry(theta), which is `fvr render --view THETA,0`.
#include <algorithm>
#include <cmath>

#include "fvr/types.hpp"

namespace fvr::viewer {

/// The point of the arcball sphere under window point (px, py) of a window w x h.
inline Vec3 arcball_point(double px, double py, double w, double h) {
  const double r = 0.5 * std::min(w, h);
  const double x = (px - 0.5 * w) / r, y = (py - 0.5 * h) / r;
  const double d2 = x * x + y * y;
  if (d2 <= 1.0) return {x, y, -std::sqrt(1.0 - d2)};
  const double d = std::sqrt(d2);
  return {x / d, y / d, 0.0};
}

/// Rotation about the unit `axis` by `angle` radians (right-handed), row-major.
inline Mat3 axis_angle_rotation(const Vec3& axis, double angle) {
  const double c = std::cos(angle), s = std::sin(angle), t = 1.0 - c;
  const double x = axis[0], y = axis[1], z = axis[2];
  return {t * x * x + c,     t * x * y - s * z, t * x * z + s * y, t * x * y + s * z, t * y * y + c,
          t * y * z - s * x, t * x * z - s * y, t * y * z + s * x, t * z * z + c};
}

/// The shortest-arc rotation taking unit vector a to unit vector b (identity when they agree;
/// for opposite vectors, a half turn about an axis perpendicular to a).
inline Mat3 rotation_between(const Vec3& a, const Vec3& b) {
  Vec3 axis{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  const double s = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  const double c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  if (s < 1e-12) {
    if (c > 0) return identity3();
    // Opposite: any axis perpendicular to a.
    axis = std::abs(a[0]) < 0.9 ? Vec3{0, -a[2], a[1]} : Vec3{a[2], 0, -a[0]};
    const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    for (double& v : axis) v /= n;
    return axis_angle_rotation(axis, M_PI);
  }
  for (double& v : axis) v /= s;
  return axis_angle_rotation(axis, std::atan2(s, c));
}

/// The view after a drag from (x0, y0) to (x1, y1) in a w x h window, starting from view `r`:
/// R' = R * Q^T (see the top of this file). The result is re-orthonormalised, so that long
/// sequences of drags stay proper rotations.
Mat3 arcball_drag(const Mat3& r, double x0, double y0, double x1, double y1, double w, double h);

/// Gram-Schmidt on the columns, keeping det +1.
inline Mat3 orthonormalise(const Mat3& m) {
  Vec3 c0{m[0], m[3], m[6]}, c1{m[1], m[4], m[7]};
  auto dot = [](const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
  auto normalise = [&](Vec3& a) {
    const double n = std::sqrt(dot(a, a));
    for (double& v : a) v /= n;
  };
  normalise(c0);
  const double p = dot(c0, c1);
  for (int i = 0; i < 3; ++i) c1[i] -= p * c0[i];
  normalise(c1);
  const Vec3 c2{c0[1] * c1[2] - c0[2] * c1[1], c0[2] * c1[0] - c0[0] * c1[2],
                c0[0] * c1[1] - c0[1] * c1[0]};
  return {c0[0], c1[0], c2[0], c0[1], c1[1], c2[1], c0[2], c1[2], c2[2]};
}

inline Mat3 arcball_drag(const Mat3& r, double x0, double y0, double x1, double y1, double w,
                         double h) {
  const Mat3 q = rotation_between(arcball_point(x0, y0, w, h), arcball_point(x1, y1, w, h));
  Mat3 out{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += r[3 * i + k] * q[3 * j + k];  // (R Q^T)_ij
      out[3 * i + j] = s;
    }
  return orthonormalise(out);
}

/// Display zoom after `steps` wheel notches (positive: in), 1.25x a notch, within [1/16, 64].
inline double zoom_after_scroll(double zoom, double steps) {
  return std::clamp(zoom * std::pow(1.25, steps), 1.0 / 16, 64.0);
}

}  // namespace fvr::viewer
