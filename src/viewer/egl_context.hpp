#pragma once
// A headless OpenGL 3.3 core context through EGL: no window, no X server. Rendering goes to
// framebuffer objects. Tries, in order, an EGL device (EGL_EXT_platform_device: the NVIDIA
// driver's GPU, preferring the one CUDA calls device 0; Mesa's software device), Mesa's
// surfaceless platform, then the default display.
#include <memory>
#include <string>

namespace fvr::viewer {

class HeadlessGl {
 public:
  /// Creates the context and makes it current on the calling thread; throws fvr::Error with one
  /// line saying what EGL could not do.
  HeadlessGl();
  ~HeadlessGl();
  HeadlessGl(const HeadlessGl&) = delete;
  HeadlessGl& operator=(const HeadlessGl&) = delete;
  /// The EGL display it found ("EGL device 0 (NVIDIA)", "Mesa surfaceless", ...).
  const std::string& platform() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace fvr::viewer
