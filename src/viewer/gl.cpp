#include "viewer/gl.hpp"

#include <string>
#include <vector>

#include "fvr/error.hpp"

namespace fvr::viewer {

namespace {

const char* gl_error_name(GLenum e) {
  switch (e) {
    case GL_INVALID_ENUM:
      return "GL_INVALID_ENUM";
    case GL_INVALID_VALUE:
      return "GL_INVALID_VALUE";
    case GL_INVALID_OPERATION:
      return "GL_INVALID_OPERATION";
    case GL_INVALID_FRAMEBUFFER_OPERATION:
      return "GL_INVALID_FRAMEBUFFER_OPERATION";
    case GL_OUT_OF_MEMORY:
      return "GL_OUT_OF_MEMORY";
    default:
      return "unknown GL error";
  }
}

GLuint compile(GLenum type, const char* source) {
  GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &source, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    GLint n = 0;
    glGetShaderiv(s, GL_INFO_LOG_LENGTH, &n);
    std::vector<char> log(static_cast<std::size_t>(n > 1 ? n : 1));
    glGetShaderInfoLog(s, static_cast<GLsizei>(log.size()), nullptr, log.data());
    glDeleteShader(s);
    std::string m(log.data());
    for (char& c : m)
      if (c == '\n') c = ' ';
    throw DeviceError(std::string("OpenGL: the ") +
                      (type == GL_VERTEX_SHADER ? "vertex" : "fragment") +
                      " shader did not compile: " + m);
  }
  return s;
}

}  // namespace

void gl_check(const char* what) {
  GLenum e = glGetError();
  if (e == GL_NO_ERROR) return;
  while (glGetError() != GL_NO_ERROR) {
  }
  throw DeviceError(std::string("OpenGL: ") + what + " failed (" + gl_error_name(e) + ")");
}

GlObject make_texture() {
  GLuint id = 0;
  glGenTextures(1, &id);
  return {id, [](GLuint i) { glDeleteTextures(1, &i); }};
}
GlObject make_buffer() {
  GLuint id = 0;
  glGenBuffers(1, &id);
  return {id, [](GLuint i) { glDeleteBuffers(1, &i); }};
}
GlObject make_framebuffer() {
  GLuint id = 0;
  glGenFramebuffers(1, &id);
  return {id, [](GLuint i) { glDeleteFramebuffers(1, &i); }};
}
GlObject make_vertex_array() {
  GLuint id = 0;
  glGenVertexArrays(1, &id);
  return {id, [](GLuint i) { glDeleteVertexArrays(1, &i); }};
}

GlObject make_program(const char* vertex_source, const char* fragment_source) {
  GLuint vs = compile(GL_VERTEX_SHADER, vertex_source);
  GLuint fs = 0;
  try {
    fs = compile(GL_FRAGMENT_SHADER, fragment_source);
  } catch (...) {
    glDeleteShader(vs);
    throw;
  }
  GlObject p(glCreateProgram(), [](GLuint i) { glDeleteProgram(i); });
  glAttachShader(p.id(), vs);
  glAttachShader(p.id(), fs);
  glLinkProgram(p.id());
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(p.id(), GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[1024] = "";
    glGetProgramInfoLog(p.id(), sizeof log, nullptr, log);
    throw DeviceError(std::string("OpenGL: the shader program did not link: ") + log);
  }
  gl_check("building a shader program");
  return p;
}

std::string gl_description() {
  auto str = [](GLenum e) {
    const GLubyte* s = glGetString(e);
    return s ? std::string(reinterpret_cast<const char*>(s)) : std::string("?");
  };
  return str(GL_RENDERER) + ", OpenGL " + str(GL_VERSION);
}

}  // namespace fvr::viewer
