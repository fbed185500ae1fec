// 8- and 16-bit grey PNG output through libpng.
#include <png.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include "fvr/error.hpp"
#include "fvr/io.hpp"
#include "io/io_common.hpp"

namespace fvr {
namespace {

// libpng reports errors by longjmp. The message goes to a fixed buffer (no allocation in the
// callback) and every object with a destructor lives outside the setjmp scope.
struct PngError {
  char message[256] = "";
};

void on_png_error(png_structp png, png_const_charp msg) {
  auto* err = static_cast<PngError*>(png_get_error_ptr(png));
  std::snprintf(err->message, sizeof err->message, "%s", msg ? msg : "unknown libpng error");
  png_longjmp(png, 1);
}

void on_png_warning(png_structp, png_const_charp) {}

struct PngWriter {
  png_structp png = nullptr;
  png_infop info = nullptr;
  ~PngWriter() { png_destroy_write_struct(&png, info ? &info : nullptr); }
};

bool encode(PngWriter& w, std::FILE* fp, int width, int height, int bits, int color_type,
            png_bytepp rows) {
  if (setjmp(png_jmpbuf(w.png))) return false;
  png_init_io(w.png, fp);
  png_set_IHDR(w.png, w.info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height),
               bits, color_type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(w.png, w.info);
  png_write_image(w.png, rows);
  png_write_end(w.png, nullptr);
  return true;
}

void write_png_file(const std::vector<unsigned char>& pixels, int width, int height, int bits,
                    const std::string& path, int channels = 1) {
  const std::size_t row_bytes = static_cast<std::size_t>(width) * (bits / 8) * channels;
  std::vector<png_bytep> rows(static_cast<std::size_t>(height));
  for (int b = 0; b < height; ++b)
    rows[static_cast<std::size_t>(b)] =
        const_cast<png_bytep>(pixels.data() + row_bytes * static_cast<std::size_t>(b));

  std::unique_ptr<std::FILE, int (*)(std::FILE*)> fp(std::fopen(path.c_str(), "wb"), &std::fclose);
  if (!fp) throw FileError(std::string("cannot create the file: ") + std::strerror(errno));
  PngError err;
  PngWriter w;
  w.png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, on_png_error, on_png_warning);
  if (!w.png) throw MemoryError("libpng could not start");
  w.info = png_create_info_struct(w.png);
  if (!w.info) throw MemoryError("libpng could not start");
  const int color_type = channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY;
  if (!encode(w, fp.get(), width, height, bits, color_type, rows.data()))
    throw FileError(std::string("libpng: ") + err.message);
  if (std::fclose(fp.release()) != 0) throw FileError("write failed (disk full?)");
}

}  // namespace

void write_png(const std::vector<float>& values01, int width, int height, const std::string& path,
               int bits) {
  check_writable(path);
  if (bits != 8 && bits != 16)
    throw ArgumentError(path + ": PNG bit depth must be 8 or 16, not " + std::to_string(bits));
  if (width <= 0 || height <= 0)
    throw ArgumentError(path + ": PNG size " + std::to_string(width) + "x" +
                        std::to_string(height) + " is not positive");
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (values01.size() != n)
    throw ArgumentError(path + ": " + std::to_string(values01.size()) + " values for a " +
                        std::to_string(width) + "x" + std::to_string(height) + " PNG");

  // Quantise: clamp to [0, 1] (NaN to 0) and round; 16-bit samples are big-endian in PNG.
  const double top = bits == 8 ? 255.0 : 65535.0;
  std::vector<unsigned char> pixels(n * static_cast<std::size_t>(bits / 8));
  for (std::size_t i = 0; i < n; ++i) {
    const float x = values01[i];
    const double y = x > 0.0f ? (x < 1.0f ? static_cast<double>(x) : 1.0) : 0.0;
    const auto q = static_cast<unsigned>(std::lround(y * top));
    if (bits == 8) {
      pixels[i] = static_cast<unsigned char>(q);
    } else {
      pixels[2 * i] = static_cast<unsigned char>(q >> 8);
      pixels[2 * i + 1] = static_cast<unsigned char>(q & 0xff);
    }
  }

  detail::StagedOutput out(path);
  try {
    write_png_file(pixels, width, height, bits, out.path());
  } catch (const MemoryError& e) {
    throw MemoryError(path + ": " + e.what());
  } catch (const Error& e) {
    throw FileError(path + ": " + e.what());
  }
  out.commit();
}

void write_png_rgb8(const std::vector<unsigned char>& rgb, int width, int height,
                    const std::string& path) {
  check_writable(path);
  if (width <= 0 || height <= 0)
    throw ArgumentError(path + ": PNG size " + std::to_string(width) + "x" +
                        std::to_string(height) + " is not positive");
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (rgb.size() != 3 * n)
    throw ArgumentError(path + ": " + std::to_string(rgb.size()) + " bytes for a " +
                        std::to_string(width) + "x" + std::to_string(height) + " RGB PNG");
  detail::StagedOutput out(path);
  try {
    write_png_file(rgb, width, height, 8, out.path(), 3);
  } catch (const MemoryError& e) {
    throw MemoryError(path + ": " + e.what());
  } catch (const Error& e) {
    throw FileError(path + ": " + e.what());
  }
  out.commit();
}

}  // namespace fvr
