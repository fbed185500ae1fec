// Line integrals to [0, 1] display values (see IntensityMap in image.hpp).
#include <algorithm>
#include <cmath>
#include <cstdlib>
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

// Option text for a message: at most 60 printable characters, quoted.
std::string quoted(const std::string& s) {
  std::string out = "'";
  for (std::size_t i = 0; i < s.size() && i < 60; ++i)
    out += (s[i] >= 0x20 && s[i] < 0x7f) ? s[i] : '?';
  return out + (s.size() > 60 ? "...'" : "'");
}

// `count` comma-separated plain decimal numbers (no blanks, hex, inf or nan; at most 32
// characters each) of a mapping's parameters.
std::vector<double> map_numbers(const std::string& text, std::size_t count,
                                const std::string& what) {
  auto bad = [&] {
    return ArgumentError("mapping " + what + ": expected " + std::to_string(count) +
                         (count == 1 ? " number" : " comma-separated numbers") + ", got " +
                         quoted(text));
  };
  std::vector<double> out;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string item = text.substr(start, comma - start);
    if (item.empty() || item.size() > 32 ||
        item.find_first_not_of("0123456789+-.eE") != std::string::npos || out.size() == count)
      throw bad();
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (end != item.c_str() + item.size() || !std::isfinite(v)) throw bad();
    out.push_back(v);
    start = comma + 1;
  }
  if (out.size() != count) throw bad();
  return out;
}

}  // namespace

IntensityMap parse_intensity_map(const std::string& text) {
  // Bounds that keep every derived factor (1/W, L/W) finite in float, where the viewer's
  // shader applies them.
  constexpr double kMin = 1e-9, kMax = 1e15;
  IntensityMap m;
  std::string kind = text, rest;
  const auto c = text.find(':');
  if (c != std::string::npos) {
    kind = text.substr(0, c);
    rest = text.substr(c + 1);
  }
  if (kind == "auto" || kind == "percentile") {
    m.mode = MapMode::percentile;
    if (c != std::string::npos) {
      std::vector<double> p = map_numbers(rest, 2, kind + ":LO,HI");
      if (!(p[0] >= 0 && p[0] < p[1] && p[1] <= 100))
        throw ArgumentError("mapping " + kind +
                            ":LO,HI: need 0 <= LO < HI <= 100 (percentiles), got " + quoted(rest));
      m.p_low = p[0];
      m.p_high = p[1];
    }
  } else if (kind == "scale") {
    m.mode = MapMode::scale;
    m.scale = map_numbers(rest, 1, "scale:K")[0];
    if (!(std::fabs(m.scale) >= kMin && std::fabs(m.scale) <= kMax))
      throw ArgumentError("mapping scale:K: |K| must be from 1e-9 to 1e15, got " + quoted(rest));
  } else if (kind == "window") {
    std::vector<double> w = map_numbers(rest, 2, "window:W,L");
    if (!(w[0] >= kMin && w[0] <= kMax))
      throw ArgumentError("mapping window:W,L: the width W must be from 1e-9 to 1e15, got " +
                          quoted(rest));
    if (!(std::fabs(w[1]) <= kMax))
      throw ArgumentError("mapping window:W,L: the level L must be within +-1e15, got " +
                          quoted(rest));
    m.mode = MapMode::window;
    m.window = w[0];
    m.level = w[1];
  } else {
    throw ArgumentError("unknown mapping " + quoted(text) +
                        ": expected auto[:LO,HI], scale:K or window:W,L");
  }
  return m;
}

IntensityTransform resolve_intensity_map(const std::vector<float>& pixels, const IntensityMap& m) {
  if (m.transmission && !std::isfinite(m.mu))
    throw ArgumentError("intensity map: transmission mu must be finite");
  if (m.mode == MapMode::scale && !std::isfinite(m.scale))
    throw ArgumentError("intensity map: scale must be finite");
  if (m.mode == MapMode::window &&
      !(std::isfinite(m.window) && m.window > 0 && std::isfinite(m.level)))
    throw ArgumentError("intensity map: window must be positive and finite, level finite");
  if (m.mode == MapMode::percentile && !(m.p_low >= 0 && m.p_high <= 100 && m.p_low < m.p_high))
    throw ArgumentError("intensity map: percentiles must satisfy 0 <= low < high <= 100 (got " +
                        std::to_string(m.p_low) + ", " + std::to_string(m.p_high) + ")");

  // y = clamp(a * t + b) for every mode; `constant` marks a percentile range of zero width.
  IntensityTransform t;
  t.transmission = m.transmission;
  t.mu = m.mu;
  t.invert = m.invert;
  switch (m.mode) {
    case MapMode::scale:
      t.a = m.scale;
      break;
    case MapMode::window:
      t.a = 1.0 / m.window;
      t.b = -(m.level - m.window / 2) / m.window;
      break;
    case MapMode::percentile: {
      if (pixels.empty()) break;
      std::vector<double> work(pixels.begin(), pixels.end());
      if (m.transmission)
        for (double& v : work) v = std::exp(-m.mu * v);
      const double lo = percentile(work, m.p_low), hi = percentile(work, m.p_high);
      if (hi > lo) {
        t.a = 1.0 / (hi - lo);
        t.b = -lo / (hi - lo);
      } else {
        t.constant = true;  // a constant image has no range to stretch: it maps to 0
      }
      break;
    }
  }
  return t;
}

float apply_intensity_transform(const IntensityTransform& t, float x) {
  double v = t.transmission ? std::exp(-t.mu * static_cast<double>(x)) : static_cast<double>(x);
  double y = t.constant ? 0.0 : clamp01(t.a * v + t.b);
  if (t.invert) y = 1.0 - y;
  return static_cast<float>(y);
}

std::vector<float> map_intensity(const std::vector<float>& pixels, const IntensityMap& m) {
  const IntensityTransform t = resolve_intensity_map(pixels, m);
  std::vector<float> out(pixels.size());
  for (std::size_t i = 0; i < pixels.size(); ++i) out[i] = apply_intensity_transform(t, pixels[i]);
  return out;
}

}  // namespace fvr
