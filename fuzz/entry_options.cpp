// fuzz_options: the option parsers. Byte 0 picks one: parse_filter, parse_intensity_map,
// parse_backend, parse_method, parse_spectrum_order, the CLI's parse_numbers, parse_integers,
// parse_number and parse_phantom_input (src/cli/cli_common.cpp, compiled in), or
// make_render_options with its text fields from NUL-separated parts. The rest is the text.
// Accepted values must be usable: a filter round-trips through its name and resolves, a
// mapping resolves and maps to [0, 1].
#include <cmath>
#include <cstdlib>
#include <vector>

#include "cli/cli_common.hpp"
#include "fuzz_entries.hpp"
#include "fvr/filter.hpp"
#include "fvr/image.hpp"
#include "fvr/renderer.hpp"

namespace {
using fvr::fuzz::Violation;

void filter(const std::string& text) {
  const fvr::FilterSpec f = fvr::parse_filter(text);
  for (double pad : {1.0, 2.0, 8.0}) fvr::resolve_filter(f, pad);
  const fvr::FilterSpec g = fvr::parse_filter(fvr::filter_name(f));
  if (g.kind != f.kind) throw Violation("fuzz_options: filter name does not parse back");
}

void intensity_map(const std::string& text) {
  const fvr::IntensityMap m = fvr::parse_intensity_map(text);
  const std::vector<float> pixels{-1e6f, -1.0f, 0.0f, 0.5f, 1.0f, 3.0f, 1e6f};
  for (float y : fvr::map_intensity(pixels, m))
    if (!(y >= 0.0f && y <= 1.0f))
      throw Violation("fuzz_options: mapping gives a value outside [0, 1]");
}

std::vector<std::string> fields(const std::string& text) {
  std::vector<std::string> out(1);
  for (char c : text) {
    if (c == '\0')
      out.emplace_back();
    else
      out.back() += c;
  }
  return out;
}

void render_options(const std::string& text) {
  const std::vector<std::string> f = fields(text);
  auto at = [&](std::size_t i, const char* def) { return i < f.size() ? f[i] : std::string(def); };
  auto num = [&](std::size_t i, double def) {
    if (i >= f.size()) return def;
    char* end = nullptr;
    const double v = std::strtod(f[i].c_str(), &end);
    return end == f[i].c_str() ? def : v;
  };
  fvr::cli::RendererArgs a;
  a.method = at(0, "fourier");
  a.backend = at(1, "cpu");
  a.filter = at(2, "trilinear");
  a.size = at(3, "");
  a.pixel = at(4, "");
  a.centre = at(5, "");
  a.spectrum_order = at(6, "automatic");
  a.pad = num(7, 2.0);
  a.step = num(8, 0.5);
  const double threads = num(9, 0.0);
  a.threads = std::isfinite(threads) && std::fabs(threads) < 1e9 ? static_cast<int>(threads) : 0;
  fvr::cli::make_render_options(a);
}
}  // namespace

int fvr_fuzz_options(const std::uint8_t* data, std::size_t size) {
  return fvr::fuzz::guarded("fuzz_options", [&] {
    fvr::fuzz::Bytes in(data, size);
    const std::uint8_t which = in.u8();
    const std::uint8_t counts = in.u8();  // min/max counts of the list parsers
    const std::string text(in.rest());
    const std::size_t lo = counts & 3, hi = lo + ((counts >> 2) & 3);
    const bool allow_x = counts & 16;
    switch (which % 10) {
      case 0:
        return filter(text);
      case 1:
        return intensity_map(text);
      case 2:
        fvr::parse_backend(text);
        return;
      case 3:
        fvr::parse_method(text);
        return;
      case 4:
        fvr::parse_spectrum_order(text);
        return;
      case 5: {
        const auto v = fvr::cli::parse_numbers(text, "--fuzz", lo, hi, allow_x);
        if (v.size() < lo || v.size() > hi) throw Violation("fuzz_options: wrong number count");
        for (double x : v)
          if (!std::isfinite(x)) throw Violation("fuzz_options: parse_numbers gave a non-finite");
        return;
      }
      case 6: {
        const auto v = fvr::cli::parse_integers(text, "--fuzz", lo, hi, allow_x);
        if (v.size() < lo || v.size() > hi) throw Violation("fuzz_options: wrong integer count");
        return;
      }
      case 7:
        if (!std::isfinite(fvr::cli::parse_number(text, "--fuzz")))
          throw Violation("fuzz_options: parse_number gave a non-finite");
        return;
      case 8:
        fvr::cli::parse_phantom_input(text);
        return;
      default:
        return render_options(text);
    }
  });
}
