// The viewer's display path on a headless EGL context (Mesa's llvmpipe in CI): the mapping
// shader against the library's CPU mapping (fvr::map_intensity), and a rendered projection
// going through the host upload path unchanged.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fvr/image.hpp"
#include "fvr/phantom.hpp"
#include "fvr/renderer.hpp"
#include "viewer/display.hpp"
#include "viewer/egl_context.hpp"

namespace {

// Tolerances, with the reason for each:
//  kShaderTol: the shader computes the transform in fp32 (a, b and mu rounded to float, GLSL
//    exp within a few ulp) where the library uses double; on values in [0, 1] with the slopes
//    used here the difference stays below 1e-6, so 2e-5 leaves margin but catches any wrong
//    formula (a wrong sign, offset or clamp shows as >= 1e-2).
//  kGreyTol: the 8-bit display image is GL's fp32 -> unorm8 conversion (round to nearest) of
//    the shader's value; it may differ by one level from lround(255 y) of the library's double
//    y where y sits on a rounding boundary.
constexpr double kShaderTol = 2e-5;
constexpr int kGreyTol = 1;

class ViewerGl : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { gl_ = new fvr::viewer::HeadlessGl(); }
  static void TearDownTestSuite() {
    delete gl_;
    gl_ = nullptr;
  }
  static fvr::viewer::HeadlessGl* gl_;
};
fvr::viewer::HeadlessGl* ViewerGl::gl_ = nullptr;

void expect_shader_matches_library(fvr::viewer::ImageDisplay& display,
                                   const std::vector<float>& pixels, const fvr::IntensityMap& m,
                                   const std::string& what) {
  display.upload(pixels);
  display.map(fvr::resolve_intensity_map(pixels, m));
  const std::vector<float> gpu = display.read_mapped();
  const std::vector<unsigned char> grey = display.read_grey8();
  const std::vector<float> cpu = fvr::map_intensity(pixels, m);  // the CLI's mapping
  ASSERT_EQ(gpu.size(), cpu.size());
  double worst = 0;
  int worst_grey = 0;
  std::size_t off_by_one = 0;
  for (std::size_t i = 0; i < cpu.size(); ++i) {
    worst = std::max(worst, std::abs(static_cast<double>(gpu[i]) - cpu[i]));
    const int q = static_cast<int>(std::lround(cpu[i] * 255.0));
    const int d = std::abs(q - grey[i]);
    worst_grey = std::max(worst_grey, d);
    off_by_one += d > 0;
  }
  EXPECT_LE(worst, kShaderTol) << what;
  EXPECT_LE(worst_grey, kGreyTol) << what;
  EXPECT_LT(off_by_one, cpu.size() / 100 + 1) << what << ": too many off-by-one grey levels";
}

TEST_F(ViewerGl, ShaderEqualsLibraryMapping) {
  // An odd size, so that row padding or a transposed index would show.
  const int w = 97, h = 61;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-5.0f, 55.0f);
  std::vector<float> pixels(static_cast<std::size_t>(w) * h);
  for (float& p : pixels) p = u(rng);

  fvr::viewer::ImageDisplay display;
  display.resize(w, h);
  fvr::IntensityMap m;
  m.mode = fvr::MapMode::window;
  m.window = 40;
  m.level = 20;
  expect_shader_matches_library(display, pixels, m, "window 40,20");
  m.invert = true;
  expect_shader_matches_library(display, pixels, m, "window inverted");
  m = {};
  m.mode = fvr::MapMode::scale;
  m.scale = 0.03;
  expect_shader_matches_library(display, pixels, m, "scale 0.03");
  m = {};
  m.mode = fvr::MapMode::percentile;  // resolved on the CPU, applied by the shader
  expect_shader_matches_library(display, pixels, m, "percentiles");
  m.transmission = true;
  m.mu = 0.05;
  expect_shader_matches_library(display, pixels, m, "exp(-0.05 x), percentiles");
  m.mode = fvr::MapMode::window;
  m.window = 0.6;
  m.level = 0.5;
  m.invert = true;
  expect_shader_matches_library(display, pixels, m, "exp, window, inverted");
  std::vector<float> flat(pixels.size(), 3.0f);  // no range: everything maps to 0
  m = {};
  expect_shader_matches_library(display, flat, m, "constant image");
}

// A real projection through the host path: the values come back as rendered, mapped as the
// library maps them, with row 0 of the image in row 0 of the frame.
TEST_F(ViewerGl, ProjectionThroughHostPath) {
  const fvr::Dims3 dims{40, 32, 24};
  const fvr::Vec3 spacing{1, 1, 1};
  const fvr::Volume vol =
      fvr::sample_phantom(fvr::make_phantom("shepp-logan", dims, spacing), dims, spacing);
  auto r = fvr::make_renderer(vol, fvr::RenderOptions{});
  const fvr::Image img = r->render(fvr::rotation_from_azimuth_elevation(25, 15));
  fvr::viewer::ImageDisplay display;
  display.resize(img.width, img.height);
  fvr::IntensityMap m;
  m.mode = fvr::MapMode::scale;
  m.scale = 1.0;  // values small enough that nothing clamps: the mapped value is the pixel
  float top = 0;
  for (float p : img.pixels) top = std::max(top, p);
  m.scale = 0.9 / top;
  expect_shader_matches_library(display, img.pixels, m, "projection");
  EXPECT_EQ(display.last_path(), fvr::viewer::UploadPath::host);
}

TEST_F(ViewerGl, ReportsTheContext) {
  EXPECT_FALSE(gl_->platform().empty());
  std::cout << "EGL: " << gl_->platform() << "\n";
}

}  // namespace
