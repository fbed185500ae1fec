// Line integrals to [0, 1] display values (see IntensityMap in image.hpp).
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "fvr/error.hpp"
#include "fvr/image.hpp"

namespace fvr {
namespace {

// Linear interpolation between the order statistics around p/100 * (n - 1), as numpy does.
// `work` is reordered.
double percentile(std::vector<double>& work, double p) {
  const double pos = p / 100.0 * static_cast<double>(work.size() - 1);
  const auto k = static_cast<std::size_t>(std::floor(pos));
  const auto kth = work.begin() + static_cast<std::ptrdiff_t>(k);
  std::nth_element(work.begin(), kth, work.end());
  const double lo = *kth;
  if (k + 1 >= work.size()) return lo;
  const double hi = *std::min_element(kth + 1, work.end());
  return lo + (pos - static_cast<double>(k)) * (hi - lo);
}

double clamp01(double y) { return y > 0.0 ? (y < 1.0 ? y : 1.0) : 0.0; }

}  // namespace

std::vector<float> map_intensity(const std::vector<float>& pixels, const IntensityMap& m) {
  if (m.transmission && !std::isfinite(m.mu))
    throw Error("intensity map: transmission mu must be finite");
  if (m.mode == MapMode::scale && !std::isfinite(m.scale))
    throw Error("intensity map: scale must be finite");
  if (m.mode == MapMode::window &&
      !(std::isfinite(m.window) && m.window > 0 && std::isfinite(m.level)))
    throw Error("intensity map: window must be positive and finite, level finite");
  if (m.mode == MapMode::percentile && !(m.p_low >= 0 && m.p_high <= 100 && m.p_low < m.p_high))
    throw Error("intensity map: percentiles must satisfy 0 <= low < high <= 100 (got " +
                std::to_string(m.p_low) + ", " + std::to_string(m.p_high) + ")");

  std::vector<double> x(pixels.begin(), pixels.end());
  if (m.transmission)
    for (double& v : x) v = std::exp(-m.mu * v);

  // y = clamp(a * x + b) for every mode; `flat` marks a percentile range of zero width.
  double a = 1.0, b = 0.0;
  bool flat = false;
  switch (m.mode) {
    case MapMode::scale:
      a = m.scale;
      break;
    case MapMode::window:
      a = 1.0 / m.window;
      b = -(m.level - m.window / 2) / m.window;
      break;
    case MapMode::percentile: {
      if (x.empty()) break;
      std::vector<double> work = x;
      const double lo = percentile(work, m.p_low), hi = percentile(work, m.p_high);
      if (hi > lo) {
        a = 1.0 / (hi - lo);
        b = -lo / (hi - lo);
      } else {
        flat = true;  // a constant image has no range to stretch: it maps to 0
      }
      break;
    }
  }

  std::vector<float> out(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    double y = flat ? 0.0 : clamp01(a * x[i] + b);
    if (m.invert) y = 1.0 - y;
    out[i] = static_cast<float>(y);
  }
  return out;
}

}  // namespace fvr
