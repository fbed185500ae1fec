#pragma once
/// \file image.hpp
/// Rendered images and how they are mapped to display intensities.
#include <cstdint>
#include <string>
#include <vector>

namespace fvr {

/// One float32 image with its detector geometry. Pixel (a, b) is pixels[a + width * b]; row 0
/// first. The physical position of pixel (a, b) in the image plane is
/// ((a - floor(W/2)) du, (b - floor(H/2)) dv).
struct Image {
  int width = 0, height = 0;
  double du = 1.0, dv = 1.0;
  std::vector<float> pixels;
};

/// A batch of images of one size, image after image.
struct ImageStack {
  int width = 0, height = 0, count = 0;
  double du = 1.0, dv = 1.0;
  std::vector<float> pixels;
  Image slice(int i) const;
};

/// Intensity mapping from line integrals to [0, 1] display values.
enum class MapMode {
  scale,        ///< the seed's factor: y = clamp(scale * x)
  window,       ///< window/level: y = clamp((x - (level - window/2)) / window)
  percentile,   ///< automatic range: [p_low, p_high] percentiles of the image map to [0, 1]
};

struct IntensityMap {
  MapMode mode = MapMode::percentile;
  double scale = 1.0;
  double window = 1.0, level = 0.5;
  double p_low = 0.5, p_high = 99.5;
  /// Transmission: x is first replaced by exp(-mu * x) (an X-ray film), then mapped.
  bool transmission = false;
  double mu = 1.0;
  bool invert = false;  ///< y -> 1 - y after mapping
};

/// Maps the pixels to [0, 1] (NaN-free input assumed).
std::vector<float> map_intensity(const std::vector<float>& pixels, const IntensityMap& m);

}  // namespace fvr
