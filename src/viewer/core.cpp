#include "viewer/core.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <sstream>

#include "fvr/error.hpp"
#include "fvr/filter.hpp"
#include "viewer/arcball.hpp"

namespace fvr::viewer {

namespace {

using Clock = std::chrono::steady_clock;

constexpr double kPads[] = {1.0, 1.5, 2.0, 3.0, 4.0};
constexpr double kStep = 1.25;  // ] and [ change the intensity by this factor

std::string options_text(const RenderOptions& o) {
  std::ostringstream s;
  s << method_name(o.method) << "/" << backend_name(o.backend) << " " << filter_name(o.filter)
    << " pad " << o.pad << (o.compensate ? "" : " uncompensated");
  return s.str();
}

}  // namespace

std::vector<std::string> key_help() {
  return {"drag     rotate (arcball: the point grabbed follows the cursor)",
          "wheel    zoom the display",
          "r        reset view and zoom",
          "f / F    next / previous filter",
          "p / P    padding factor up / down (1, 1.5, 2, 3, 4)",
          "c        compensation on / off",
          "b        backend cpu / cuda",
          "e        exp(-mu x) transmission on / off (then auto window)",
          "i        invert grey levels",
          "m        mapping mode window / scale",
          "] / [    intensity x / / 1.25 (window narrower / wider, or scale)",
          "= / -    level up / down by a tenth of the window",
          "a        auto window/level (0.5 and 99.5 percentiles of the frame)",
          "s        save the frame (PNG, detector size) into --out-dir",
          "S        screenshot of the window with the panel",
          "h        hide / show the panel",
          "q, Esc   quit"};
}

ViewerCore::ViewerCore(std::string input, VolumeLoader loader, const RenderOptions& opt,
                       const Mat3& initial_view, const IntensityMap& map)
    : loader_(std::move(loader)),
      requested_(opt),
      installed_(opt),
      initial_view_(initial_view),
      view_(initial_view),
      press_view_(initial_view),
      map_(map) {
  if (map_.mode == MapMode::percentile) request_auto_map(map_.p_low, map_.p_high);
  start({std::move(input), opt});
}

ViewerCore::~ViewerCore() {
  if (building_.valid()) building_.wait();
}

// ---- input
// ---------------------------------------------------------------------------------------

void ViewerCore::set_window_size(int width, int height) {
  if (width > 0 && height > 0) {
    win_w_ = width;
    win_h_ = height;
  }
}

void ViewerCore::mouse_press(double x, double y) {
  dragging_ = true;
  press_x_ = x;
  press_y_ = y;
  press_view_ = view_;
}

void ViewerCore::mouse_move(double x, double y) {
  if (!dragging_) return;
  // From the press point, not the last move: the result depends only on where the drag began
  // and where the cursor is (Shoemake), however many move events arrived in between.
  view_ = arcball_drag(press_view_, press_x_, press_y_, x, y, win_w_, win_h_);
  ++frame_key_;
}

void ViewerCore::mouse_release() { dragging_ = false; }

void ViewerCore::scroll(double steps) { zoom_ = zoom_after_scroll(zoom_, steps); }

std::string ViewerCore::key(int k) {
  RenderOptions o = requested_;
  std::string what;
  switch (k) {
    case 'r':
      reset_view();
      what = "view reset";
      break;
    case 'f':
    case 'F': {
      const std::vector<FilterKind> kinds = all_filter_kinds();
      auto it = std::find(kinds.begin(), kinds.end(), o.filter.kind);
      std::ptrdiff_t i = it == kinds.end() ? 0 : it - kinds.begin();
      const auto n = static_cast<std::ptrdiff_t>(kinds.size());
      i = (i + (k == 'f' ? 1 : n - 1)) % n;
      o.filter = FilterSpec{};
      o.filter.kind = kinds[static_cast<std::size_t>(i)];
      request_options(o);
      what = "filter " + filter_name(o.filter);
      break;
    }
    case 'p':
    case 'P': {
      double next = o.pad;
      if (k == 'p') {
        for (double p : kPads)
          if (p > o.pad + 1e-9) {
            next = p;
            break;
          }
      } else {
        for (double p : kPads)
          if (p < o.pad - 1e-9) next = p;
      }
      o.pad = next;
      request_options(o);
      what = "pad " + std::to_string(next).substr(0, 4);
      break;
    }
    case 'c':
      o.compensate = !o.compensate;
      request_options(o);
      what = o.compensate ? "compensation on" : "compensation off";
      break;
    case 'b':
      o.backend = o.backend == Backend::cpu ? Backend::cuda : Backend::cpu;
      if (!backend_available(o.backend)) {
        what = "backend " + backend_name(o.backend) + " is not available here";
        break;
      }
      request_options(o);
      what = "backend " + backend_name(o.backend);
      break;
    case 'e':
      map_.transmission = !map_.transmission;
      request_auto_map();
      what = map_.transmission ? "transmission exp(-mu x) on" : "transmission off";
      break;
    case 'i':
      map_.invert = !map_.invert;
      what = map_.invert ? "inverted" : "not inverted";
      break;
    case 'm':
      if (map_.mode == MapMode::scale) {
        map_.mode = MapMode::window;
        map_.window = 1.0 / (map_.scale != 0 ? std::abs(map_.scale) : 1.0);
        map_.level = map_.window / 2;  // the same picture: y = x * scale
        what = "window/level";
      } else {
        map_.mode = MapMode::scale;
        map_.scale = 1.0 / map_.window;
        what = "scale";
      }
      break;
    case ']':
    case '[': {
      const double f = k == ']' ? kStep : 1.0 / kStep;
      if (map_.mode == MapMode::scale) {
        map_.scale *= f;
      } else {
        map_.window /= f;
      }
      what = "intensity " + std::string(k == ']' ? "up" : "down");
      break;
    }
    case '=':
    case '-':
      if (map_.mode == MapMode::window) map_.level += (k == '=' ? 0.1 : -0.1) * map_.window;
      what = "level " + std::string(k == '=' ? "up" : "down");
      break;
    case 'a':
      request_auto_map();
      what = "auto window";
      break;
    case 's':
      save_requested = true;
      what = "save frame";
      break;
    case 'S':
      screenshot_requested = true;
      what = "screenshot";
      break;
    case 'h':
      panel_visible = !panel_visible;
      what = panel_visible ? "panel shown" : "panel hidden";
      break;
    case 'q':
    case kKeyEscape:
      quit_requested = true;
      what = "quit";
      break;
    default:
      return "";
  }
  status = what;
  return what;
}

// ---- view and mapping
// ----------------------------------------------------------------------------

void ViewerCore::set_view(const Mat3& r) {
  validate_rotation(r);
  view_ = r;
  dragging_ = false;
  ++frame_key_;
}

void ViewerCore::reset_view() {
  view_ = initial_view_;
  zoom_ = 1.0;
  dragging_ = false;
  ++frame_key_;
}

void ViewerCore::set_map(const IntensityMap& m) {
  map_ = m;
  auto_pending_ = false;
  if (m.mode == MapMode::percentile) request_auto_map(m.p_low, m.p_high);
}

void ViewerCore::request_auto_map(double p_low, double p_high) {
  auto_pending_ = true;
  auto_low_ = p_low;
  auto_high_ = p_high;
}

void ViewerCore::resolve_auto_map(const std::vector<float>& pixels) {
  IntensityMap p = map_;
  p.mode = MapMode::percentile;
  p.p_low = auto_low_;
  p.p_high = auto_high_;
  p.invert = false;
  const IntensityTransform t = resolve_intensity_map(pixels, p);
  // a t + b = (t - lo) / (hi - lo): a window of hi - lo centred on its middle.
  map_.mode = MapMode::window;
  if (t.constant || !(t.a > 0)) {
    // A constant image maps to 0, as fvr render maps it: a unit window just above the value.
    const double v = pixels.empty() ? 0.0
                                    : apply_intensity_transform(
                                          {1, 0, false, p.transmission, p.mu, false}, pixels[0]);
    map_.window = 1.0;
    map_.level = v + 0.5;
  } else {
    map_.window = 1.0 / t.a;
    map_.level = -t.b / t.a + map_.window / 2;
  }
  auto_pending_ = false;
}

IntensityTransform ViewerCore::transform() const {
  IntensityMap m = map_;
  if (m.mode == MapMode::percentile) {  // not resolved yet: show nothing rather than guess
    m.mode = MapMode::scale;
    m.scale = 0;
  }
  return resolve_intensity_map({}, m);
}

// ---- preparation
// ---------------------------------------------------------------------------------

void ViewerCore::request_options(const RenderOptions& opt) {
  requested_ = opt;
  if (building_.valid())
    queued_ = Request{queued_ ? queued_->input : std::nullopt, opt};
  else
    start({std::nullopt, opt});
}

void ViewerCore::request_volume(const std::string& input) {
  if (building_.valid())
    queued_ = Request{input, requested_};
  else
    start({input, requested_});
}

void ViewerCore::start(Request req) {
  error_.clear();
  failure_ = nullptr;
  build_start_ = Clock::now();
  build_what_ =
      req.input ? "loading " + *req.input + ", " + options_text(req.opt) : options_text(req.opt);
  // The worker sees only its own copies and the shared, immutable volume.
  std::shared_ptr<const Volume> volume = volume_;
  VolumeLoader loader = loader_;
  building_ = std::async(std::launch::async, [req = std::move(req), volume, loader]() {
    Result r;
    const auto t0 = Clock::now();
    try {
      r.opt = req.opt;
      if (req.input) {
        r.volume = std::make_shared<const Volume>(loader(*req.input));
        r.input = *req.input;
      } else {
        r.volume = volume;
      }
      if (!r.volume) throw Error("no volume loaded");
      r.renderer = make_renderer(*r.volume, req.opt);
    } catch (const std::bad_alloc&) {
      r.error = "out of memory";
      r.failure = std::current_exception();
    } catch (const std::exception& e) {
      r.error = e.what();
      r.failure = std::current_exception();
    }
    r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return r;
  });
}

void ViewerCore::install(Result r) {
  if (!r.error.empty()) {
    error_ = r.error;
    failure_ = r.failure;
    if (!queued_) requested_ = installed_;  // the panel goes back to what is shown
    return;
  }
  renderer_.reset();  // give the old plan's memory back before holding on to the new one
  renderer_ = std::move(r.renderer);
  volume_ = std::move(r.volume);
  if (!r.input.empty()) input_ = r.input;
  installed_ = r.opt;
  prepare_seconds_ = r.seconds;
  ++frame_key_;
}

bool ViewerCore::poll() {
  if (!building_.valid() ||
      building_.wait_for(std::chrono::seconds(0)) != std::future_status::ready)
    return false;
  Result r = building_.get();
  const bool ok = r.error.empty();
  install(std::move(r));
  if (queued_) {
    Request q = std::move(*queued_);
    queued_.reset();
    start(std::move(q));
  }
  return ok;
}

void ViewerCore::wait_idle() {
  while (building_.valid()) {
    building_.wait();
    poll();
    if (!error_.empty() && !building_.valid()) {
      if (failure_) std::rethrow_exception(failure_);  // its category: the exit code
      throw Error(error_);
    }
  }
  if (!renderer_) throw Error(error_.empty() ? "no renderer" : error_);
}

std::string ViewerCore::busy_text() const {
  if (!building_.valid()) return "";
  const double s = std::chrono::duration<double>(Clock::now() - build_start_).count();
  char buf[32];
  std::snprintf(buf, sizeof buf, " ... %.1f s", s);
  return "preparing " + build_what_ + buf;
}

}  // namespace fvr::viewer
