#include "gui.h"

#include <cstdlib>
#include <imgui.h>
#include <imgui_impl_opengl3.h>

#include <algorithm>
#include <chrono>
#include <epoxy/gl.h>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include "engine/frames.h"
#include "engine/gl_context.h"
#include "engine/image.h"
#include "engine/renderer.h"
#include "engine/window.h"
#include "planning/plan_history.h"
#include "session.h"
#include "ui_theme.h"

namespace og::app {
namespace {

// ImGui context + OpenGL3 renderer backend, torn down in reverse.
struct ImGuiScope {
  explicit ImGuiScope(float scale) {
    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGui::GetIO().IniFilename = nullptr;  // the layout is fixed; nothing to remember
    apply_theme(scale);
    if (!ImGui_ImplOpenGL3_Init("#version 330 core")) throw std::runtime_error("ImGui OpenGL3 backend failed to start");
  }
  ~ImGuiScope() {
    ImGui_ImplOpenGL3_Shutdown();
    ImGui::DestroyContext();
  }
  // Rebuilds the fonts when the UI scale changed (outside a frame).
  void rescale(float& applied, float wanted) {
    if (applied == wanted) return;
    ImGui_ImplOpenGL3_DestroyFontsTexture();
    apply_theme(wanted);
    ImGui_ImplOpenGL3_CreateFontsTexture();
    applied = wanted;
  }
};

}  // namespace

int run_window(const std::string& case_path, const DemoOptions* demo) {
  gfx::Window window(1600, 1000, "OrthoGuide");
  float scale = window.content_scale();
  ImGuiScope imgui(scale);
  window.imgui_init();
  {
    Session session;
    session.state().ui.scale = scale;
    session.state().autosave_dir = plan::default_autosave_dir(std::getenv("XDG_STATE_HOME"), std::getenv("HOME"));
    const std::string nav_settings = default_nav_settings_path(std::getenv("XDG_CONFIG_HOME"), std::getenv("HOME"));
    session.nav().use_settings(nav_settings);
    if (!nav_settings.empty()) session.use_recent_cases((std::filesystem::path(nav_settings).parent_path() / "recent-cases").string());
    if (!session.state().autosave_dir.empty())
      session.nav().state().record_root = (std::filesystem::path(session.state().autosave_dir).parent_path() / "sessions").string();
    if (demo) session.open_demo(*demo);
    else session.open_case(case_path);
    while (!window.should_close() && !session.state().quit_requested) {
      window.poll_events(session.busy() ? 0.0 : 0.02);
      imgui.rescale(scale, session.state().ui.scale);
      ImGui_ImplOpenGL3_NewFrame();
      window.imgui_new_frame();
      ImGui::NewFrame();
      session.frame();
      ImGui::Render();
      int fw = 0, fh = 0;
      window.framebuffer_size(fw, fh);
      glBindFramebuffer(GL_FRAMEBUFFER, 0);
      glViewport(0, 0, fw, fh);
      glClearColor(0, 0, 0, 1);
      glClear(GL_COLOR_BUFFER_BIT);
      ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
      window.swap_buffers();
    }
  }
  window.imgui_shutdown();
  return 0;
}

struct HeadlessUi::Impl {
  gfx::HeadlessContext context;  // first: everything below needs it current
  float scale;
  ImGuiScope imgui;
  gfx::RenderTarget target;
  explicit Impl(float s) : scale(s), imgui(s) {}
};

HeadlessUi::HeadlessUi(float scale) : impl_(std::make_unique<Impl>(scale)) {}
HeadlessUi::~HeadlessUi() = default;

void HeadlessUi::rescale(float scale) { impl_->imgui.rescale(impl_->scale, scale); }

void HeadlessUi::frame(Session& session, int width, int height) {
  ImGuiIO& io = ImGui::GetIO();
  io.DisplaySize = ImVec2(float(width), float(height));
  io.DisplayFramebufferScale = ImVec2(1, 1);
  io.DeltaTime = 1.0f / 60.0f;  // a fixed step keeps snapshots deterministic
  rescale(session.state().ui.scale);
  ImGui_ImplOpenGL3_NewFrame();
  ImGui::NewFrame();
  session.frame();
  ImGui::Render();
  impl_->target.resize(width, height);
}

Image HeadlessUi::capture() {
  impl_->target.bind();
  glClearColor(0, 0, 0, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  glFinish();
  return impl_->target.read();
}

void snapshots(const std::vector<SnapshotOptions>& list) {
  if (list.empty()) return;
  HeadlessUi ui(list.front().scale);
  Session session;
  session.state().ui.scale = list.front().scale;
  session.open_case(list.front().volume);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  while (session.busy()) {
    ui.frame(session, list.front().width, list.front().height);
    if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error("timed out loading " + list.front().volume);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (!session.state().case_data.error.empty()) throw std::runtime_error(session.state().case_data.error);
  std::string plan_loaded, nhp_loaded;
  for (const SnapshotOptions& o : list) {
    if (o.volume != list.front().volume) throw std::invalid_argument("snapshots of one run must share the volume");
    if (o.plan != plan_loaded) {
      if (o.plan.empty()) {
        session.plan().reset();
      } else {
        session.plan_apply(plan_action::Load{o.plan});
        while (session.busy()) {
          ui.frame(session, o.width, o.height);
          if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error("timed out replaying " + o.plan);
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
        const std::string& msg = session.plan().state().message;
        if (!session.plan().state().result) throw std::runtime_error("the plan did not replay: " + msg);
      }
      plan_loaded = o.plan;
    }
    if (o.nhp_photo != nhp_loaded) {
      auto settle = [&](const char* what) {
        while (session.busy()) {
          ui.frame(session, o.width, o.height);
          if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error(std::string("timed out ") + what);
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
      };
      session.nhp().reset();
      if (!o.nhp_photo.empty()) {
        const NhpState& n = session.nhp().state();
        session.nhp_apply(nhp_action::LoadPhoto{o.nhp_photo});
        settle("reading the photograph");
        if (!n.photo) throw std::runtime_error(n.message);
        session.nhp_apply(nhp_action::Detect{});
        settle("finding the markers");
        session.nhp_apply(nhp_action::Solve{});
        settle("solving the head position");
        if (!n.solution) throw std::runtime_error(n.message);
      }
      nhp_loaded = o.nhp_photo;
    }
    PlanState& ps = session.plan().state();
    ps.preview_cut = o.preview_cut;
    for (int a = 0; a < 3; ++a) {
      ps.cut_point_mm[size_t(a)] = o.cut[size_t(a)];
      ps.cut_normal[size_t(a)] = o.cut[size_t(3 + a)];
    }
    ps.cut_radius_mm = o.cut[6];
    ps.selected_segment = -1;
    std::fill(ps.segment_opacity.begin(), ps.segment_opacity.end(), 1.0f);
    if (!o.select_segment.empty()) {
      for (size_t i = 0; ps.result && i < ps.result->segments.size(); ++i)
        if (ps.result->segments[i].name == o.select_segment) {
          ps.selected_segment = int(i);
          ps.segment_opacity[i] = std::clamp(o.selected_opacity, 0.1f, 1.0f);
        }
      if (ps.selected_segment < 0) throw std::runtime_error("the plan has no segment named '" + o.select_segment + "'");
    }
    if (o.stage) o.stage(session);
    if (o.plan_step) ps.step = *o.plan_step;
    else if (!o.select_segment.empty()) ps.step = PlanStep::Moves;
    session.state().ui.scale = o.scale;
    session.state().mode = o.mode;
    session.state().ui.show_help = o.show_help;
    // Two frames for ImGui to settle the layout (and whatever the first frame asked of the I/O
    // thread, such as the USB listing, back in the state: a snapshot must not depend on its timing),
    // a view change once the 3D target has its size, then the frame that is captured.
    ui.frame(session, o.width, o.height);
    while (session.busy()) {
      if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error("timed out settling " + o.out);
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      ui.frame(session, o.width, o.height);
    }
    ui.frame(session, o.width, o.height);
    if (!o.nhp_photo.empty()) {
      NhpState& n = session.nhp().state();
      n.view_photo = !o.nhp_after;
      n.step = o.nhp_step ? *o.nhp_step : o.nhp_after ? NhpStep::Apply : NhpStep::Solve;
      n.show_after = o.nhp_after;
      session.state().view.camera.view_frame.setIdentity();
      if (o.nhp_after && n.solution)
        session.state().view.camera.view_frame =
            view_frame_of(n.solution->R_nhp_ct).cast<float>();
    }
    session.set_standard_view(o.view);
    if (!o.frame_segment.empty()) {
      // That segment fills the view (the guidance numbers are beside it).
      for (size_t i = 0; ps.result && i < ps.result->segments.size(); ++i)
        if (ps.result->segments[i].name == o.frame_segment) ps.selected_segment = int(i);
      session.focus_selected();
      ps.selected_segment = -1;
    }
    if (!o.select_segment.empty()) {
      session.focus_selected();
      ps.scroll_to_move = true;
    }
    ui.frame(session, o.width, o.height);
    ui.frame(session, o.width, o.height);
    write_png(ui.capture(), o.out);
  }
}

void snapshot(const SnapshotOptions& options) { snapshots({options}); }

void demo_snapshots(const DemoOptions& demo, const std::vector<DemoShot>& shots, int width, int height, float scale) {
  HeadlessUi ui(scale);
  Session session;
  session.state().ui.scale = scale;
  session.open_demo(demo);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(10);
  while (session.demo() && !session.demo()->ready()) {
    if (session.demo()->failed()) throw std::runtime_error(session.demo()->message());
    if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error("the demo took more than 10 minutes: " + session.demo()->message());
    ui.frame(session, width, height);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (!session.demo()) throw std::runtime_error("the demo ended before it was ready");
  for (const DemoShot& shot : shots) {
    session.state().mode = shot.mode;
    // Frames for ImGui to lay the mode out and for the view to settle on entering it (Navigate
    // frames its segment), then the one captured.
    for (int i = 0; i < 4; ++i) ui.frame(session, width, height);
    write_png(ui.capture(), shot.out);
  }
}

}  // namespace og::app
