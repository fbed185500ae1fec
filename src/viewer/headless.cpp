// The headless mode: an EGL context without a window, the same display path as the window,
// frames read back from the offscreen target into PNG files (and a GIF / MP4 of a turntable).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "fvr/error.hpp"
#include "fvr/geometry.hpp"
#include "fvr/io.hpp"
#include "viewer/egl_context.hpp"
#include "viewer/session.hpp"
#include "viewer/viewer.hpp"

namespace fvr::viewer {

namespace {

std::string join(const std::string& dir, const std::string& name) {
  return (std::filesystem::path(dir) / name).string();
}

}  // namespace

void check_config(const ViewerConfig& cfg, bool headless) {
  if (headless && cfg.script.empty() && cfg.turntable <= 0)
    throw ArgumentError("--headless needs --script FILE and/or --turntable N (what to render)");
  if (!headless && cfg.turntable > 0)
    throw ArgumentError(
        "--turntable is for --headless mode (in the window, drag to turn the volume)");
  if ((!cfg.gif.empty() || !cfg.mp4.empty()) && cfg.turntable <= 0)
    throw ArgumentError("--gif and --mp4 export a turntable: add --turntable N");
  if (cfg.turntable > 100000) throw ArgumentError("--turntable: at most 100000 views");
  if (cfg.fps < 1 || cfg.fps > 100) throw ArgumentError("--fps: 1 to 100 frames per second");
  if (cfg.window_width < 16 || cfg.window_height < 16 || cfg.window_width > 16384 ||
      cfg.window_height > 16384)
    throw ArgumentError("--window-size: 16 to 16384 pixels a side");
  std::error_code ec;
  if (!std::filesystem::is_directory(cfg.out_dir, ec))
    throw FileError("--out-dir '" + cfg.out_dir + "' is not an existing folder");
  check_writable(join(cfg.out_dir, "frame_000.png"));
  if (!cfg.script.empty()) {
    for (const ScriptCommand& c : read_script(cfg.script))
      if (headless && c.kind == ScriptCommand::Kind::screenshot)
        throw FormatError("script '" + cfg.script + "' line " + std::to_string(c.line) +
                          ": 'screenshot' needs the window; in --headless mode use 'save'");
  }
  if (!cfg.gif.empty()) {
    if (file_extension(cfg.gif) != ".gif")
      throw ArgumentError("--gif '" + cfg.gif + "': use a .gif name");
    check_writable(cfg.gif);
  }
  if (!cfg.mp4.empty()) {
    if (file_extension(cfg.mp4) != ".mp4")
      throw ArgumentError("--mp4 '" + cfg.mp4 + "': use a .mp4 name");
    check_writable(cfg.mp4);
    if (find_ffmpeg().empty())
      throw ArgumentError(
          "--mp4 needs the ffmpeg program, and none is on PATH (install ffmpeg, or use "
          "--gif)");
  }
}

int run_headless(const ViewerConfig& cfg) {
  check_config(cfg, true);
  const std::vector<ScriptCommand> script =
      cfg.script.empty() ? std::vector<ScriptCommand>{} : read_script(cfg.script);

  HeadlessGl gl;
  ImageDisplay display;
  ViewerCore core(cfg.input, cfg.loader, cfg.options, cfg.initial_view, cfg.map);
  core.set_window_size(cfg.window_width, cfg.window_height);
  core.wait_idle();
  Presenter presenter(core, display);

  int written = 0, auto_index = 0;
  auto current = [&]() {
    core.wait_idle();  // a key that changed the settings: the new renderer first
    presenter.update();
    return presenter.frame();
  };
  auto save = [&](const std::string& name) {
    write_frame_png(current(), join(cfg.out_dir, name));
    ++written;
  };

  for (const ScriptCommand& c : script) {
    using K = ScriptCommand::Kind;
    if (c.kind == K::save) {
      save(c.name);
    } else if (c.kind == K::quit) {
      break;
    } else {
      apply_command(core, c);
      if (core.save_requested) {
        core.save_requested = false;
        save(auto_frame_name(auto_index++));
      }
      core.screenshot_requested = false;  // no window to take it of
      if (core.quit_requested) break;
    }
  }

  if (cfg.turntable > 0) {
    const std::vector<Mat3> views = turntable(cfg.turntable, cfg.elevation);
    const bool keep = !cfg.gif.empty() || !cfg.mp4.empty();
    std::vector<GreyFrame> frames;
    int digits = 3;
    for (std::size_t m = views.size() - 1; m >= 1000; m /= 10) ++digits;
    for (std::size_t i = 0; i < views.size(); ++i) {
      core.set_view(views[i]);
      GreyFrame f = current();
      std::string index = std::to_string(i);
      index.insert(
          0, static_cast<std::size_t>(std::max(0, digits - static_cast<int>(index.size()))), '0');
      write_frame_png(f, join(cfg.out_dir, "turntable_" + index + ".png"));
      ++written;
      if (keep) frames.push_back(std::move(f));
    }
    if (!cfg.gif.empty()) write_gif(frames, cfg.fps, cfg.gif);
    if (!cfg.mp4.empty()) write_mp4(frames, cfg.fps, cfg.mp4);
  }

  if (!cfg.quiet) {
    std::cout << "display:  " << gl_description() << " (EGL: " << gl.platform() << ")\n"
              << "path:     " << upload_path_text(presenter.path()) << "\n";
    if (!presenter.interop_note().empty())
      std::cout << "note:     " << presenter.interop_note() << "\n";
    char times[128];
    std::snprintf(times, sizeof times, "last frame: render %.3f ms, display (upload + map) %.3f ms",
                  presenter.render_ms, presenter.display_ms);
    std::cout << "time:     " << times << "\n"
              << "renderer: " << core.renderer()->description() << "\n"
              << "wrote:    " << written << " frame(s) into " << cfg.out_dir
              << (cfg.gif.empty() ? "" : ", " + cfg.gif) << (cfg.mp4.empty() ? "" : ", " + cfg.mp4)
              << "\n";
  }
  return 0;
}

}  // namespace fvr::viewer
