#pragma once
// `fvr view`: the interactive window (GLFW + ImGui) and the headless mode (EGL), both showing the
// projection through the same display path (display.hpp).
#include <string>

#include "fvr/image.hpp"
#include "fvr/renderer.hpp"
#include "viewer/core.hpp"

namespace fvr::viewer {

struct ViewerConfig {
  std::string input;    ///< as the user gave it
  VolumeLoader loader;  ///< loads an INPUT (the first and any the panel names)
  RenderOptions options;
  Mat3 initial_view = identity3();
  IntensityMap map;  ///< percentile mode: resolved into a window from the first frame
  int window_width = 1024, window_height = 768;  ///< also the arcball's frame in headless mode
  std::string script;  ///< --script (headless) or --events (window): see script.hpp
  std::string out_dir = ".";
  int turntable = 0;  ///< headless: N views over 360 degrees azimuth
  double elevation = 0.0;
  std::string gif, mp4;  ///< headless turntable: an animated GIF and/or an MP4 (ffmpeg)
  int fps = 24;
  bool panel = true;
  bool quiet = false;
};

/// The window. Throws fvr::Error (one line, naming --headless) where no display can be opened.
int run_window(const ViewerConfig& cfg);
/// The headless mode: --script and/or --turntable, frames to PNG in out_dir.
int run_headless(const ViewerConfig& cfg);

/// Checks what can be checked before any work: the output folder, the script, the GIF / MP4
/// paths and that ffmpeg is on PATH for an MP4. Throws one line on a problem.
void check_config(const ViewerConfig& cfg, bool headless);

}  // namespace fvr::viewer
