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
  scale,       ///< the seed's factor: y = clamp(scale * x)
  window,      ///< window/level: y = clamp((x - (level - window/2)) / window)
  percentile,  ///< automatic range: [p_low, p_high] percentiles of the image map to [0, 1]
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

/// Parses a mapping as the CLI and the viewer write it: "auto[:LO,HI]" (percentiles, also
/// "percentile[:LO,HI]"), "scale:K" or "window:W,L". Throws fvr::Error with one line naming
/// the text on anything else.
IntensityMap parse_intensity_map(const std::string& text);

/// Maps the pixels to [0, 1] (NaN-free input assumed): resolve_intensity_map, then
/// apply_intensity_transform on every pixel.
std::vector<float> map_intensity(const std::vector<float>& pixels, const IntensityMap& m);

/// An IntensityMap reduced to what is applied to each pixel x, the one definition of the
/// mapping (the CLI applies it on the CPU, the viewer's fragment shader on the GPU):
///   t = transmission ? exp(-mu * x) : x
///   y = constant ? 0 : clamp(a * t + b, 0, 1)
///   y = invert ? 1 - y : y
struct IntensityTransform {
  double a = 1.0, b = 0.0;
  bool constant = false;  ///< a percentile range of zero width: every pixel maps to 0
  bool transmission = false;
  double mu = 1.0;
  bool invert = false;
};

/// Validates `m` and resolves it to a transform; the percentile mode takes its range from
/// `pixels` (after the transmission step), the others ignore them.
IntensityTransform resolve_intensity_map(const std::vector<float>& pixels, const IntensityMap& m);

/// The per-pixel formula of IntensityTransform, in double precision.
float apply_intensity_transform(const IntensityTransform& t, float x);

}  // namespace fvr
