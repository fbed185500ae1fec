#pragma once
/// \file types.hpp
/// Small value types shared by every part of fvr.
#include <array>
#include <cstdint>

namespace fvr {

/// A 3-vector in the volume's physical (x, y, z) axes.
using Vec3 = std::array<double, 3>;

/// A 3x3 matrix stored row-major: m[3 * row + col].
using Mat3 = std::array<double, 9>;

/// Integer dimensions (nx, ny, nz); x varies fastest in memory.
using Dims3 = std::array<std::int64_t, 3>;

constexpr Mat3 identity3() { return {1, 0, 0, 0, 1, 0, 0, 0, 1}; }

}  // namespace fvr
