#include "viewer/session.hpp"

#include <chrono>
#include <cstdio>

#include "fvr/error.hpp"

namespace fvr::viewer {

namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
}  // namespace

bool Presenter::update() {
  Renderer* r = core_.renderer();
  if (!r) return false;
  const Detector& d = r->detector();
  const std::size_t n = static_cast<std::size_t>(d.width) * static_cast<std::size_t>(d.height);
  const auto t0 = Clock::now();
  double wall_render = 0;
  if (core_.frame_key() != shown_key_) {
    display_.resize(d.width, d.height);
    bool done = false;
    if (r->renders_to_device() && ImageDisplay::interop_compiled() && !interop_failed_) {
      try {
        display_.render_device(*r, core_.view());
        done = true;
        note_.clear();
      } catch (const Error& e) {
        // E.g. a GL context that is not the NVIDIA driver's (Mesa under Xvfb): show the image
        // through the host instead, and say so.
        interop_failed_ = true;
        note_ = std::string("interop unavailable: ") + e.what();
      }
    }
    have_host_ = !done;
    if (!done) {
      host_.resize(n);
      const auto tr = Clock::now();
      r->render(core_.view(), host_);
      wall_render = ms_since(tr);
      display_.upload(host_);
    }
    shown_key_ = core_.frame_key();
    render_ms = r->times().total_ms > 0 ? r->times().total_ms : wall_render;
  }
  if (core_.auto_map_pending()) {
    if (!have_host_) {  // the interop path has no host copy: one extra render for the range
      host_.resize(n);
      r->render(core_.view(), host_);
      have_host_ = true;
    }
    core_.resolve_auto_map(host_);
  }
  display_.map(core_.transform());
  glFinish();
  const double total = ms_since(t0);
  display_ms = display_.last_path() == UploadPath::interop ? std::max(0.0, total - render_ms)
                                                           : std::max(0.0, total - wall_render);
  return true;
}

GreyFrame Presenter::frame() const {
  return {display_.width(), display_.height(), display_.read_grey8()};
}

void apply_command(ViewerCore& core, const ScriptCommand& c) {
  using K = ScriptCommand::Kind;
  switch (c.kind) {
    case K::view:
      core.set_view(c.rotation);
      break;
    case K::drag:
      core.mouse_press(c.x0, c.y0);
      for (int i = 1; i <= c.steps; ++i) {
        const double t = static_cast<double>(i) / (c.steps + 1);
        core.mouse_move(c.x0 + t * (c.x1 - c.x0), c.y0 + t * (c.y1 - c.y0));
      }
      core.mouse_move(c.x1, c.y1);
      core.mouse_release();
      break;
    case K::scroll:
      core.scroll(c.value);
      break;
    case K::key:
      core.key(c.key);
      break;
    case K::map: {
      IntensityMap m = c.map;
      m.transmission = core.map().transmission;
      m.mu = core.map().mu;
      m.invert = core.map().invert;
      core.set_map(m);
      break;
    }
    case K::exp:
      core.map().transmission = c.value > 0;
      if (c.value > 0) core.map().mu = c.value;
      break;
    case K::invert:
      core.map().invert = c.flag;
      break;
    default:
      throw Error("internal: apply_command got a command for the front end");
  }
}

std::string auto_frame_name(int index) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "frame_%03d.png", index);
  return buf;
}

}  // namespace fvr::viewer
