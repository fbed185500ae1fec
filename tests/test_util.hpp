#pragma once
// Helpers shared by the tests: relative L2 error and the location of the real volumes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "fvr/geometry.hpp"
#include "fvr/phantom.hpp"
#include "fvr/volume.hpp"

namespace fvr::test {

/// ||a - b|| / ||b|| in double precision. NaN anywhere gives NaN (so no comparison passes).
// Uniform random voxels in [0, 1), reproducible from `seed`.
inline Volume random_volume(Dims3 dims, Vec3 spacing, unsigned seed) {
  Volume v;
  v.dims = dims;
  v.spacing = spacing;
  v.data.resize(v.voxel_count());
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (float& x : v.data) x = u(rng);
  return v;
}

// The Gaussian phantom sampled on the grid.
inline Volume gaussian_volume(const Dims3& dims, const Vec3& spacing) {
  return sample_phantom(gaussian_phantom(dims, spacing), dims, spacing);
}

// The rotation centre as analytic_projection() takes it: the physical offset of `centre`
// (voxel index) from the default centre; zero for none.
inline Vec3 centre_offset(const Dims3& dims, const Vec3& spacing,
                          const std::optional<Vec3>& centre) {
  Vec3 out{0, 0, 0};
  if (!centre) return out;
  const Vec3 def = default_centre_index(dims);
  for (int i = 0; i < 3; ++i) out[i] = ((*centre)[i] - def[i]) * spacing[i];
  return out;
}

inline double rel_l2(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size() || b.empty()) return std::nan("");
  double num = 0, den = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    double d = static_cast<double>(a[i]) - b[i];
    num += d * d;
    den += static_cast<double>(b[i]) * b[i];
  }
  return std::sqrt(num / den);
}

/// Detector and rotation-centre cases of the geometry tests (for a 61 x 48 x 39 grid), shared
/// by the CPU tests against analytic projections and the CPU-vs-GPU tests: default detector,
/// a detector of its own size and pixel spacing, and off-grid centres.
struct GeometryCase {
  Detector det;
  std::optional<Vec3> centre;
};
inline const std::vector<GeometryCase>& geometry_cases() {
  static const std::vector<GeometryCase> cases = {
      {{}, std::nullopt},
      {{75, 53, 1.1, 0.8}, std::nullopt},
      {{64, 64, 1.0, 1.0}, Vec3{31.4, 22.75, 20.2}},
      {{40, 90, 2.3, 0.6}, Vec3{28.0, 25.0, 17.5}},
  };
  return cases;
}

/// The shared real-volume folder, or "" when it is absent.
inline std::string data_dir() {
  if (const char* env = std::getenv("FVR_DATA_DIR")) return env;
  std::filesystem::path p(FVR_TEST_DATA_DIR);
  return std::filesystem::is_directory(p) ? p.string() : std::string();
}

/// Path of a file in the data folder; skips the calling test with a message when absent.
#define FVR_REQUIRE_DATA(var, relative)                                                  \
  std::string var;                                                                       \
  do {                                                                                   \
    std::string dir_ = ::fvr::test::data_dir();                                          \
    var = dir_.empty() ? std::string() : dir_ + "/" + (relative);                        \
    if (dir_.empty() || !std::filesystem::exists(var))                                   \
      GTEST_SKIP() << "real volume " << (relative) << " not found (shared data absent)"; \
  } while (0)

/// A fresh temporary folder for one test, removed at destruction.
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    path = std::filesystem::temp_directory_path() /
           ("fvr_test_" + std::to_string(std::rand()) + "_" +
            std::to_string(reinterpret_cast<std::uintptr_t>(this)));
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  std::string file(const std::string& name) const { return (path / name).string(); }
};

}  // namespace fvr::test
