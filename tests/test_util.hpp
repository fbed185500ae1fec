#pragma once
// Helpers shared by the tests: relative L2 error and the location of the real volumes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

namespace fvr::test {

/// ||a - b|| / ||b|| in double precision. NaN anywhere gives NaN (so no comparison passes).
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

/// The shared real-volume folder, or "" when it is absent.
inline std::string data_dir() {
  if (const char* env = std::getenv("FVR_DATA_DIR")) return env;
  std::filesystem::path p(FVR_TEST_DATA_DIR);
  return std::filesystem::is_directory(p) ? p.string() : std::string();
}

/// Path of a file in the data folder; skips the calling test with a message when absent.
#define FVR_REQUIRE_DATA(var, relative)                                                   \
  std::string var;                                                                        \
  do {                                                                                    \
    std::string dir_ = ::fvr::test::data_dir();                                           \
    var = dir_.empty() ? std::string() : dir_ + "/" + (relative);                        \
    if (dir_.empty() || !std::filesystem::exists(var))                                    \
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
