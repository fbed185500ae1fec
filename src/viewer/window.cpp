// The interactive window: GLFW for the window and input, Dear ImGui for the panel. Input goes
// through ViewerCore's handlers, the same ones that --events scripts drive.
#define GLFW_INCLUDE_NONE
#include "viewer/gl.hpp"  // the GL prototypes, before GLFW

#include <GLFW/glfw3.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>
#include <imgui.h>
#include <imgui_stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <iostream>

#include "fvr/error.hpp"
#include "fvr/filter.hpp"
#include "fvr/io.hpp"
#include "viewer/session.hpp"
#include "viewer/viewer.hpp"

namespace fvr::viewer {

namespace {

std::string g_glfw_error;

void on_glfw_error(int, const char* text) { g_glfw_error = text ? text : "unknown GLFW error"; }

[[noreturn]] void no_display(const std::string& why) {
  throw DeviceError(
      "no display available (" + why +
      "): run fvr view under X11, or render without a window: fvr view INPUT --headless "
      "--script FILE | --turntable N --out-dir DIR");
}

struct GlfwLibrary {
  GlfwLibrary() {
    glfwSetErrorCallback(on_glfw_error);
    const char* d = std::getenv("DISPLAY");
    const char* w = std::getenv("WAYLAND_DISPLAY");
    if ((!d || !*d) && (!w || !*w)) no_display("DISPLAY is not set");
    if (!glfwInit()) no_display("GLFW: " + g_glfw_error);
  }
  ~GlfwLibrary() { glfwTerminate(); }
};

struct GlfwWindow {
  GLFWwindow* w = nullptr;
  ~GlfwWindow() {
    if (w) glfwDestroyWindow(w);
  }
};

struct ImGuiSession {
  explicit ImGuiSession(GLFWwindow* w) {
    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGui::GetIO().IniFilename = nullptr;  // no imgui.ini files left behind
    ImGui::StyleColorsDark();
    // After fvr's callbacks are set: ImGui chains to them.
    if (!ImGui_ImplGlfw_InitForOpenGL(w, true) || !ImGui_ImplOpenGL3_Init("#version 330")) {
      ImGui::DestroyContext();
      throw DeviceError("Dear ImGui could not start on this OpenGL context");
    }
  }
  ~ImGuiSession() {
    ImGui_ImplOpenGL3_Shutdown();
    ImGui_ImplGlfw_Shutdown();
    ImGui::DestroyContext();
  }
};

// Maps a GLFW key to the viewer's key code (key_help()): letters, [ ] = - and Escape.
int translate_key(int key, int mods) {
  if (key >= GLFW_KEY_A && key <= GLFW_KEY_Z) {
    const int c = 'a' + (key - GLFW_KEY_A);
    return (mods & GLFW_MOD_SHIFT) ? c - 'a' + 'A' : c;
  }
  switch (key) {
    case GLFW_KEY_ESCAPE:
      return kKeyEscape;
    case GLFW_KEY_LEFT_BRACKET:
      return '[';
    case GLFW_KEY_RIGHT_BRACKET:
      return ']';
    case GLFW_KEY_EQUAL:
      return '=';
    case GLFW_KEY_MINUS:
      return '-';
    default:
      return 0;
  }
}

ViewerCore* core_of(GLFWwindow* w) { return static_cast<ViewerCore*>(glfwGetWindowUserPointer(w)); }

void on_mouse_button(GLFWwindow* w, int button, int action, int) {
  if (button != GLFW_MOUSE_BUTTON_LEFT) return;
  ViewerCore* core = core_of(w);
  if (action == GLFW_PRESS) {
    if (ImGui::GetIO().WantCaptureMouse) return;  // a click on the panel
    double x = 0, y = 0;
    glfwGetCursorPos(w, &x, &y);
    core->mouse_press(x, y);
  } else if (action == GLFW_RELEASE) {
    core->mouse_release();
  }
}

void on_cursor(GLFWwindow* w, double x, double y) { core_of(w)->mouse_move(x, y); }

void on_scroll(GLFWwindow* w, double, double dy) {
  if (!ImGui::GetIO().WantCaptureMouse) core_of(w)->scroll(dy);
}

void on_key(GLFWwindow* w, int key, int, int action, int mods) {
  if (action == GLFW_RELEASE || ImGui::GetIO().WantCaptureKeyboard) return;
  if (const int k = translate_key(key, mods)) core_of(w)->key(k);
}

// The first NAME_NNN.png in `dir` that does not exist yet.
std::string fresh_name(const std::string& dir, const std::string& stem, int& index) {
  for (;; ++index) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s_%03d.png", stem.c_str(), index);
    const std::string p = (std::filesystem::path(dir) / buf).string();
    std::error_code ec;
    if (!std::filesystem::exists(p, ec)) {
      ++index;
      return p;
    }
  }
}

// The default framebuffer (after the panel is drawn, before the swap) as an RGB PNG.
void write_screenshot(int w, int h, const std::string& path) {
  std::vector<unsigned char> rgb(static_cast<std::size_t>(w) * h * 3), flipped(rgb.size());
  glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  glReadBuffer(GL_BACK);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, w, h, GL_RGB, GL_UNSIGNED_BYTE, rgb.data());
  gl_check("reading back the window");
  const std::size_t row = static_cast<std::size_t>(w) * 3;
  for (int y = 0; y < h; ++y)  // GL's row 0 is the bottom one
    std::copy_n(rgb.data() + row * (h - 1 - y), row, flipped.data() + row * y);
  write_png_rgb8(flipped, w, h, path);
}

struct Panel {
  std::string volume_edit;
  float pad_edit = 2.0f;
  int save_index = 0, shot_index = 0;
  std::string last_saved;
  float right = 0;  ///< the panel's right edge (window pixels), last frame
};

void draw_panel(ViewerCore& core, const Presenter& presenter, Panel& p, bool& save,
                bool& screenshot) {
  ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
  ImGui::SetNextWindowBgAlpha(0.85f);
  ImGui::Begin("fvr view", nullptr, ImGuiWindowFlags_AlwaysAutoResize);
  Renderer* r = core.renderer();
  if (r) {
    const Detector& d = r->detector();
    ImGui::TextUnformatted(r->description().c_str());
    ImGui::Text("image %d x %d, pixel %.3g x %.3g", d.width, d.height, d.du, d.dv);
  }
  ImGui::Text("display: %s", upload_path_text(presenter.path()).c_str());
  if (!presenter.interop_note().empty()) ImGui::TextWrapped("%s", presenter.interop_note().c_str());
  ImGui::Text("%.1f fps   render %.2f ms   display %.3f ms", ImGui::GetIO().Framerate,
              presenter.render_ms, presenter.display_ms);
  if (r) {
    const StageTimes t = r->times();
    ImGui::Text("slice %.2f  ifft2d %.2f  crop %.2f  total %.2f ms", t.slice_ms, t.ifft2d_ms,
                t.crop_ms, t.total_ms);
    ImGui::Text("prepared in %.2f s (pad+comp %.0f ms, fft3d %.0f ms)", core.prepare_seconds(),
                t.prepare_ms, t.fft3d_ms);
  }
  if (core.busy()) {
    static const char spin[] = "|/-\\";
    ImGui::TextColored(ImVec4(1, 0.8f, 0.3f, 1), "%c %s", spin[(ImGui::GetFrameCount() / 8) % 4],
                       core.busy_text().c_str());
  }
  if (!core.error().empty())
    ImGui::TextColored(ImVec4(1, 0.4f, 0.4f, 1), "error: %s", core.error().c_str());

  ImGui::Separator();
  RenderOptions o = core.requested_options();
  bool changed = false;
  if (ImGui::BeginCombo("filter", filter_name(o.filter).c_str())) {
    for (FilterKind k : all_filter_kinds()) {
      FilterSpec f;
      f.kind = k;
      if (ImGui::Selectable(filter_name(f).c_str(), k == o.filter.kind) && k != o.filter.kind) {
        o.filter = f;
        changed = true;
      }
    }
    ImGui::EndCombo();
  }
  if (!ImGui::IsAnyItemActive()) p.pad_edit = static_cast<float>(o.pad);
  ImGui::SliderFloat("pad", &p.pad_edit, 1.0f, 4.0f, "%.2f");
  if (ImGui::IsItemDeactivatedAfterEdit()) {
    o.pad = std::round(p.pad_edit * 4.0) / 4.0;
    changed = true;
  }
  bool comp = o.compensate;
  if (ImGui::Checkbox("compensation", &comp)) {
    o.compensate = comp;
    changed = true;
  }
  int backend = o.backend == Backend::cuda ? 1 : 0;
  ImGui::RadioButton("cpu", &backend, 0);
  ImGui::SameLine();
  ImGui::BeginDisabled(!backend_available(Backend::cuda));
  ImGui::RadioButton("cuda", &backend, 1);
  ImGui::EndDisabled();
  if ((backend == 1) != (o.backend == Backend::cuda)) {
    o.backend = backend == 1 ? Backend::cuda : Backend::cpu;
    changed = true;
  }
  if (changed) core.request_options(o);

  ImGui::Separator();
  IntensityMap& m = core.map();
  int mode = m.mode == MapMode::scale ? 1 : 0;
  if (ImGui::RadioButton("window/level", &mode, 0) && m.mode == MapMode::scale) core.key('m');
  ImGui::SameLine();
  if (ImGui::RadioButton("scale", &mode, 1) && m.mode != MapMode::scale) core.key('m');
  if (m.mode == MapMode::scale) {
    float s = static_cast<float>(m.scale);
    if (ImGui::DragFloat("scale", &s, std::max(1e-6f, std::abs(s) * 0.01f), 0, 0, "%.4g"))
      m.scale = s;
  } else if (m.mode == MapMode::window) {
    float w = static_cast<float>(m.window), l = static_cast<float>(m.level);
    if (ImGui::DragFloat("window", &w, std::max(1e-6f, w * 0.01f), 1e-6f, 1e30f, "%.4g"))
      m.window = std::max(1e-6f, w);
    if (ImGui::DragFloat("level", &l, std::max(1e-6f, w * 0.005f), 0, 0, "%.4g")) m.level = l;
  }
  bool tr = m.transmission;
  if (ImGui::Checkbox("exp(-mu x)", &tr)) core.key('e');
  if (m.transmission) {
    ImGui::SameLine();
    float mu = static_cast<float>(m.mu);
    ImGui::SetNextItemWidth(90);
    if (ImGui::DragFloat("mu", &mu, std::max(1e-6f, mu * 0.01f), 1e-6f, 1e6f, "%.4g"))
      m.mu = std::max(1e-6f, mu);
  }
  ImGui::SameLine();
  ImGui::Checkbox("invert", &m.invert);
  if (ImGui::Button("auto window (a)")) core.key('a');

  ImGui::Separator();
  if (ImGui::Button("reset view (r)")) core.key('r');
  ImGui::SameLine();
  if (ImGui::Button("save frame (s)")) save = true;
  ImGui::SameLine();
  if (ImGui::Button("screenshot (S)")) screenshot = true;
  if (!p.last_saved.empty()) ImGui::Text("saved %s", p.last_saved.c_str());
  ImGui::InputText("volume", &p.volume_edit);
  ImGui::SameLine();
  if (ImGui::Button("load") && !p.volume_edit.empty()) core.request_volume(p.volume_edit);
  if (ImGui::CollapsingHeader("keys"))
    for (const std::string& k : key_help()) ImGui::TextUnformatted(k.c_str());
  p.right = ImGui::GetWindowPos().x + ImGui::GetWindowSize().x;
  ImGui::End();
}

}  // namespace

int run_window(const ViewerConfig& cfg) {
  check_config(cfg, false);
  std::deque<ScriptCommand> events;
  if (!cfg.script.empty())
    for (ScriptCommand& c : read_script(cfg.script)) events.push_back(std::move(c));

  GlfwLibrary glfw;
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  GlfwWindow window;
  const std::string title = "fvr view - " + cfg.input;
  window.w = glfwCreateWindow(cfg.window_width, cfg.window_height, title.c_str(), nullptr, nullptr);
  if (!window.w) no_display("GLFW could not open an OpenGL 3.3 window: " + g_glfw_error);
  glfwMakeContextCurrent(window.w);
  glfwSwapInterval(events.empty() ? 1 : 0);

  ViewerCore core(cfg.input, cfg.loader, cfg.options, cfg.initial_view, cfg.map);
  core.panel_visible = cfg.panel;
  glfwSetWindowUserPointer(window.w, &core);
  glfwSetMouseButtonCallback(window.w, on_mouse_button);
  glfwSetCursorPosCallback(window.w, on_cursor);
  glfwSetScrollCallback(window.w, on_scroll);
  glfwSetKeyCallback(window.w, on_key);
  ImGuiSession imgui(window.w);
  ImageDisplay display;
  Presenter presenter(core, display);
  Panel panel;
  int settle_frames = 0;  // frames to draw before the next scripted command (the panel's layout)

  while (!glfwWindowShouldClose(window.w) && !core.quit_requested) {
    if (events.empty() && !core.busy())
      glfwWaitEventsTimeout(0.1);  // idle: no busy loop
    else
      glfwPollEvents();
    core.poll();

    int ww = 0, wh = 0, fw = 0, fh = 0;
    glfwGetWindowSize(window.w, &ww, &wh);
    glfwGetFramebufferSize(window.w, &fw, &fh);
    core.set_window_size(ww, wh);

    // Scripted events: one a frame, each once the renderer is ready, so that every frame
    // a script saves shows what the commands before it asked for.
    std::string save_name, shot_name;
    if (!events.empty() && !core.busy() && core.renderer() && settle_frames-- <= 0) {
      if (!core.error().empty()) throw Error(core.error());
      ScriptCommand c = std::move(events.front());
      events.pop_front();
      using K = ScriptCommand::Kind;
      if (c.kind == K::save) {
        save_name = (std::filesystem::path(cfg.out_dir) / c.name).string();
      } else if (c.kind == K::screenshot) {
        shot_name = (std::filesystem::path(cfg.out_dir) / c.name).string();
      } else if (c.kind == K::quit) {
        core.quit_requested = true;
      } else {
        apply_command(core, c);
      }
      settle_frames = 2;
    }

    presenter.update();
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glViewport(0, 0, fw, fh);
    glClearColor(0.12f, 0.12f, 0.14f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    if (display.width() > 0) {
      // Zoom 1: the image fits the part of the window right of the panel, centred there.
      const double scale = ww > 0 ? static_cast<double>(fw) / ww : 1.0;
      const double left = core.panel_visible ? std::min<double>(panel.right * scale, fw / 2.0) : 0;
      const double fit =
          std::min((fw - left) / display.width(), static_cast<double>(fh) / display.height());
      display.draw(fw, fh, fit * core.zoom(), left / 2);
    }

    bool save = false, shot = false;
    ImGui_ImplOpenGL3_NewFrame();
    ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    if (core.panel_visible) draw_panel(core, presenter, panel, save, shot);
    ImGui::Render();
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());

    save = save || core.save_requested;
    shot = shot || core.screenshot_requested;
    core.save_requested = core.screenshot_requested = false;
    if (save && save_name.empty()) save_name = fresh_name(cfg.out_dir, "frame", panel.save_index);
    if (shot && shot_name.empty())
      shot_name = fresh_name(cfg.out_dir, "screenshot", panel.shot_index);
    if (!save_name.empty() && display.width() > 0) {
      write_frame_png(presenter.frame(), save_name);
      panel.last_saved = save_name;
    }
    if (!shot_name.empty()) {
      write_screenshot(fw, fh, shot_name);
      panel.last_saved = shot_name;
    }
    glfwSwapBuffers(window.w);
  }
  if (!cfg.quiet && !cfg.script.empty())
    std::cout << "display:  " << gl_description()
              << "\npath:     " << upload_path_text(presenter.path()) << "\n";
  return 0;
}

}  // namespace fvr::viewer
