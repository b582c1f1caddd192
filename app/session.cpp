#include "session.h"

#include <imgui.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <filesystem>
#include <cstdlib>
#include <optional>

#include "engine/error.h"
#include "engine/frames.h"
#include "engine/isosurface.h"
#include "engine/mesh_io.h"
#include "engine/file_io.h"
#include "engine/mesh_ops.h"
#include "engine/recent_files.h"
#include "engine/volume_io.h"

namespace og::app {

const char* mode_name(Mode m) {
  switch (m) {
    case Mode::Plan: return "plan";
    case Mode::Nhp: return "nhp";
    case Mode::Navigate: return "navigate";
  }
  return "plan";
}

bool parse_mode(const std::string& s, Mode& out) {
  for (Mode m : {Mode::Plan, Mode::Nhp, Mode::Navigate})
    if (s == mode_name(m)) {
      out = m;
      return true;
    }
  return false;
}

Session::Session() {
  const SliceAxis axes[3] = {SliceAxis::Axial, SliceAxis::Coronal, SliceAxis::Sagittal};
  for (int i = 0; i < 3; ++i) state_.view.slices[size_t(i)].axis = axes[i];
  nav_load_tool_models();
}

namespace {
const char* const kToolModelFiles[nav::kRoleCount] = {"head_reference.glb", "maxilla_marker.glb", "probe.glb",
                                                      "registration_body.glb"};
}  // namespace

void Session::nav_load_tool_models() {
  const char* env = std::getenv("OG_TOOL_MODELS_DIR");
  const std::string dir = env && *env ? std::string(env) : std::string(OG_ASSET_DIR).append("/tools");
  io_.run([this, dir] {
    auto meshes = std::make_shared<std::array<std::optional<Mesh>, nav::kRoleCount>>();
    std::string missing;
    for (size_t i = 0; i < nav::kRoleCount; ++i) {
      const std::string path = dir + "/" + kToolModelFiles[i];
      try {
        (*meshes)[i] = read_glb(path);
      } catch (const std::exception& e) {
        missing.append(missing.empty() ? "" : "; ").append(e.what());
      }
    }
    return std::function<void()>([this, meshes, missing] {
      for (size_t i = 0; i < nav::kRoleCount; ++i)
        if ((*meshes)[i]) nav_tool_gpu_[i] = renderer_.upload(*(*meshes)[i]);
      if (!missing.empty()) nav_.state().message = "Tool models not loaded: " + missing;
    });
  });
}

Session::~Session() {
  if (state_.job.progress) state_.job.progress->cancel = true;
  if (worker_.joinable()) worker_.join();
  nav_.disconnect();  // the client goes before the demo's simulated tracker
  demo_.reset();
}

void Session::open_demo(DemoOptions options) {
  demo_saved_autosave_dir_ = state_.autosave_dir;
  demo_saved_nav_settings_ = nav_.state().settings_path;
  demo_saved_record_root_ = nav_.state().record_root;
  state_.autosave_dir.clear();  // the demo's plan is not the user's work
  demo_ = std::make_unique<Demo>(std::move(options));
}

void Session::end_demo() {
  if (!demo_) return;
  // Nothing of the demo goes on with the case that replaces it: not its tracker, its registration,
  // its captures or its photograph.
  nav_.reset();
  demo_.reset();
  nhp_.reset();
  state_.autosave_dir = demo_saved_autosave_dir_;
  nav_.state().record_root = demo_saved_record_root_;
  if (!demo_saved_nav_settings_.empty()) nav_.use_settings(demo_saved_nav_settings_);
}

void Session::post(std::function<void()> fn) {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  queue_.push_back(std::move(fn));
}

void Session::drain() {
  std::vector<std::function<void()>> q;
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    q.swap(queue_);
  }
  for (auto& fn : q) fn();
}

bool Session::busy() const {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  return state_.job.running() || !queue_.empty() || !io_.idle();
}

void Session::start_job(const std::string& label, std::function<void(Progress&)> work) {
  if (state_.job.progress) state_.job.progress->cancel = true;
  if (worker_.joinable()) worker_.join();
  drain();  // results of the cancelled job, if any, are applied or dropped now
  auto progress = std::make_shared<Progress>();
  state_.job.label = label;
  state_.job.progress = progress;
  worker_ = std::thread([this, progress, work = std::move(work)] {
    std::string error;
    try {
      work(*progress);
    } catch (const Cancelled&) {
    } catch (const std::exception& e) {
      error = e.what();
    }
    post([this, error, progress] {
      if (state_.job.progress == progress) state_.job = {};
      if (!error.empty()) state_.case_data.error = error;
    });
  });
}

void Session::run_job(const std::string& label, Job job) {
  start_job(label, [this, job = std::move(job)](Progress& progress) {
    if (auto apply = job(progress)) post(std::move(apply));
  });
}

NhpEffect Session::nhp_apply(const NhpAction& action) {
  NhpEffect effect = nhp_.apply(action, {state_.case_data.volume, state_.view.cursor_mm}, state_.job.running());
  if (effect.frame_op) plan_push(*effect.frame_op);
  if (effect.view_frame) {
    state_.view.camera.view_frame = effect.view_frame->cast<float>();
    set_standard_view(StandardView::Frontal);
  }
  return effect;
}

PlanContext Session::plan_context() const {
  return {state_.case_data.volume, state_.case_data.path, state_.case_data.bone_iso_hu, state_.autosave_dir};
}

PlanEffect Session::plan_apply(const PlanAction& action) {
  const PlanEffect effect = plan_.apply(action, plan_context());
  if (effect.focus_selected) focus_selected();
  return effect;
}

void Session::plan_push(plan::Op op) { plan_apply(plan_action::AddOps{{std::move(op)}}); }

void Session::sync_plan_result() {
  const std::shared_ptr<const plan::CaseResult>& r = plan_.state().result;
  if (r == synced_result_) return;
  synced_result_ = r;
  std::map<const Mesh*, gfx::MeshId> gpu;
  std::map<const Mesh*, int> pick;
  segment_gpu_.clear();
  segment_pick_.clear();
  for (size_t i = 0; r && i < r->segments.size(); ++i) {
    const plan::CaseSegment& s = r->segments[i];
    const Mesh* m = s.mesh.get();
    gfx::MeshId id = -1;
    int pk = -1;
    if (m) {
      if (auto it = segment_gpu_cache_.find(m); it != segment_gpu_cache_.end()) id = it->second;
      else id = renderer_.upload(*m);
      if (auto it = segment_pick_cache_.find(m); it != segment_pick_cache_.end()) pk = it->second;
      else pk = picker_.add_mesh(*m);
      gpu[m] = id;
      pick[m] = pk;
      picker_.set_transform(pk, s.T_plan_init.matrix().cast<float>());
      picker_.set_visible(pk, true);
    }
    segment_gpu_.push_back(id);
    segment_pick_.push_back(pk);
  }
  for (const auto& [m, id] : segment_gpu_cache_)
    if (!gpu.count(m)) renderer_.release(id);
  for (const auto& [m, id] : segment_pick_cache_)
    if (!pick.count(m)) picker_.remove(id);
  segment_gpu_cache_ = std::move(gpu);
  segment_pick_cache_ = std::move(pick);
  if (r) {
    // Standard views in the case's anatomical axes (the NHP's once it has one): the CT-axis
    // convention of Camera::set_view, x patient left, y posterior, z superior, in the world (CT) frame.
    const Eigen::Matrix3d view_frame = view_frame_of(r->frame.T_anat_ct.linear());
    state_.view.camera.view_frame = view_frame.cast<float>();
    for (auto& sl : state_.view.slices) sl.frame = view_frame.cast<float>();
  }
  // Picks go to the segments when there are any (the whole-bone surface is hidden then).
  if (bone_pick_ >= 0)
    picker_.set_visible(bone_pick_, std::all_of(segment_pick_.begin(), segment_pick_.end(), [](int k) { return k < 0; }));
}

std::string case_summary_text(const CaseData& c, bool show_identifiers) {
  std::string s = std::filesystem::path(c.path).filename().string();
  if (show_identifiers && c.volume) {
    const Volume& v = *c.volume;
    if (!v.patient_name.empty()) s.append("\npatient ").append(v.patient_name);
    if (!v.patient_id.empty()) s.append("\npatient ID ").append(v.patient_id);
  }
  return s;
}

void Session::extract_on_worker(const std::shared_ptr<const Volume>& volume, float iso, Progress& progress) {
  IsoSurfaceOptions opt;
  opt.iso = iso;
  opt.progress = &progress;
  auto mesh = std::make_shared<const Mesh>(extract_isosurface(*volume, opt));
  SurfaceStats st;
  const MeshTopology topo = mesh_topology(*mesh);
  st.triangles = mesh->triangle_count();
  st.vertices = mesh->vertex_count();
  st.components = topo.components;
  st.watertight = topo.watertight();
  st.area_mm2 = mesh_area_mm2(*mesh);
  st.volume_mm3 = mesh_signed_volume_mm3(*mesh);
  post([this, mesh, iso, st] { apply_bone(mesh, iso, st); });
  // A lighter copy for drawing while the view moves (software OpenGL draws 5x fewer triangles
  // faster); picking always uses the full surface.
  if (mesh->triangle_count() > 200000 && !progress.cancel) {
    post([this] {
      if (state_.job.running()) state_.job.label = "Preparing a light copy for moving the view";
    });
    auto lod = std::make_shared<const Mesh>(simplify(*mesh, 0.2f));
    post([this, mesh, lod] { apply_bone_lod(mesh, lod); });
  }
}

void Session::open_case(const std::string& path) {
  // The open case stays until the new one has been read: a path that does not load loses nothing
  // (the error is said where Open was pressed and in the status bar).
  state_.case_data.error.clear();
  const float iso = kIsoBoneHU;
  start_job("Loading " + path, [this, path, iso](Progress& progress) {
    auto volume = std::make_shared<const Volume>(read_volume(path));
    post([this, volume, path] {
      if (demo_ && path != demo_->case_path()) end_demo();
      // Another patient's case: Navigate's plan, registration and captures, and NHP's photograph,
      // markers and solution, were the last case's.
      if (!state_.case_data.path.empty() && state_.case_data.path != path) {
        nav_.forget_case();
        nhp_.reset();
      }
      state_.case_data = {};
      plan_.reset();  // its surfaces go at the next sync_plan_result
      state_.case_data.path = path;
      state_.view.cursor_mm.reset();
      state_.view.last_pick.reset();
      state_.view.camera_initialised = false;
      step_chosen_for_case_ = false;
      if (bone_gpu_ >= 0) renderer_.release(bone_gpu_);
      if (bone_lod_gpu_ >= 0) renderer_.release(bone_lod_gpu_);
      bone_gpu_ = bone_lod_gpu_ = -1;
      if (bone_pick_ >= 0) picker_.remove(bone_pick_);
      bone_pick_ = -1;
      apply_volume(volume);
      if (!demo_) remember_case(path);
    });
    extract_on_worker(volume, iso, progress);
  });
}

void Session::use_recent_cases(const std::string& file) {
  recent_file_ = file;
  if (file.empty()) return;
  io_.run([this, file]() -> std::function<void()> {
    std::vector<std::string> list;
    try {
      if (std::filesystem::exists(file)) list = parse_recent_files(read_whole_file(file));
    } catch (const std::exception&) {
      // an unreadable list is an empty one; the next open writes it anew
    }
    return [this, list] {
      for (auto it = list.rbegin(); it != list.rend(); ++it) recent_cases_ = with_recent_file(recent_cases_, *it);
    };
  });
}

void Session::remember_case(const std::string& path) {
  std::error_code ec;
  const std::string abs = std::filesystem::absolute(path, ec).lexically_normal().string();
  recent_cases_ = with_recent_file(recent_cases_, ec ? path : abs);
  if (recent_file_.empty()) return;
  io_.run([file = recent_file_, list = recent_cases_]() -> std::function<void()> {
    try {
      std::filesystem::create_directories(std::filesystem::path(file).parent_path());
      write_file_atomic(file, format_recent_files(list));  // (a path with a line break: not written)
    } catch (const std::exception&) {
      // the list is a convenience: a full disk must not interrupt the case
    }
    return nullptr;
  });
}

void Session::extract_surface(float iso_hu) {
  auto volume = state_.case_data.volume;
  if (!volume) return;
  start_job("Extracting surface", [this, volume, iso_hu](Progress& progress) {
    extract_on_worker(volume, iso_hu, progress);
  });
}

void Session::apply_volume(std::shared_ptr<const Volume> v) {
  state_.case_data.volume = v;
  renderer_.set_volume(*v);
  ++volume_generation_;
  // Slices through the volume centre, bone window.
  const Eigen::Vector3f c = v->position_mm(0.5 * (v->dims[0] - 1), 0.5 * (v->dims[1] - 1), 0.5 * (v->dims[2] - 1)).cast<float>();
  const WindowLevel wl = kWindowPresets[size_t(state_.view.window_preset)];
  float extent = 0;
  for (int a = 0; a < 3; ++a) extent = std::max(extent, float(v->dims[size_t(a)] * v->spacing_mm[a]));
  for (auto& s : state_.view.slices) {
    s.center_mm = c;
    s.height_mm = extent * 1.02f;
    s.window_hu = wl.window_hu;
    s.level_hu = wl.level_hu;
  }
  state_.view.cursor_mm = c;
}

void Session::apply_bone(std::shared_ptr<const Mesh> m, float iso, SurfaceStats stats) {
  state_.case_data.bone = m;
  state_.case_data.bone_stats = stats;
  state_.ui.iso_field_hu = iso;
  state_.case_data.bone_iso_hu = iso;
  if (bone_gpu_ >= 0) renderer_.release(bone_gpu_);
  if (bone_lod_gpu_ >= 0) renderer_.release(bone_lod_gpu_);
  bone_lod_gpu_ = -1;
  bone_gpu_ = renderer_.upload(*m, stats.watertight);  // watertight: back faces are culled
  if (bone_pick_ >= 0) picker_.update_mesh(bone_pick_, *m);
  else bone_pick_ = picker_.add_mesh(*m);
  if (!state_.view.camera_initialised) init_camera();
  // A case just opened: its panel opens on the step to do next (Landmarks on a new case).
  if (!step_chosen_for_case_) {
    step_chosen_for_case_ = true;
    plan_.state().step = suggested_plan_step(plan_steps_done(plan_.state(), true));
  }
}

void Session::apply_bone_lod(const std::shared_ptr<const Mesh>& full, const std::shared_ptr<const Mesh>& lod) {
  if (state_.case_data.bone != full) return;  // a newer surface replaced it meanwhile
  if (bone_lod_gpu_ >= 0) renderer_.release(bone_lod_gpu_);
  bone_lod_gpu_ = renderer_.upload(*lod, state_.case_data.bone_stats.watertight);  // simplify keeps the topology
}

void Session::init_camera() {
  state_.view.camera = Camera{};
  state_.view.camera.set_view(StandardView::Frontal);
  fit_view();
  state_.view.camera_initialised = true;
}

void Session::fit_view() {
  if (bone_gpu_ < 0) return;
  const float aspect = view3d_.width() > 1 ? float(view3d_.width()) / float(view3d_.height()) : 1.4f;
  state_.view.camera.fit(renderer_.bounds(bone_gpu_), aspect);
}

void Session::focus_selected() { focus_segment(plan_.state().selected_segment); }

void Session::focus_segment(int index) {
  const PlanState& p = plan_.state();
  if (!p.result || index < 0 || size_t(index) >= segment_gpu_.size() || segment_gpu_[size_t(index)] < 0) return;
  const auto& seg = p.result->segments[size_t(index)];
  Box3 b = renderer_.bounds(segment_gpu_[size_t(index)], seg.T_plan_init.matrix().cast<float>());
  // Some room around it: what it meets is in view too.
  const Eigen::Vector3f c = b.center(), h = 0.5f * (b.max_mm - b.min_mm) * 1.15f;
  b.min_mm = c - h;
  b.max_mm = c + h;
  const float aspect = view3d_.width() > 1 ? float(view3d_.width()) / float(view3d_.height()) : 1.4f;
  state_.view.camera.fit(b, aspect);
}

void Session::set_standard_view(StandardView v) {
  state_.view.camera.set_view(v);
  fit_view();
}

void Session::set_cursor(const Eigen::Vector3f& p_mm) {
  state_.view.cursor_mm = p_mm;
  // Each slice plane moves to pass through the cursor; the views do not pan (the crosshair moves).
  for (auto& s : state_.view.slices) {
    const Eigen::Vector3f n = s.normal();
    s.center_mm += n * n.dot(p_mm - s.center_mm);
  }
}

void Session::frame() {
  drain();
  sync_plan_result();
  plan_.update(plan_context());  // once per case: the look for an autosave to offer
  nav_.update();  // Navigate mode: drain the tracker every frame, whatever the mode
  nhp_.update();
  if (demo_) demo_->tick(*this);
  ++state_.frame;
  handle_shortcuts();  // first: a mode key takes effect in this frame's layout and its entry rules
  const ImGuiIO& io = ImGui::GetIO();
  const float W = io.DisplaySize.x, H = io.DisplaySize.y, s = state_.ui.scale;
  const float top_h = 72 * s, status_h = 40 * s, side_w = std::min(380 * s, 0.32f * W);
  // Navigate mode: the guidance numbers take the slices' column (wider), beside the 3D view.
  const bool guidance = state_.mode == Mode::Navigate;
  const float slice_w = guidance ? std::min(400 * s, 0.3f * W) : state_.ui.show_slices ? std::min(320 * s, 0.25f * W) : 0.0f;
  // Entering Navigate mode with the current plan: the view frames the tracked segment (planned
  // and current both near it), once per entry.
  if (guidance && last_mode_ != Mode::Navigate) {
    const nav::GuidanceSession& g = nav_.state().guidance;
    const PlanState& p = plan_.state();
    if (g.plan() && p.result && nav_.state().plan_from == "the current plan")
      for (size_t i = 0; i < p.result->segments.size(); ++i)
        if (p.result->segments[i].name == g.segment()) focus_segment(int(i));
  }
  last_mode_ = state_.mode;
  draw_top_bar(0, 0, W, top_h);
  draw_side_panel(0, top_h, side_w, H - top_h - status_h);
  if (state_.mode == Mode::Nhp && nhp_.state().photo && nhp_.state().view_photo)
    draw_photo_view(side_w, top_h, W - side_w - slice_w, H - top_h - status_h);
  else
    draw_view3d(side_w, top_h, W - side_w - slice_w, H - top_h - status_h);
  if (guidance) draw_guidance_panel(W - slice_w, top_h, slice_w, H - top_h - status_h);
  else if (slice_w > 0) draw_slices(W - slice_w, top_h, slice_w, H - top_h - status_h);
  draw_status_bar(0, H - status_h, W, status_h);
  if (state_.job.running()) draw_job_overlay(side_w, top_h, W - side_w - slice_w, H - top_h - status_h);
  if (state_.ui.show_help) draw_help();
}

}  // namespace og::app
