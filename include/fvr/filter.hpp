#pragma once
/// \file filter.hpp
/// Interpolation filters for resampling the central slice of the spectrum.
///
/// Each filter is a separable kernel h(t) over the spectrum's sample grid (t in samples), with
/// support |t| < width/2. Interpolating the spectrum with h multiplies the volume, in space, by
/// h's Fourier transform H(x / P) (x in voxels from the rotation centre, P the padded size).
/// Pre-compensation divides the volume by that window before the forward FFT, separably.
#include <string>
#include <vector>

namespace fvr {

enum class FilterKind {
  nearest,        ///< point sampling (width 1)
  trilinear,      ///< tent (width 2)
  hamming_sinc,   ///< sinc(t) * (0.54 + 0.46 cos(2 pi t / width)), the seed's filter (width 5)
  cubic,          ///< cubic B-spline (width 4) with its exact prefilter folded into space
  kaiser_bessel,  ///< I0(beta sqrt(1 - (2t/width)^2)), unit integral (width 5 by default)
};

/// The default is Kaiser-Bessel of width 5 ("kb:5"): within 1e-4 (relative L2) of the
/// converged render on real CTs at pad 2 (README, Accuracy). Trilinear is the fast mode, off by
/// 5e-2 to 2e-1 on the same data.
struct FilterSpec {
  FilterKind kind = FilterKind::kaiser_bessel;
  double width = 0.0;  ///< 0: the kind's default (1, 2, 5, 4, 5). Ignored for fixed kinds.
  double beta = 0.0;   ///< Kaiser-Bessel shape; 0: chosen from width and padding factor.
};

/// Parses "nearest", "trilinear" (or "linear"), "sinc" (or "hamming", "hamming:7"), "cubic",
/// "kb" (or "kaiser-bessel", "kb:8", "kb:8:18.5" for width and beta). Throws on anything else.
FilterSpec parse_filter(const std::string& text);

/// A canonical name, e.g. "trilinear", "sinc:5", "kb:5".
std::string filter_name(const FilterSpec& f);

/// All filter kinds, for tests, tables and help texts.
std::vector<FilterKind> all_filter_kinds();

/// The resolved parameters every backend uses: width and beta filled in.
struct FilterParams {
  FilterKind kind = FilterKind::trilinear;
  float width = 2.0f;
  float beta = 0.0f;
  int taps = 2;  ///< samples touched per axis: ceil(width)
};

/// Resolves defaults; beta for Kaiser-Bessel follows Beatty et al. (2005) for oversampling
/// `pad`: beta = pi * sqrt(width^2 / pad^2 * (pad - 0.5)^2 - 0.8). Throws on bad widths.
FilterParams resolve_filter(const FilterSpec& f, double pad);

}  // namespace fvr
