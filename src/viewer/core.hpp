#pragma once
// The viewer's state and its input handlers, without GL: the view (arcball), zoom, intensity
// mapping and renderer settings, and the background preparation of new renderers. The
// window's GLFW callbacks and the scripted events of --events / --script call the same
// handlers. Main thread only, except the preparation, which runs on a worker thread and touches
// nothing but its own request and result.
#include <chrono>
#include <cstdint>
#include <exception>
#include <functional>
#include <future>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "fvr/image.hpp"
#include "fvr/renderer.hpp"
#include "fvr/volume.hpp"

namespace fvr::viewer {

/// Loads a volume for an INPUT (the CLI's loader: files, DICOM folders, raw, phantoms).
using VolumeLoader = std::function<Volume(const std::string& input)>;

/// Key codes beyond printable characters.
constexpr int kKeyEscape = 27;

/// The documented keys, one "KEY  what" line each (the panel and --help show them).
std::vector<std::string> key_help();

class ViewerCore {
 public:
  ViewerCore(std::string input, VolumeLoader loader, const RenderOptions& opt,
             const Mat3& initial_view, const IntensityMap& map);
  ~ViewerCore();
  ViewerCore(const ViewerCore&) = delete;
  ViewerCore& operator=(const ViewerCore&) = delete;

  // ---- input handlers (window pixels: x right, y down) ----------------------------------------
  void set_window_size(int width, int height);
  void mouse_press(double x, double y);
  void mouse_move(double x, double y);
  void mouse_release();
  void scroll(double steps);
  /// A key: a character as documented in key_help() (upper case: with shift) or kKeyEscape.
  /// Returns what it did ("filter kb:6"), empty if the key means nothing.
  std::string key(int k);

  // ---- view and mapping -----------------------------------------------------------------------
  void set_view(const Mat3& r);
  void reset_view();
  const Mat3& view() const { return view_; }
  double zoom() const { return zoom_; }
  /// The mapping the panel edits (window or scale mode; auto is resolved into a window).
  IntensityMap& map() { return map_; }
  void set_map(const IntensityMap& m);
  /// Asks for window/level from the percentiles of the next frame.
  void request_auto_map(double p_low = 0.5, double p_high = 99.5);
  bool auto_map_pending() const { return auto_pending_; }
  /// Resolves a pending auto map from the current frame's line integrals.
  void resolve_auto_map(const std::vector<float>& pixels);
  /// The transform the shader applies now.
  IntensityTransform transform() const;

  // ---- renderer settings and preparation -------------------------------------------------------
  /// Settings as last asked for (what the panel shows); the renderer may still be preparing them.
  const RenderOptions& requested_options() const { return requested_; }
  void request_options(const RenderOptions& opt);
  void request_volume(const std::string& input);
  /// Installs a finished preparation (and starts a queued one); once per frame. True if the
  /// renderer changed.
  bool poll();
  /// Blocks until no preparation runs or is queued. Throws the error of a failed one.
  void wait_idle();
  bool busy() const { return building_.valid(); }
  std::string busy_text() const;  ///< "preparing kb:6 pad 2 ... 1.4 s"
  /// The last preparation's error (it leaves the old renderer and settings in place), or "".
  const std::string& error() const { return error_; }
  Renderer* renderer() { return renderer_.get(); }
  const std::string& input() const { return input_; }
  const Volume* volume() const { return volume_.get(); }
  /// Changes whenever the projection must be rendered again (view or renderer).
  std::uint64_t frame_key() const { return frame_key_; }
  /// Seconds the last preparation took.
  double prepare_seconds() const { return prepare_seconds_; }

  // ---- requests for the front end (save, screenshot, quit) -----------------------------------
  bool quit_requested = false;
  bool save_requested = false;
  bool screenshot_requested = false;
  bool panel_visible = true;
  std::string status;  ///< what the last key did

 private:
  struct Request {
    std::optional<std::string> input;  ///< a new volume to load
    RenderOptions opt;
  };
  struct Result {
    std::unique_ptr<Renderer> renderer;
    std::shared_ptr<const Volume> volume;
    std::string input;
    RenderOptions opt;
    std::string error;
    std::exception_ptr failure;  ///< what `error` came from, to rethrow with its category
    double seconds = 0;
  };
  void start(Request r);
  void install(Result r);

  VolumeLoader loader_;
  std::string input_;
  std::shared_ptr<const Volume> volume_;
  std::unique_ptr<Renderer> renderer_;
  RenderOptions requested_, installed_;
  std::future<Result> building_;
  std::chrono::steady_clock::time_point build_start_;
  std::string build_what_;
  std::optional<Request> queued_;
  std::string error_;
  std::exception_ptr failure_;
  double prepare_seconds_ = 0;

  Mat3 initial_view_, view_, press_view_;
  double zoom_ = 1.0;
  int win_w_ = 1024, win_h_ = 768;
  bool dragging_ = false;
  double press_x_ = 0, press_y_ = 0;
  IntensityMap map_;
  bool auto_pending_ = false;
  double auto_low_ = 0.5, auto_high_ = 99.5;
  std::uint64_t frame_key_ = 0;
};

}  // namespace fvr::viewer
