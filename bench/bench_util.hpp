#pragma once
// Small helpers shared by the benchmark programs.
#include <cmath>
#include <vector>

namespace fvr::bench {

/// ||a - b|| / ||b|| in double precision.
inline double rel_l2(const std::vector<float>& a, const std::vector<float>& b) {
  double num = 0, den = 0;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i) {
    double d = static_cast<double>(a[i]) - b[i];
    num += d * d;
    den += static_cast<double>(b[i]) * b[i];
  }
  return a.size() == b.size() && den > 0 ? std::sqrt(num / den) : std::nan("");
}

}  // namespace fvr::bench
