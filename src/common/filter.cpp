#include "fvr/filter.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "fvr/error.hpp"

namespace fvr {

namespace {
double default_width(FilterKind k) {
  switch (k) {
    case FilterKind::nearest: return 1;
    case FilterKind::trilinear: return 2;
    case FilterKind::hamming_sinc: return 5;
    case FilterKind::cubic: return 4;
    case FilterKind::kaiser_bessel: return 6;
  }
  return 2;
}
bool has_width(FilterKind k) {
  return k == FilterKind::hamming_sinc || k == FilterKind::kaiser_bessel;
}
double parse_number(const std::string& s, const std::string& all) {
  try {
    std::size_t used = 0;
    double v = std::stod(s, &used);
    if (used == s.size() && std::isfinite(v)) return v;
  } catch (const std::exception&) {
  }
  throw Error("bad filter '" + all + "': '" + s + "' is not a number");
}
}  // namespace

FilterSpec parse_filter(const std::string& text) {
  std::string t = text;
  std::transform(t.begin(), t.end(), t.begin(), [](unsigned char c) { return std::tolower(c); });
  std::vector<std::string> parts;
  std::stringstream ss(t);
  for (std::string p; std::getline(ss, p, ':');) parts.push_back(p);
  if (parts.empty()) throw Error("empty filter name");
  FilterSpec f;
  const std::string& n = parts[0];
  if (n == "nearest" || n == "point") f.kind = FilterKind::nearest;
  else if (n == "trilinear" || n == "linear") f.kind = FilterKind::trilinear;
  else if (n == "sinc" || n == "hamming" || n == "hamming-sinc") f.kind = FilterKind::hamming_sinc;
  else if (n == "cubic" || n == "bspline") f.kind = FilterKind::cubic;
  else if (n == "kb" || n == "kaiser-bessel" || n == "kaiser") f.kind = FilterKind::kaiser_bessel;
  else
    throw Error("unknown filter '" + text +
                "': expected nearest, trilinear, sinc[:width], cubic or kb[:width[:beta]]");
  std::size_t max_parts = f.kind == FilterKind::kaiser_bessel ? 3 : has_width(f.kind) ? 2 : 1;
  if (parts.size() > max_parts) throw Error("filter '" + text + "' takes fewer parameters");
  if (parts.size() > 1) f.width = parse_number(parts[1], text);
  if (parts.size() > 2) f.beta = parse_number(parts[2], text);
  resolve_filter(f, 2.0);  // reject bad widths now
  return f;
}

std::string filter_name(const FilterSpec& f) {
  FilterParams p = resolve_filter(f, 2.0);
  std::ostringstream os;
  switch (f.kind) {
    case FilterKind::nearest: return "nearest";
    case FilterKind::trilinear: return "trilinear";
    case FilterKind::cubic: return "cubic";
    case FilterKind::hamming_sinc: os << "sinc:" << p.width; return os.str();
    case FilterKind::kaiser_bessel:
      os << "kb:" << p.width;
      if (f.beta > 0) os << ":" << f.beta;
      return os.str();
  }
  return "?";
}

std::vector<FilterKind> all_filter_kinds() {
  return {FilterKind::nearest, FilterKind::trilinear, FilterKind::hamming_sinc, FilterKind::cubic,
          FilterKind::kaiser_bessel};
}

FilterParams resolve_filter(const FilterSpec& f, double pad) {
  FilterParams p;
  p.kind = f.kind;
  double w = (has_width(f.kind) && f.width > 0) ? f.width : default_width(f.kind);
  if (has_width(f.kind) && f.width != 0 && (!(f.width >= 2) || f.width > 16))
    throw Error("filter width must be between 2 and 16, got " + std::to_string(f.width));
  p.width = static_cast<float>(w);
  p.taps = static_cast<int>(std::ceil(w - 1e-9));
  if (f.kind == FilterKind::kaiser_bessel) {
    double beta = f.beta;
    if (beta == 0) {
      double s = std::max(pad, 1.0);
      double b2 = w * w / (s * s) * (s - 0.5) * (s - 0.5) - 0.8;
      beta = 3.14159265358979323846 * std::sqrt(std::max(b2, 0.1));
    }
    if (!(beta > 0) || beta > 80) throw Error("Kaiser-Bessel beta must be in (0, 80]");
    p.beta = static_cast<float>(beta);
  }
  return p;
}

}  // namespace fvr
