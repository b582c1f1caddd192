#pragma once
// One open case in the window: state, GPU resources, the picker and background jobs. Lives on the
// UI thread; jobs run on a worker and hand their results back through a run queue that the UI
// thread drains at the start of each frame (no UI state is touched from another thread).
#include <functional>
#include <nlohmann/json_fwd.hpp>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "app_state.h"
#include "background.h"
#include "demo.h"
#include "nav_controller.h"
#include "nhp_controller.h"
#include "plan_controller.h"
#include "engine/renderer.h"

namespace og::app {

/// The case line of the Plan panel and status bar: the case's file name, modality and, only when
/// `show_identifiers`, the patient name and ID.
std::string case_summary_text(const CaseData& c, bool show_identifiers);


class Session {
 public:
  Session();  ///< needs a current OpenGL context
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  /// Starts loading `path` and extracting its bone surface on the worker thread. The open case
  /// stays until the new one is read (an error leaves it as it was).
  void open_case(const std::string& path);
  /// Opens the sample as the demo (demo.h): its stages run from frame(). Opening another case ends
  /// it, stops its simulated tracker and leaves Navigate mode as it was before the demo.
  void open_demo(DemoOptions options);
  /// The demo while it runs (null otherwise: a real case).
  const Demo* demo() const { return demo_.get(); }
  /// The file of recent cases (engine/recent_files.h; "" = none): read now through the I/O thread,
  /// written after each case opened.
  void use_recent_cases(const std::string& file);
  const std::vector<std::string>& recent_cases() const { return recent_cases_; }
  /// Re-extracts the bone surface at a new threshold (worker thread).
  void extract_surface(float iso_hu);
  /// Whether a background job is still running or has results not yet applied.
  bool busy() const;

  /// Builds one frame of UI (between ImGui::NewFrame and ImGui::Render); renders the 3D and slice
  /// views into their targets along the way.
  void frame();

  AppState& state() { return state_; }
  gfx::Renderer& renderer() { return renderer_; }
  /// Plan mode's controller (plan_controller.h): its state is what the Plan panel and the views draw.
  PlanController& plan() { return plan_; }
  const PlanController& plan() const { return plan_; }
  /// Hands a plan action to the controller with this window's case, and carries out its effect
  /// (the view fitted to the selected segment).
  PlanEffect plan_apply(const PlanAction& action);
  /// Adds operations to the plan (a convenience for plan_apply(AddOps)).
  void plan_push(plan::Op op);
  /// The case the plan is for: the CT, its path, the surface threshold, the autosave folder.
  PlanContext plan_context() const;

  /// NHP mode's controller (nhp_controller.h): its state is what the NHP panel and photo view draw.
  NhpController& nhp() { return nhp_; }
  const NhpController& nhp() const { return nhp_; }
  /// Hands an NHP action to the controller with this window's CT and cursor, and carries out its
  /// effect: the `frame nhp` operation into the plan, the skull's view frame.
  NhpEffect nhp_apply(const NhpAction& action);

  /// Navigate mode's controller (nav_controller.h): its state is what the Navigate panel draws.
  NavController& nav() { return nav_; }
  const NavController& nav() const { return nav_; }

  /// Camera: a standard view fitted to the bone, or a fit keeping the direction.
  void set_standard_view(StandardView v);
  void fit_view();
  /// Fits the view to the selected plan segment (in its planned position) and its surroundings.
  void focus_selected();
  /// Fits the view to plan segment `index` (in its planned position) and its surroundings.
  void focus_segment(int index);
  /// Frames built so far (the UI-responsiveness test counts them while a job runs).
  int frames() const { return state_.frame; }
  /// How often the 3D view and the slices were rendered (not shown again): the render-cache test.
  struct RenderCounts {
    int view3d = 0, slices = 0;
  };
  RenderCounts render_counts() const { return render_counts_; }

 private:
  void post(std::function<void()> fn);   // from the worker: run on the UI thread
  void drain();
  void start_job(const std::string& label, std::function<void(Progress&)> work);
  void run_job(const std::string& label, Job job);  // a controller's job: its result through the run queue
  void extract_on_worker(const std::shared_ptr<const Volume>& volume, float iso, Progress& progress);
  void apply_volume(std::shared_ptr<const Volume> v);
  void remember_case(const std::string& path);
  void draw_plan_step_bar(const std::array<bool, kPlanStepCount>& done);  // ui_panels.cpp
  void draw_case_step();                                                  // ui_panels.cpp
  void apply_bone(std::shared_ptr<const Mesh> m, float iso, SurfaceStats stats);
  /// A new plan result (or none): its surfaces uploaded and made pickable (kept while they stay the
  /// same), the views in its anatomical axes. Once a frame, after the run queue.
  void sync_plan_result();
  void apply_bone_lod(const std::shared_ptr<const Mesh>& full, const std::shared_ptr<const Mesh>& lod);
  void init_camera();

  AppState state_;
  gfx::Renderer renderer_;
  Picker picker_;
  gfx::MeshId bone_gpu_ = -1;
  gfx::MeshId bone_lod_gpu_ = -1;  // the surface simplified to ~20 %, drawn while the camera moves
  int bone_pick_ = -1;
  std::vector<gfx::MeshId> segment_gpu_;  // per plan result segment
  std::vector<int> segment_pick_;          // picker object per plan result segment (-1: none)
  // Uploads kept while the plan's segment surfaces stay the same (moves only change transforms).
  std::map<const Mesh*, gfx::MeshId> segment_gpu_cache_;
  std::map<const Mesh*, int> segment_pick_cache_;
  gfx::RenderTarget view3d_;
  std::array<gfx::RenderTarget, 3> slice_targets_;
  // What each target last showed, as values: it is redrawn only when the scene, the camera or the
  // size differ (an idle cart should not spend its CPU redrawing the same pictures).
  struct View3dDrawn {
    gfx::Scene3D scene;
    Camera camera;
    int width_px = 0, height_px = 0;
    bool operator==(const View3dDrawn&) const = default;
  };
  std::optional<View3dDrawn> view3d_drawn_;
  std::vector<gfx::ProjectedLabel> view3d_labels_;
  struct SliceDrawn {
    SliceView view;
    int width_px = 0, height_px = 0, volume_generation = 0;
    bool operator==(const SliceDrawn&) const = default;
  };
  std::array<std::optional<SliceDrawn>, 3> slices_drawn_;
  RenderCounts render_counts_;
  int volume_generation_ = 0;  // bumped when a new volume is uploaded

  mutable std::mutex queue_mutex_;
  std::vector<std::function<void()>> queue_;
  std::thread worker_;
  bool worker_running_ = false;
  BackgroundIo io_{[this](std::function<void()> fn) { post(std::move(fn)); }};  // small I/O off the UI thread
  NavController nav_{io_.runner()};
  NhpController nhp_{[this](const std::string& label, Job job) { run_job(label, std::move(job)); }, io_.runner()};
  PlanController plan_{[this](const std::string& label, Job job) { run_job(label, std::move(job)); }, io_.runner()};
  std::shared_ptr<const plan::CaseResult> synced_result_;  // the result whose surfaces are uploaded
  std::vector<std::string> recent_cases_;  // newest first
  bool step_chosen_for_case_ = false;
  Mode last_mode_ = Mode::Plan;            // the mode of the last frame (Navigate frames its segment on entry)      // the Plan step was set to the suggested one once the case loaded
  std::string recent_file_;
  // The demo (null for a real case), and what it set aside to put back when it ends.
  std::unique_ptr<Demo> demo_;
  std::string demo_saved_autosave_dir_, demo_saved_nav_settings_, demo_saved_record_root_;
  void end_demo();

  // One file each (ui_*.cpp): the parts of the frame.
  void draw_top_bar(float x, float y, float w, float h);
  void draw_side_panel(float x, float y, float w, float h);
  void draw_plan_panel();
  void draw_photo_view(float x, float y, float w, float h);  // ui_nhp.cpp
  gfx::Texture2D photo_texture_;
  const Image* photo_uploaded_ = nullptr;
  /// ui_nav_overlay.cpp: the state banner across the 3D view (returns its bottom, y when none) and
  /// the guidance panel in the right-hand column.
  float draw_nav_banner(float x, float y, float w);
  void draw_guidance_panel(float x, float y, float w, float h);
  void add_nav_scene(gfx::Scene3D& scene) const;  // ui_nav_overlay.cpp: segments, points, tools in the CT frame
  /// Reads the tool models (once, on the background I/O thread), then uploads them: roles' order,
  /// from $OG_TOOL_MODELS_DIR or assets/tools.
  void nav_load_tool_models();
  std::array<gfx::MeshId, 4> nav_tool_gpu_{-1, -1, -1, -1};
  void draw_view3d(float x, float y, float w, float h);
  void draw_slices(float x, float y, float w, float h);
  void draw_status_bar(float x, float y, float w, float h);
  void draw_job_overlay(float x, float y, float w, float h);
  void draw_help();
  void handle_shortcuts();
  void plan_shortcuts(bool shift);
  void set_cursor(const Eigen::Vector3f& p_mm);
};

}  // namespace og::app
