#include "viewer/egl_context.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "fvr/error.hpp"

namespace fvr::viewer {

namespace {

#ifndef EGL_CUDA_DEVICE_NV
#define EGL_CUDA_DEVICE_NV 0x323A
#endif

bool has_extension(const char* list, const char* name) {
  if (!list) return false;
  const std::size_t n = std::strlen(name);
  for (const char* p = std::strstr(list, name); p; p = std::strstr(p + 1, name))
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  return false;
}

std::string egl_error_text(EGLint e) {
  switch (e) {
    case EGL_NOT_INITIALIZED:
      return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS:
      return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC:
      return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE:
      return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG:
      return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT:
      return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY:
      return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH:
      return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER:
      return "EGL_BAD_PARAMETER";
    default:
      return "EGL error " + std::to_string(e);
  }
}

}  // namespace

struct HeadlessGl::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  EGLSurface surface = EGL_NO_SURFACE;
  std::string platform;

  ~Impl() {
    if (display == EGL_NO_DISPLAY) return;
    eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (surface != EGL_NO_SURFACE) eglDestroySurface(display, surface);
    if (context != EGL_NO_CONTEXT) eglDestroyContext(display, context);
    eglTerminate(display);
  }

  // Candidate displays, best first.
  std::vector<std::pair<EGLDisplay, std::string>> candidates() {
    std::vector<std::pair<EGLDisplay, std::string>> out;
    const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (get_platform_display && has_extension(client, "EGL_EXT_platform_device")) {
      auto query_devices =
          reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
      auto query_string = reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(
          eglGetProcAddress("eglQueryDeviceStringEXT"));
      auto query_attrib = reinterpret_cast<PFNEGLQUERYDEVICEATTRIBEXTPROC>(
          eglGetProcAddress("eglQueryDeviceAttribEXT"));
      EGLint n = 0;
      if (query_devices && query_string && query_devices(0, nullptr, &n) && n > 0) {
        std::vector<EGLDeviceEXT> devs(static_cast<std::size_t>(n));
        query_devices(n, devs.data(), &n);
        // Hardware devices first (the one CUDA calls device 0 first of all), software last.
        std::vector<std::pair<int, int>> order;  // (rank, index)
        for (int i = 0; i < n; ++i) {
          const char* ext = query_string(devs[i], EGL_EXTENSIONS);
          int rank = has_extension(ext, "EGL_MESA_device_software") ? 2 : 1;
          EGLAttrib cuda = -1;
          if (has_extension(ext, "EGL_NV_device_cuda") && query_attrib &&
              query_attrib(devs[i], EGL_CUDA_DEVICE_NV, &cuda) && cuda == 0)
            rank = 0;
          order.emplace_back(rank, i);
        }
        std::stable_sort(order.begin(), order.end());
        for (auto [rank, i] : order) {
          EGLDisplay d = get_platform_display(EGL_PLATFORM_DEVICE_EXT, devs[i], nullptr);
          if (d != EGL_NO_DISPLAY)
            out.emplace_back(d, "EGL device " + std::to_string(i) +
                                    (rank == 2   ? " (software)"
                                     : rank == 0 ? " (CUDA device 0)"
                                                 : ""));
        }
      }
    }
    if (get_platform_display && has_extension(client, "EGL_MESA_platform_surfaceless")) {
      EGLDisplay d =
          get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
      if (d != EGL_NO_DISPLAY) out.emplace_back(d, "Mesa surfaceless");
    }
    EGLDisplay d = eglGetDisplay(EGL_DEFAULT_DISPLAY);
    if (d != EGL_NO_DISPLAY) out.emplace_back(d, "default display");
    return out;
  }

  // Initialises `d` and makes a 3.3 core context current on it; false (with `why`) if it can't.
  bool try_display(EGLDisplay d, std::string& why) {
    EGLint major = 0, minor = 0;
    if (!eglInitialize(d, &major, &minor)) {
      why = "eglInitialize: " + egl_error_text(eglGetError());
      return false;
    }
    auto fail = [&](const std::string& what) {
      why = what + ": " + egl_error_text(eglGetError());
      eglTerminate(d);
      return false;
    };
    if (!eglBindAPI(EGL_OPENGL_API)) return fail("eglBindAPI(OpenGL)");
    const char* ext = eglQueryString(d, EGL_EXTENSIONS);
    const bool surfaceless = has_extension(ext, "EGL_KHR_surfaceless_context");
    const EGLint config_attribs[] = {EGL_SURFACE_TYPE,
                                     surfaceless ? 0 : EGL_PBUFFER_BIT,
                                     EGL_RENDERABLE_TYPE,
                                     EGL_OPENGL_BIT,
                                     EGL_RED_SIZE,
                                     8,
                                     EGL_GREEN_SIZE,
                                     8,
                                     EGL_BLUE_SIZE,
                                     8,
                                     EGL_NONE};
    EGLConfig config = nullptr;
    EGLint count = 0;
    if (!eglChooseConfig(d, config_attribs, &config, 1, &count) || count < 1) {
      // Some drivers list no config without a surface type: ask for pbuffers instead.
      const EGLint pbuffer_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE,
                                        EGL_OPENGL_BIT, EGL_NONE};
      if (!eglChooseConfig(d, pbuffer_attribs, &config, 1, &count) || count < 1)
        return fail("no OpenGL config (eglChooseConfig)");
    }
    const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                      3,
                                      EGL_CONTEXT_MINOR_VERSION,
                                      3,
                                      EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                      EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                      EGL_NONE};
    EGLContext c = eglCreateContext(d, config, EGL_NO_CONTEXT, context_attribs);
    if (c == EGL_NO_CONTEXT) return fail("no OpenGL 3.3 core context (eglCreateContext)");
    EGLSurface s = EGL_NO_SURFACE;
    if (!surfaceless) {
      const EGLint pb[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
      s = eglCreatePbufferSurface(d, config, pb);
      if (s == EGL_NO_SURFACE) {
        eglDestroyContext(d, c);
        return fail("eglCreatePbufferSurface");
      }
    }
    if (!eglMakeCurrent(d, s, s, c)) {
      if (s != EGL_NO_SURFACE) eglDestroySurface(d, s);
      eglDestroyContext(d, c);
      return fail("eglMakeCurrent");
    }
    display = d;
    context = c;
    surface = s;
    return true;
  }
};

HeadlessGl::HeadlessGl() : impl_(std::make_unique<Impl>()) {
  std::string tried;
  for (auto& [d, name] : impl_->candidates()) {
    std::string why;
    if (impl_->try_display(d, why)) {
      impl_->platform = name;
      return;
    }
    tried += (tried.empty() ? "" : "; ") + name + ": " + why;
  }
  throw DeviceError("no headless OpenGL context through EGL (" +
                    (tried.empty() ? std::string("no EGL display found") : tried) +
                    "); install the EGL and OpenGL driver (Mesa: libegl-mesa0 libgl1-mesa-dri)");
}

HeadlessGl::~HeadlessGl() = default;

const std::string& HeadlessGl::platform() const { return impl_->platform; }

}  // namespace fvr::viewer
