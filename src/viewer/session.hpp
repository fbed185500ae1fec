#pragma once
// What the window and the headless mode share: keeping the display up to date with the core
// (render when the view or renderer changed, through interop or a host upload; map every
// frame) and running scripted commands through the core's input handlers.
#include <cstdint>
#include <string>
#include <vector>

#include "viewer/core.hpp"
#include "viewer/display.hpp"
#include "viewer/frames.hpp"
#include "viewer/script.hpp"

namespace fvr::viewer {

class Presenter {
 public:
  Presenter(ViewerCore& core, ImageDisplay& display) : core_(core), display_(display) {}
  /// Renders (if needed) and maps the current frame; false while there is no renderer yet.
  bool update();
  /// The mapped frame as the window shows it (8-bit), row 0 first.
  GreyFrame frame() const;
  UploadPath path() const { return display_.last_path(); }
  /// Why the interop path is not used although the renderer could ("" if it is or can't be).
  const std::string& interop_note() const { return note_; }
  double render_ms = 0;   ///< the last projection: the renderer's own total
  double display_ms = 0;  ///< the last frame's upload / interop copy + mapping (glFinish'ed)

 private:
  ViewerCore& core_;
  ImageDisplay& display_;
  std::uint64_t shown_key_ = ~std::uint64_t{0};
  std::vector<float> host_;
  bool have_host_ = false;
  bool interop_failed_ = false;
  std::string note_;
};

/// Runs one command (not save, screenshot or quit) through the core's input handlers.
void apply_command(ViewerCore& core, const ScriptCommand& c);

/// "frame_000.png", "frame_001.png", ... for frames saved with the 's' key.
std::string auto_frame_name(int index);

}  // namespace fvr::viewer
