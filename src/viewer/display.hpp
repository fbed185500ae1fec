#pragma once
// The display path, the same in the window and in headless mode: the float image (line
// integrals) in an R32F texture -> the mapping fragment shader (the library's
// IntensityTransform) -> an offscreen framebuffer of the detector's size, holding the 8-bit
// display image and the exact mapped floats -> shown in the window (zoomed) or read back.
//
// The image reaches the texture in one of two ways:
//  - host upload: a float image in host memory, glTexSubImage2D (CPU backend);
//  - CUDA-OpenGL interop: the CUDA renderer writes into a registered pixel buffer object and GL
//    copies that into the texture on the GPU (no copy through host memory).
// Needs a current OpenGL 3.3 core context; every GL call on that context's thread.
#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "fvr/image.hpp"
#include "fvr/renderer.hpp"
#include "viewer/gl.hpp"

namespace fvr::viewer {

class InteropBuffer;

enum class UploadPath { none, host, interop };
std::string upload_path_text(UploadPath p);

class ImageDisplay {
 public:
  ImageDisplay();
  ~ImageDisplay();
  ImageDisplay(const ImageDisplay&) = delete;
  ImageDisplay& operator=(const ImageDisplay&) = delete;

  /// (Re)allocates the textures and targets for a width x height image.
  void resize(int width, int height);
  int width() const { return width_; }
  int height() const { return height_; }

  /// Host path: uploads width * height floats, row 0 first.
  void upload(std::span<const float> pixels);
  /// Interop path: renders `view` with `r` straight into the pixel buffer, then into the
  /// texture on the GPU. Needs interop_compiled() and r.renders_to_device().
  void render_device(Renderer& r, const Mat3& view);
  static bool interop_compiled();
  UploadPath last_path() const { return last_path_; }

  /// Runs the mapping shader over the current image into the offscreen targets.
  void map(const IntensityTransform& t);
  /// The 8-bit display image (what the window shows), width * height bytes, row 0 first.
  std::vector<unsigned char> read_grey8() const;
  /// The mapped values in [0, 1] before 8-bit quantisation, row 0 first.
  std::vector<float> read_mapped() const;
  /// Draws the mapped image into the bound draw framebuffer of fb_width x fb_height pixels,
  /// centred `shift_x` pixels right of the middle, `zoom` screen pixels per image pixel (row 0
  /// at the top).
  void draw(int fb_width, int fb_height, double zoom, double shift_x = 0) const;

 private:
  int width_ = 0, height_ = 0;
  GlObject vao_, map_program_, show_program_;
  GlObject image_tex_, display_tex_, value_tex_, fbo_, pbo_;
  std::unique_ptr<InteropBuffer> interop_;
  UploadPath last_path_ = UploadPath::none;
};

}  // namespace fvr::viewer
