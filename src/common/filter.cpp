#include "fvr/filter.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <sstream>

#include "common/filter_math.hpp"
#include "fvr/error.hpp"

namespace fvr {

namespace {
double default_width(FilterKind k) {
  switch (k) {
    case FilterKind::nearest:
      return 1;
    case FilterKind::trilinear:
      return 2;
    case FilterKind::hamming_sinc:
      return 5;
    case FilterKind::cubic:
      return 4;
    case FilterKind::kaiser_bessel:
      return 5;
  }
  return 2;
}
bool has_width(FilterKind k) {
  return k == FilterKind::hamming_sinc || k == FilterKind::kaiser_bessel;
}
// Option text for a message: at most 60 printable characters, quoted.
std::string quoted(const std::string& s) {
  std::string out = "'";
  for (std::size_t i = 0; i < s.size() && i < 60; ++i)
    out += (s[i] >= 0x20 && s[i] < 0x7f) ? s[i] : '?';
  return out + (s.size() > 60 ? "...'" : "'");
}

// A plain decimal number (no blanks, hex, inf or nan; at most 32 characters), else nullopt.
std::optional<double> decimal(const std::string& s) {
  if (s.empty() || s.size() > 32 || s.find_first_not_of("0123456789+-.eE") != std::string::npos)
    return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}
}  // namespace

FilterSpec parse_filter(const std::string& text) {
  const char* usage = "expected nearest, trilinear, sinc[:WIDTH], cubic or kb[:WIDTH[:BETA]]";
  std::string t = text;
  std::transform(t.begin(), t.end(), t.begin(), [](unsigned char c) { return std::tolower(c); });
  // Split by hand: getline would drop a trailing empty field ("kb:6:").
  std::vector<std::string> parts(1);
  for (char c : t) {
    if (c == ':')
      parts.emplace_back();
    else
      parts.back() += c;
  }
  if (t.empty()) throw ArgumentError(std::string("empty filter name: ") + usage);
  FilterSpec f;
  const std::string& n = parts[0];
  if (n == "nearest" || n == "point")
    f.kind = FilterKind::nearest;
  else if (n == "trilinear" || n == "linear")
    f.kind = FilterKind::trilinear;
  else if (n == "sinc" || n == "hamming" || n == "hamming-sinc")
    f.kind = FilterKind::hamming_sinc;
  else if (n == "cubic" || n == "bspline")
    f.kind = FilterKind::cubic;
  else if (n == "kb" || n == "kaiser-bessel" || n == "kaiser")
    f.kind = FilterKind::kaiser_bessel;
  else
    throw ArgumentError("unknown filter " + quoted(text) + ": " + usage);
  const std::string bad = "bad filter " + quoted(text) + ": ";
  const std::size_t max_parts = f.kind == FilterKind::kaiser_bessel ? 3 : has_width(f.kind) ? 2 : 1;
  if (parts.size() > max_parts)
    throw ArgumentError(bad + (max_parts == 1   ? n + " takes no parameters"
                               : max_parts == 2 ? n + " takes one parameter, WIDTH from 2 to 16"
                                                : n + " takes WIDTH (2 to 16) and BETA (0 to 80]"));
  if (parts.size() > 1) {
    const auto w = decimal(parts[1]);
    if (!w || !(*w >= 2 && *w <= 16))
      throw ArgumentError(bad + "the width must be a number from 2 to 16, got " + quoted(parts[1]));
    f.width = *w;
  }
  if (parts.size() > 2) {
    const auto b = decimal(parts[2]);
    if (!b || !(*b > 0 && *b <= 80))
      throw ArgumentError(bad + "beta must be a number in (0, 80], got " + quoted(parts[2]));
    f.beta = *b;
  }
  resolve_filter(f, 2.0);  // the derived parameters too
  return f;
}

std::string filter_name(const FilterSpec& f) {
  FilterParams p = resolve_filter(f, 2.0);
  std::ostringstream os;
  switch (f.kind) {
    case FilterKind::nearest:
      return "nearest";
    case FilterKind::trilinear:
      return "trilinear";
    case FilterKind::cubic:
      return "cubic";
    case FilterKind::hamming_sinc:
      os << "sinc:" << p.width;
      return os.str();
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
    throw ArgumentError("filter width must be between 2 and 16, got " + std::to_string(f.width));
  p.width = static_cast<float>(w);
  p.taps = static_cast<int>(std::ceil(w - 1e-9));
  if (f.kind == FilterKind::kaiser_bessel) {
    double beta = f.beta;
    if (beta == 0) {
      double s = std::max(pad, 1.0);
      double b2 = w * w / (s * s) * (s - 0.5) * (s - 0.5) - 0.8;
      beta = 3.14159265358979323846 * std::sqrt(std::max(b2, 0.1));
    }
    if (!(beta > 0) || beta > 80) throw ArgumentError("Kaiser-Bessel beta must be in (0, 80]");
    p.beta = static_cast<float>(beta);
  }
  return p;
}

namespace math {

KernelPolynomials make_kernel_polynomials(const FilterParams& f) {
  KernelPolynomials K;
  const int taps = f.taps;
  if (taps < 1 || taps > kMaxKernelTaps ||
      static_cast<double>(taps) != static_cast<double>(f.width))
    return K;
  const double half = 0.5 * f.width;
  // Tap t's weight as a function of x = 2 s - 1 in (-1, 1); kernel_weight<double> is 0 at
  // |d| = w/2 exactly, the nodes below never touch the ends.
  auto h = [&](double t) { return kernel_weight<double>(f.kind, f.width, f.beta, t); };
  auto weight = [&](int t, double x) { return h(0.5 * (x + 1.0) + half - 1.0 - t); };
  double peak = 0.0;
  for (int i = 0; i <= 2000; ++i) peak = std::max(peak, std::fabs(h(-half + f.width * i / 2000.0)));
  for (int n = 0; n <= kMaxKernelDegree; ++n) {
    // Chebyshev interpolation at the n + 1 Chebyshev points, then the monomial coefficients.
    double cheb[kMaxKernelDegree + 1][kMaxKernelTaps] = {};
    for (int t = 0; t < taps; ++t) {
      for (int k = 0; k <= n; ++k) {
        double sum = 0.0;
        for (int j = 0; j <= n; ++j) {
          const double theta = kPi * (j + 0.5) / (n + 1);
          sum += weight(t, std::cos(theta)) * std::cos(k * theta);
        }
        cheb[k][t] = sum * (k == 0 ? 1.0 : 2.0) / (n + 1);
      }
    }
    // T_k as monomials: T_0 = 1, T_1 = x, T_{k+1} = 2x T_k - T_{k-1}.
    double T[kMaxKernelDegree + 1][kMaxKernelDegree + 1] = {};
    T[0][0] = 1.0;
    if (n >= 1) T[1][1] = 1.0;
    for (int k = 1; k < n; ++k)
      for (int m = 0; m <= k + 1; ++m)
        T[k + 1][m] = (m > 0 ? 2.0 * T[k][m - 1] : 0.0) - T[k - 1][m];
    KernelPolynomials cand;
    cand.taps = taps;
    cand.degree = n;
    cand.zero_at_edge = f.kind == FilterKind::hamming_sinc || f.kind == FilterKind::kaiser_bessel;
    for (int t = 0; t < taps; ++t)
      for (int m = 0; m <= n; ++m) {
        double a = 0.0;
        for (int k = m; k <= n; ++k) a += cheb[k][t] * T[k][m];
        cand.c[t][n - m] = static_cast<float>(a);  // highest power first
      }
    // The float coefficients, evaluated in float as the slice loops do (Horner), against the
    // kernel in double.
    double worst = 0.0;
    for (int t = 0; t < taps && worst <= kKernelFitTolerance * peak; ++t)
      for (int i = 1; i < 1000; ++i) {
        const float x = static_cast<float>(-1.0 + 2.0 * i / 1000.0);
        float v = cand.c[t][0];
        for (int k = 1; k <= n; ++k) v = v * x + cand.c[t][k];
        worst = std::max(worst, std::fabs(static_cast<double>(v) - weight(t, x)));
      }
    if (worst <= kKernelFitTolerance * peak) return cand;
  }
  return K;
}

}  // namespace math

}  // namespace fvr
