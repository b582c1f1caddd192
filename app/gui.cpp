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

int run_window(const std::string& case_path) {
  gfx::Window window(1600, 1000, "OrthoGuide");
  float scale = window.content_scale();
  ImGuiScope imgui(scale);
  window.imgui_init();
  {
    Session session;
    session.state().ui.scale = scale;
    session.state().autosave_dir = plan::default_autosave_dir(std::getenv("XDG_STATE_HOME"), std::getenv("HOME"));
    session.nav_use_settings(default_nav_settings_path(std::getenv("XDG_CONFIG_HOME"), std::getenv("HOME")));
    if (!session.state().autosave_dir.empty())
      session.state().nav.record_root = (std::filesystem::path(session.state().autosave_dir).parent_path() / "sessions").string();
    session.open_case(case_path);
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
        session.state().plan = {};
      } else {
        session.plan_load(o.plan);
        while (session.busy()) {
          ui.frame(session, o.width, o.height);
          if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error("timed out replaying " + o.plan);
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
        const std::string& msg = session.state().plan.message;
        if (!session.state().plan.result) throw std::runtime_error("the plan did not replay: " + msg);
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
      session.state().nhp = {};
      if (!o.nhp_photo.empty()) {
        session.nhp_load_photo(o.nhp_photo);
        settle("reading the photograph");
        if (!session.state().nhp.photo) throw std::runtime_error(session.state().nhp.message);
        session.nhp_detect();
        settle("finding the markers");
        session.nhp_solve();
        settle("solving the head position");
        if (!session.state().nhp.solution) throw std::runtime_error(session.state().nhp.message);
      }
      nhp_loaded = o.nhp_photo;
    }
    PlanState& ps = session.state().plan;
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
    if (o.nav != NavScene::None) stage_nav_scene(session, o.nav);
    session.state().ui.scale = o.scale;
    session.state().mode = o.mode;
    session.state().ui.show_help = o.show_help;
    // Two frames for ImGui to settle the layout, a view change once the 3D target has its size,
    // then the frame that is captured.
    ui.frame(session, o.width, o.height);
    ui.frame(session, o.width, o.height);
    if (!o.nhp_photo.empty()) {
      NhpState& n = session.state().nhp;
      n.view_photo = !o.nhp_after;
      n.scroll_to_result = true;
      n.show_after = o.nhp_after;
      session.state().view.camera.view_frame.setIdentity();
      if (o.nhp_after && n.solution)
        session.state().view.camera.view_frame =
            view_frame_of(n.solution->R_nhp_ct).cast<float>();
    }
    session.set_standard_view(o.view);
    if (o.nav != NavScene::None) {
      // The maxilla fills the view (above the guidance table); the panel shows its top.
      for (size_t i = 0; ps.result && i < ps.result->segments.size(); ++i)
        if (ps.result->segments[i].name == "maxilla") ps.selected_segment = int(i);
      session.focus_selected();
      ps.selected_segment = -1;
      session.state().view.camera.pan(0, -0.18f * float(o.height), float(o.height));
      session.state().nav.scroll_to_top = o.nav != NavScene::Capturing;
      session.state().nav.scroll_to_capture = o.nav == NavScene::Capturing;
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

void stage_nav_scene(Session& session, NavScene scene) {
  using Eigen::AngleAxisd;
  using Eigen::Isometry3d;
  using Eigen::Vector3d;
  session.nav_disconnect();
  session.state().nav = NavState{};
  NavState& n = session.state().nav;
  // The USB list is the machine's: a fixed one keeps the pictures the same everywhere.
  n.usb_listed = true;
  nav::UsbDevice ftdi;
  ftdi.vendor_id = 0x0403;
  ftdi.product_id = 0x6001;
  ftdi.description = "FTDI FT232R USB-serial";
  ftdi.tty = "/dev/ttyUSB0";
  n.usb_devices = {ftdi};
  if (scene == NavScene::None) return;
  session.nav_use_current_plan();
  const auto& staged_plan = n.guidance.plan();
  if (!staged_plan || !staged_plan->find_segment("maxilla")) throw std::runtime_error("navigate snapshots need a plan with a maxilla");
  if (scene == NavScene::Disconnected) return;
  // The scenario (tracker frame, mm): head and marker poses, the registration.
  Isometry3d T_ct_tracker = Isometry3d::Identity();
  T_ct_tracker.linear() = (AngleAxisd(1.2, Vector3d::UnitX()) * AngleAxisd(0.3, Vector3d::UnitZ())).toRotationMatrix();
  T_ct_tracker.translation() = Vector3d(130, -190, 1400);
  Isometry3d T_tracker_head = Isometry3d::Identity();
  T_tracker_head.linear() = AngleAxisd(0.17, Vector3d::UnitY()).toRotationMatrix();
  T_tracker_head.translation() = Vector3d(-60, 40, -1400);
  Isometry3d T_tracker_maxR = Isometry3d::Identity();
  T_tracker_maxR.linear() = AngleAxisd(0.35, Vector3d::UnitX()).toRotationMatrix();
  T_tracker_maxR.translation() = Vector3d(10, -20, -1450);
  Isometry3d T_tracker_maxPi = Isometry3d::Identity();
  T_tracker_maxPi.linear() = AngleAxisd(0.44, Vector3d::UnitX()).toRotationMatrix();
  T_tracker_maxPi.translation() = Vector3d(15, -25, -1440);
  // The probe's tip (tool frame (0, 0, -160)) on the first point of interest's planned position,
  // its shaft going anterior and up; its tracker pose follows the head.
  const Isometry3d T_ct_head = T_ct_tracker * T_tracker_head;
  Isometry3d T_ct_probe = Isometry3d::Identity();
  for (const auto& p : staged_plan->points)
    if (p.segment == "maxilla") {
      const Vector3d d = Vector3d(0, -1, 0.6).normalized();
      T_ct_probe.linear() = Eigen::Quaterniond::FromTwoVectors(Vector3d::UnitZ(), d).toRotationMatrix();
      T_ct_probe.translation() = p.planned_ct_mm + 160.0 * d;
      break;
    }
  Isometry3d T_tracker_probe = T_tracker_head * T_ct_head.inverse() * T_ct_probe;
  std::uint64_t frame = 1000;
  auto inject = [&](const char* tool, const Isometry3d& T, std::int64_t t_ns, nav::ToolStatus status) {
    nav::TrackerSample smp;
    smp.set_tool_name(tool);
    smp.set_T_tracker_tool(T.matrix());
    smp.device_frame = frame;
    smp.host_time_ns = t_ns;
    smp.status = status;
    session.nav_inject(smp);
  };
  // Two frames 1 s (60 device frames) apart per instant, so every tool shows its 60 Hz.
  auto instant = [&](std::int64_t t_ns, const Isometry3d& head, const Isometry3d& maxilla, nav::ToolStatus maxilla_status) {
    for (int k = 0; k < 2; ++k) {
      const std::int64_t t = t_ns - (1 - k) * 1'000'000'000;
      inject("head", head, t, nav::ToolStatus::Ok);
      inject("maxilla", maxilla, t, maxilla_status);
      inject("probe", T_tracker_probe, t, nav::ToolStatus::Ok);
      frame += 60;
    }
    n.clock_override_ns = t_ns + 12'000'000;  // 12 ms tracker-to-screen
    session.nav_update();
  };
  const std::int64_t t0 = 1'000'000'000'000;
  // The tools held still for 0.6 s at 60 Hz: the hold-still window (0.5 s) fills.
  auto hold_still = [&](std::int64_t t_ns, const Isometry3d& head, const Isometry3d& marker, const Isometry3d& probe, int frames) {
    std::int64_t t = t_ns;
    for (int k = 0; k < frames; ++k, t += 16'666'667) {
      inject("head", head, t, nav::ToolStatus::Ok);
      inject("maxilla", marker, t, nav::ToolStatus::Ok);
      inject("probe", probe, t, nav::ToolStatus::Ok);
      ++frame;
    }
    n.clock_override_ns = t;
    session.nav_update();
  };
  instant(t0, T_tracker_head, T_tracker_maxR, nav::ToolStatus::Ok);
  if (scene == NavScene::Collecting) {
    // Six CT fiducials around the maxilla's points; four recorded with the probe (tracker frame,
    // each held still for the window at 60 Hz, small known errors), the fourth 1.6 mm off and
    // excluded.
    Vector3d centre = Vector3d::Zero();
    for (const auto& p : staged_plan->points) centre += p.initial_ct_mm;
    if (!staged_plan->points.empty()) centre /= double(staged_plan->points.size());
    const Vector3d offsets[6] = {{-30, -15, -10}, {30, -15, -10}, {-25, 10, 15}, {25, 10, 15}, {0, -25, 20}, {0, 20, -20}};
    std::vector<nav::NamedPoint> ct;
    for (int i = 0; i < 6; ++i) ct.push_back({"F" + std::to_string(i + 1), centre + offsets[i]});
    n.guidance.set_role(nav::Role::Probe, "probe");
    const nav::ProbeTip tip{"probe", Vector3d(0, 0, -160)};
    n.guidance.start_collection(tip, ct);
    const Vector3d errors[4] = {{0.15, -0.1, 0.05}, {-0.1, 0.2, 0.1}, {0.05, 0.1, -0.25}, {1.2, -0.8, 0.7}};
    std::int64_t t = t0 + 100'000'000;
    for (int i = 0; i < 4; ++i) {
      n.clock_override_ns = t;
      if (!session.nav_collect_record()) throw std::runtime_error(n.message);
      const Vector3d p_tracker = T_ct_tracker.inverse() * (ct[size_t(i)].p_mm + errors[i]);
      Isometry3d T = T_tracker_probe;
      T.translation() = p_tracker - T.linear() * tip.tip_probe_mm;
      hold_still(t, T_tracker_head, T_tracker_maxR, T, 37);
      if (n.guidance.collection()->recorded() != size_t(i + 1)) throw std::runtime_error(n.message);
      t += 1'000'000'000;
    }
    session.nav_collect_toggle_exclude(3);
    session.nav_update();
    return;
  }
  nav::RegistrationResult reg;
  reg.T_ct_tracker = T_ct_tracker;
  reg.fre_rms_mm = 0.31;
  const double residuals[6] = {0.22, 0.35, 0.28, 0.41, 0.19, 0.33};
  for (int i = 0; i < 6; ++i) reg.residuals.push_back({"F" + std::to_string(i + 1), residuals[i], true});
  session.nav_set_registration(reg, "registration.json");
  if (scene == NavScene::Registration) return;
  if (!session.nav_capture_registration()) throw std::runtime_error(n.message);
  if (scene == NavScene::Capturing) {  // 0.3 s into the 0.5 s hold
    hold_still(t0 + 20'000'000, T_tracker_head, T_tracker_maxR, T_tracker_probe, 19);
    return;
  }
  hold_still(t0 + 20'000'000, T_tracker_head, T_tracker_maxR, T_tracker_probe, 37);
  if (!n.guidance.registration_pose_captured()) throw std::runtime_error(n.message);
  instant(t0 + 3'000'000'000, T_tracker_head, T_tracker_maxPi, nav::ToolStatus::Ok);
  if (!session.nav_capture_maxilla()) throw std::runtime_error(n.message);
  hold_still(t0 + 3'020'000'000, T_tracker_head, T_tracker_maxPi, T_tracker_probe, 37);
  if (!n.guidance.chain()) throw std::runtime_error(n.message);
  // Now: the patient's head turned a little (it cancels) and the maxilla moved by the plan's move
  // (plus 2 mm along CT +x when out of tolerance).
  Isometry3d T_now_init = staged_plan->find_segment("maxilla")->T_plan_init;
  if (scene == NavScene::OutOfTolerance) T_now_init = Eigen::Translation3d(2.5, 0, 0) * T_now_init;
  Isometry3d patient = Isometry3d::Identity();
  patient.linear() = AngleAxisd(0.05, Vector3d::UnitZ()).toRotationMatrix();
  patient.translation() = Vector3d(4, -3, 2);
  const Isometry3d T_tracker_head_now = patient * T_tracker_head;
  const Isometry3d T_ct_maxPi = T_ct_tracker * T_tracker_maxPi;
  T_tracker_probe = T_tracker_head_now * T_ct_head.inverse() * T_ct_probe;
  const Isometry3d T_tracker_maxP = T_tracker_head_now * T_ct_head.inverse() * T_now_init * T_ct_maxPi;
  instant(t0 + 6'000'000'000, T_tracker_head_now, T_tracker_maxP,
          scene == NavScene::ToolMissing ? nav::ToolStatus::Missing : nav::ToolStatus::Ok);
  if (scene == NavScene::Stale) n.clock_override_ns = t0 + 6'000'000'000 + 250'000'000;
  session.nav_update();
}

}  // namespace og::app
