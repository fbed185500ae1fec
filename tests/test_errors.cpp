// The error categories (include/fvr/error.hpp) from real failing inputs, and fvr::validate(), the
// one place of the bounds of RenderOptions that make_renderer, plan_memory, the command line and
// the Python module share.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "fvr/error.hpp"
#include "fvr/io.hpp"
#include "fvr/renderer.hpp"
#include "test_util.hpp"

namespace fvr {
namespace {

namespace fs = std::filesystem;

// Runs f; passes when it throws exactly category E (not a subclass of another category) with a
// message that contains `phrase`.
template <class E>
void expect_category(const std::function<void()>& f, const std::string& phrase) {
  try {
    f();
    ADD_FAILURE() << "nothing thrown (expected '" << phrase << "')";
  } catch (const E& e) {
    EXPECT_EQ(typeid(e), typeid(E)) << e.what();
    EXPECT_NE(std::string(e.what()).find(phrase), std::string::npos) << e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong category (" << typeid(e).name() << "): " << e.what();
  }
}

Volume small_volume() { return test::random_volume({8, 8, 8}, {1, 1, 1}, 3); }

TEST(Validate, DefaultsPass) {
  EXPECT_NO_THROW(validate(RenderOptions{}));
  EXPECT_NO_THROW(validate(Detector{}));
  EXPECT_NO_THROW(validate(small_volume()));
}

TEST(Validate, EveryBoundOfRenderOptions) {
  struct Case {
    const char* phrase;
    std::function<void(RenderOptions&)> set;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<Case> cases = {
      {"padding factor", [](RenderOptions& o) { o.pad = max_pad * 1.01; }},
      {"padding factor", [](RenderOptions& o) { o.pad = min_pad * 0.99; }},
      {"padding factor", [&](RenderOptions& o) { o.pad = nan; }},
      {"width", [](RenderOptions& o) { o.filter.width = 17; }},
      {"beta", [](RenderOptions& o) { o.filter.beta = 81; }},
      {"rotation centre",
       [](RenderOptions& o) {
         o.centre = Vec3{0, max_centre_offset * 2, 0};
       }},
      {"rotation centre",
       [&](RenderOptions& o) {
         o.centre = Vec3{nan, 0, 0};
       }},
      {"detector size", [](RenderOptions& o) { o.detector.width = max_detector_side + 1; }},
      {"detector size", [](RenderOptions& o) { o.detector.height = -1; }},
      {"pixel size", [](RenderOptions& o) { o.detector.du = -1; }},
      {"pixel size", [](RenderOptions& o) { o.detector.dv = INFINITY; }},
      {"ray step", [](RenderOptions& o) { o.ray_step = max_ray_step * 1.01; }},
      {"ray step", [](RenderOptions& o) { o.ray_step = min_ray_step * 0.99; }},
      {"threads must", [](RenderOptions& o) { o.threads = max_threads + 1; }},
      {"threads must", [](RenderOptions& o) { o.threads = -1; }},
      {"unknown method", [](RenderOptions& o) { o.method = static_cast<Method>(7); }},
      {"unknown backend", [](RenderOptions& o) { o.backend = static_cast<Backend>(7); }},
      {"spectrum order",
       [](RenderOptions& o) { o.spectrum_order = static_cast<SpectrumOrder>(7); }},
  };
  const Volume v = small_volume();
  for (const Case& c : cases) {
    RenderOptions o;
    c.set(o);
    SCOPED_TRACE(c.phrase);
    expect_category<ArgumentError>([&] { validate(o); }, c.phrase);
    // The same rule where the library takes options.
    expect_category<ArgumentError>([&] { make_renderer(v, o); }, c.phrase);
    expect_category<ArgumentError>([&] { plan_memory(v.dims, v.spacing, o); }, c.phrase);
  }
  // The bounds themselves pass.
  RenderOptions o;
  o.pad = max_pad;
  o.ray_step = min_ray_step;
  o.threads = max_threads;
  o.detector = {max_detector_side, 1, 0, 0};
  o.centre = Vec3{max_centre_offset, 0, 0};
  EXPECT_NO_THROW(validate(o));
}

TEST(Categories, ArgumentErrorFromAnArgument) {
  Volume v = small_volume();
  v.data[5] = std::numeric_limits<float>::quiet_NaN();
  expect_category<ArgumentError>([&] { make_renderer(v, RenderOptions{}); }, "NaN");
  expect_category<ArgumentError>(
      [] {
        validate_rotation(Mat3{1, 0, 0, 0, 1, 0, 0, 0, -1});
      },
      "determinant");
  expect_category<ArgumentError>([] { parse_backend("tpu"); }, "tpu");
}

TEST(Categories, FileFormatAndMemoryErrorsFromFiles) {
  const fs::path dir = fs::path(FVR_BINARY_DIR) / "tests" / "errors_tmp";
  fs::remove_all(dir);
  fs::create_directories(dir);
  expect_category<FileError>([&] { read_volume((dir / "missing.nrrd").string()); }, "missing.nrrd");
  expect_category<FileError>(
      [&] { write_volume(small_volume(), (dir / "no" / "x.nrrd").string()); }, "x.nrrd");
  {
    std::ofstream f(dir / "cut.nrrd", std::ios::binary);
    f << "NRRD0004\ntype: float\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n\n"
      << "0123";
  }
  expect_category<FormatError>([&] { read_volume((dir / "cut.nrrd").string()); }, "cut.nrrd");
  {
    std::ofstream f(dir / "nan.raw", std::ios::binary);
    const float x[8] = {0, 1, 2, std::numeric_limits<float>::quiet_NaN(), 4, 5, 6, 7};
    f.write(reinterpret_cast<const char*>(x), sizeof x);
  }
  RawLayout raw;
  raw.dims = {2, 2, 2};
  // The same NaN check as make_renderer's, on a file's voxels: the file's content.
  expect_category<FormatError>([&] { read_raw((dir / "nan.raw").string(), raw); }, "NaN");
  ::setenv("FVR_MEMORY_LIMIT", "1000", 1);
  expect_category<MemoryError>([] { make_renderer(small_volume(), RenderOptions{}); }, "memory");
  ::unsetenv("FVR_MEMORY_LIMIT");
  fs::remove_all(dir);
}

TEST(Categories, DeviceErrorWithoutAGpu) {
  if (backend_available(Backend::cuda)) GTEST_SKIP() << "a GPU is present";
  RenderOptions o;
  o.backend = Backend::cuda;
  expect_category<DeviceError>([&] { make_renderer(small_volume(), o); }, "CUDA");
}

}  // namespace
}  // namespace fvr
