#include "viewer/display.hpp"

#include <algorithm>
#include <cmath>

#include "fvr/error.hpp"
#include "viewer/gl_interop.hpp"

namespace fvr::viewer {

namespace {

// A triangle that covers the viewport.
const char* kFullscreenVs = R"(#version 330 core
void main() {
  vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
  gl_Position = vec4(p, 0.0, 1.0);
}
)";

// The library's IntensityTransform (fvr/image.hpp), the same three lines as
// fvr::apply_intensity_transform, in fp32. Texel (a, b) is pixel (a, b) of the image, and
// fragment (a, b) of the target writes it: row 0 of the target is row 0 of the image.
const char* kMapFs = R"(#version 330 core
uniform sampler2D u_image;
uniform float u_a;
uniform float u_b;
uniform float u_mu;
uniform bool u_constant;
uniform bool u_transmission;
uniform bool u_invert;
layout(location = 0) out vec4 o_display;
layout(location = 1) out float o_value;
void main() {
  float x = texelFetch(u_image, ivec2(gl_FragCoord.xy), 0).r;
  float t = u_transmission ? exp(-u_mu * x) : x;
  float y = u_constant ? 0.0 : clamp(u_a * t + u_b, 0.0, 1.0);
  if (u_invert) y = 1.0 - y;
  o_display = vec4(y, y, y, 1.0);
  o_value = y;
}
)";

// A quad with its centre at u_offset (NDC) and half extent u_half; texture row 0 at the top.
const char* kShowVs = R"(#version 330 core
uniform vec2 u_half;
uniform vec2 u_offset;
out vec2 v_uv;
void main() {
  vec2 c = vec2(float(gl_VertexID & 1), float((gl_VertexID >> 1) & 1));
  v_uv = vec2(c.x, 1.0 - c.y);
  gl_Position = vec4(u_offset + (2.0 * c - 1.0) * u_half, 0.0, 1.0);
}
)";

const char* kShowFs = R"(#version 330 core
uniform sampler2D u_mapped;
in vec2 v_uv;
out vec4 o_color;
void main() { o_color = vec4(texture(u_mapped, v_uv).rgb, 1.0); }
)";

void allocate_texture(GLuint tex, GLint internal, GLenum format, GLenum type, int w, int h) {
  glBindTexture(GL_TEXTURE_2D, tex);
  glTexImage2D(GL_TEXTURE_2D, 0, internal, w, h, 0, format, type, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glBindTexture(GL_TEXTURE_2D, 0);
}

}  // namespace

std::string upload_path_text(UploadPath p) {
  switch (p) {
    case UploadPath::host:
      return "host upload (glTexSubImage2D)";
    case UploadPath::interop:
      return "CUDA-OpenGL interop (PBO -> texture on the GPU, no host copy)";
    default:
      return "none yet";
  }
}

ImageDisplay::ImageDisplay() {
  vao_ = make_vertex_array();
  map_program_ = make_program(kFullscreenVs, kMapFs);
  show_program_ = make_program(kShowVs, kShowFs);
  image_tex_ = make_texture();
  display_tex_ = make_texture();
  value_tex_ = make_texture();
  fbo_ = make_framebuffer();
  gl_check("creating the display objects");
}

ImageDisplay::~ImageDisplay() {
  interop_.reset();  // unregister before the buffer goes
}

bool ImageDisplay::interop_compiled() { return InteropBuffer::compiled(); }

void ImageDisplay::resize(int width, int height) {
  if (width <= 0 || height <= 0) throw Error("display: image size must be positive");
  if (width == width_ && height == height_) return;
  interop_.reset();
  pbo_.reset();
  allocate_texture(image_tex_.id(), GL_R32F, GL_RED, GL_FLOAT, width, height);
  allocate_texture(display_tex_.id(), GL_RGBA8, GL_RGBA, GL_UNSIGNED_BYTE, width, height);
  allocate_texture(value_tex_.id(), GL_R32F, GL_RED, GL_FLOAT, width, height);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_.id());
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, display_tex_.id(), 0);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_TEXTURE_2D, value_tex_.id(), 0);
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  if (status != GL_FRAMEBUFFER_COMPLETE)
    throw DeviceError("OpenGL: the offscreen display target is incomplete (status " +
                      std::to_string(status) + ")");
  gl_check("allocating the display textures");
  width_ = width;
  height_ = height;
  last_path_ = UploadPath::none;
}

void ImageDisplay::upload(std::span<const float> pixels) {
  if (pixels.size() != static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_))
    throw Error("display: image of the wrong size");
  glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
  glBindTexture(GL_TEXTURE_2D, image_tex_.id());
  glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, width_, height_, GL_RED, GL_FLOAT, pixels.data());
  glBindTexture(GL_TEXTURE_2D, 0);
  gl_check("uploading the image");
  last_path_ = UploadPath::host;
}

void ImageDisplay::render_device(Renderer& r, const Mat3& view) {
  const std::size_t n = static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_);
  if (!pbo_) {
    pbo_ = make_buffer();
    glBindBuffer(GL_PIXEL_UNPACK_BUFFER, pbo_.id());
    glBufferData(GL_PIXEL_UNPACK_BUFFER, static_cast<GLsizeiptr>(n * sizeof(float)), nullptr,
                 GL_STREAM_DRAW);
    glBindBuffer(GL_PIXEL_UNPACK_BUFFER, 0);
    gl_check("creating the pixel buffer");
  }
  if (!interop_) interop_ = std::make_unique<InteropBuffer>(pbo_.id(), n);
  interop_->render(r, view);
  // Buffer -> texture, on the GPU: with a pixel unpack buffer bound, the pointer is an offset.
  glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
  glBindBuffer(GL_PIXEL_UNPACK_BUFFER, pbo_.id());
  glBindTexture(GL_TEXTURE_2D, image_tex_.id());
  glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, width_, height_, GL_RED, GL_FLOAT, nullptr);
  glBindTexture(GL_TEXTURE_2D, 0);
  glBindBuffer(GL_PIXEL_UNPACK_BUFFER, 0);
  gl_check("copying the pixel buffer into the texture");
  last_path_ = UploadPath::interop;
}

void ImageDisplay::map(const IntensityTransform& t) {
  GLint old_fbo = 0, old_viewport[4];
  glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &old_fbo);
  glGetIntegerv(GL_VIEWPORT, old_viewport);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_.id());
  const GLenum buffers[2] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
  glDrawBuffers(2, buffers);
  glViewport(0, 0, width_, height_);
  glDisable(GL_BLEND);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_SCISSOR_TEST);
  const GLuint p = map_program_.id();
  glUseProgram(p);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, image_tex_.id());
  glUniform1i(glGetUniformLocation(p, "u_image"), 0);
  glUniform1f(glGetUniformLocation(p, "u_a"), static_cast<float>(t.a));
  glUniform1f(glGetUniformLocation(p, "u_b"), static_cast<float>(t.b));
  glUniform1f(glGetUniformLocation(p, "u_mu"), static_cast<float>(t.mu));
  glUniform1i(glGetUniformLocation(p, "u_constant"), t.constant ? 1 : 0);
  glUniform1i(glGetUniformLocation(p, "u_transmission"), t.transmission ? 1 : 0);
  glUniform1i(glGetUniformLocation(p, "u_invert"), t.invert ? 1 : 0);
  glBindVertexArray(vao_.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glBindVertexArray(0);
  glBindTexture(GL_TEXTURE_2D, 0);
  glUseProgram(0);
  glBindFramebuffer(GL_FRAMEBUFFER, static_cast<GLuint>(old_fbo));
  glViewport(old_viewport[0], old_viewport[1], old_viewport[2], old_viewport[3]);
  gl_check("mapping the image");
}

std::vector<unsigned char> ImageDisplay::read_grey8() const {
  std::vector<unsigned char> out(static_cast<std::size_t>(width_) * height_);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_.id());
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_, height_, GL_RED, GL_UNSIGNED_BYTE, out.data());
  glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  gl_check("reading back the display image");
  return out;
}

std::vector<float> ImageDisplay::read_mapped() const {
  std::vector<float> out(static_cast<std::size_t>(width_) * height_);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_.id());
  glReadBuffer(GL_COLOR_ATTACHMENT1);
  glPixelStorei(GL_PACK_ALIGNMENT, 4);
  glReadPixels(0, 0, width_, height_, GL_RED, GL_FLOAT, out.data());
  glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  gl_check("reading back the mapped values");
  return out;
}

void ImageDisplay::draw(int fb_width, int fb_height, double zoom, double shift_x) const {
  if (width_ == 0 || fb_width <= 0 || fb_height <= 0) return;
  const GLuint p = show_program_.id();
  glUseProgram(p);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, display_tex_.id());
  const GLint filter = zoom >= 1.0 ? GL_NEAREST : GL_LINEAR;
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, filter);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, filter);
  glUniform1i(glGetUniformLocation(p, "u_mapped"), 0);
  glUniform2f(glGetUniformLocation(p, "u_half"), static_cast<float>(zoom * width_ / fb_width),
              static_cast<float>(zoom * height_ / fb_height));
  glUniform2f(glGetUniformLocation(p, "u_offset"), static_cast<float>(2.0 * shift_x / fb_width),
              0.0f);
  glBindVertexArray(vao_.id());
  glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
  glBindVertexArray(0);
  glBindTexture(GL_TEXTURE_2D, 0);
  glUseProgram(0);
  gl_check("drawing the image");
}

}  // namespace fvr::viewer
