#pragma once
// OpenGL 3.3 core through GLVND's libOpenGL (it dispatches to whatever context is current: a
// GLX one from GLFW or an EGL one in headless mode), error checks and RAII names.
#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES 1
#endif
#include <GL/gl.h>
#include <GL/glext.h>

#include <string>
#include <utility>

namespace fvr::viewer {

/// Throws fvr::Error naming `what` if OpenGL recorded an error.
void gl_check(const char* what);

/// A GL object name and the function that deletes it; move-only.
class GlObject {
 public:
  using Deleter = void (*)(GLuint);
  GlObject() = default;
  GlObject(GLuint id, Deleter del) : id_(id), del_(del) {}
  ~GlObject() { reset(); }
  GlObject(GlObject&& o) noexcept : id_(std::exchange(o.id_, 0)), del_(o.del_) {}
  GlObject& operator=(GlObject&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, 0);
      del_ = o.del_;
    }
    return *this;
  }
  GlObject(const GlObject&) = delete;
  GlObject& operator=(const GlObject&) = delete;
  GLuint id() const { return id_; }
  explicit operator bool() const { return id_ != 0; }
  void reset() {
    if (id_ && del_) del_(id_);
    id_ = 0;
  }

 private:
  GLuint id_ = 0;
  Deleter del_ = nullptr;
};

GlObject make_texture();
GlObject make_buffer();
GlObject make_framebuffer();
GlObject make_vertex_array();
/// Compiles and links a vertex + fragment shader pair; throws with the driver's log on failure.
GlObject make_program(const char* vertex_source, const char* fragment_source);

/// "llvmpipe (LLVM 15.0.6, 256 bits), OpenGL 4.5 (Core Profile) Mesa 22.3.6".
std::string gl_description();

}  // namespace fvr::viewer
