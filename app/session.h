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
#include "nav_controller.h"
#include "nhp_controller.h"
#include "engine/renderer.h"

namespace og::app {

/// Fills p's cutting plane from p.plane_points (three): the point is their centroid, the normal
/// their plane's (pointing superior, +z; for a vertical plane posterior, then left), the radius 1.5
/// times the largest distance from the centroid; turns the preview on. False (with p.message) when
/// the points are fewer than three or (nearly) on one line.
bool plane_from_points(PlanState& p);
/// A point on segment i of r that `name ... at` / `join ... at` find it by: its centroid when
/// label_at finds the segment there, else a vertex of its surface. nullopt for imported segments.
std::optional<Eigen::Vector3d> point_on_segment(const plan::CaseResult& r, size_t i);

/// The case line of the Plan panel and status bar: the case's file name, modality and, only when
/// `show_identifiers`, the patient name and ID.
std::string case_summary_text(const CaseData& c, bool show_identifiers);


class Session {
 public:
  Session();  ///< needs a current OpenGL context
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  /// Starts loading `path` and extracting its bone surface on the worker thread.
  void open_case(const std::string& path);
  /// Re-extracts the bone surface at a new threshold (worker thread).
  void extract_surface(float iso_hu);
  /// Whether a background job is still running or has results not yet applied.
  bool busy() const;

  /// Builds one frame of UI (between ImGui::NewFrame and ImGui::Render); renders the 3D and slice
  /// views into their targets along the way.
  void frame();

  AppState& state() { return state_; }
  gfx::Renderer& renderer() { return renderer_; }
  /// Plan editing: adds an operation after the applied ones (dropping undone ones) and replays;
  /// undo/redo move the applied count and replay; load/save read and write the plan script.
  void plan_push(plan::Op op);
  void plan_push_all(std::vector<plan::Op> ops);
  /// Expands a template from the current landmarks into its cuts and adds them (message on failure).
  void plan_apply_template(const plan::OpTemplate& t);
  void plan_undo();
  /// Moves the typed cutting plane by offset_mm along its normal (when `move`), or tilts its
  /// normal by tilt_a_deg / tilt_b_deg about its two in-plane axes; turns the preview on.
  void nudge_plane(float offset_mm, float tilt_a_deg, float tilt_b_deg, bool move);

  void plan_redo();
  void plan_load(const std::string& path);
  void plan_save(const std::string& path);
  /// The Plan panel's tools. A click on the bone (on_bone) or on a slice goes to the active tool:
  /// landmarks are placed or moved from either; plane points and curve points only from the bone.
  /// Returns whether the tool took the click.
  bool plan_click(const Eigen::Vector3f& p_mm, bool on_bone);
  /// Switches a click tool on (or off when it is the active one); starting one clears its points.
  void plan_toggle_tool(PlanState::Tool tool);
  void plan_move_landmark(const std::string& name);  ///< the next click moves landmark `name`
  void plan_cut_curve();       ///< OpCutCurve from the curve points, depth, kerf, along the camera's forward
  void plan_name_selected();   ///< OpName for the selected segment, at a point on it
  void plan_join_selected();   ///< OpJoin of the selected segment into the one typed in join_into_field
  void plan_import();          ///< OpImport of import_path as import_segment
  void plan_cut_plane();       ///< OpCutPlane from the typed cutting plane (the Cut button, Enter in its fields)
  void plan_rename_landmark(const std::string& name);  ///< OpLandmarkRename to landmark_rename_fields[name]
  void plan_remove_landmark(const std::string& name);  ///< OpLandmarkRemove
  void plan_import_landmarks();  ///< OpLandmarksImport of landmarks_path (made absolute)
  void plan_export_landmarks();  ///< writes the current result's landmarks to landmarks_path (not an operation)
  void plan_color_selected(const Eigen::Vector3f& rgb);  ///< OpColor for the selected segment
  void plan_select_segment(int step);  ///< selects the next (step 1) or previous (-1) segment
  /// Moves the selected segment: `translate` from move_mm, or the rotation typed in the Move panel.
  void plan_move_selected(bool translate);
  /// Moves the selected segment by step along an anatomical axis (0 x, 1 y, 2 z); consecutive nudges
  /// of one segment add up into one translate operation (one undo step).
  void plan_nudge(int axis, float step_mm);
  void plan_load_table();      ///< OpPlanTable of plan_table_path (made absolute) with plan_tolerance_mm
  /// Autosave: writes the whole history (undone tail and applied count included) to the case's
  /// autosave file; runs after every plan change. Failures go to PlanState::autosave_error.
  void plan_autosave();
  /// Once per opened case (after it loads): offers an autosave newer than the saved plan (script_path).
  void plan_check_autosave();
  void plan_recover();           ///< takes the offered autosave's history and replays it
  void plan_discard_autosave();  ///< removes the offered autosave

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
  /// Frames built so far (the UI-responsiveness test counts them while a job runs).
  int frames() const { return state_.frame; }

 private:
  void post(std::function<void()> fn);   // from the worker: run on the UI thread
  void drain();
  void start_job(const std::string& label, std::function<void(Progress&)> work);
  void run_job(const std::string& label, Job job);  // a controller's job: its result through the run queue
  void extract_on_worker(const std::shared_ptr<const Volume>& volume, float iso, Progress& progress);
  void apply_volume(std::shared_ptr<const Volume> v);
  void apply_bone(std::shared_ptr<const Mesh> m, float iso, SurfaceStats stats);
  void replay_plan();
  void apply_plan_result(std::shared_ptr<const plan::CaseResult> r, size_t applied);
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
  // What each target last showed: it is redrawn only when this changes (an idle cart should not
  // spend its CPU redrawing the same pictures).
  std::string view3d_key_;
  std::vector<gfx::ProjectedLabel> view3d_labels_;
  std::array<std::string, 3> slice_keys_;
  int volume_generation_ = 0;  // bumped when a new volume is uploaded

  mutable std::mutex queue_mutex_;
  std::vector<std::function<void()>> queue_;
  std::thread worker_;
  bool worker_running_ = false;
  BackgroundIo io_{[this](std::function<void()> fn) { post(std::move(fn)); }};  // small I/O off the UI thread
  NavController nav_{io_.runner()};
  NhpController nhp_{[this](const std::string& label, Job job) { run_job(label, std::move(job)); }, io_.runner()};

  // One file each (ui_*.cpp): the parts of the frame.
  void draw_top_bar(float x, float y, float w, float h);
  void draw_side_panel(float x, float y, float w, float h);
  void draw_plan_panel();
  void draw_plan_editing();
  void draw_landmark_section(bool can_edit);
  void draw_plane_section(bool can_edit);
  void draw_curve_section(bool can_edit);
  void draw_template_section(bool can_edit);
  void draw_segment_section(bool can_edit);
  void draw_selected_segment(bool can_edit);
  void draw_import_section(bool can_edit);
  void draw_history_section(bool can_edit);
  void draw_move_section(bool can_edit);       // ui_move.cpp
  void draw_movement_table();                  // ui_move.cpp
  void draw_collision_section();               // ui_move.cpp
  void draw_photo_view(float x, float y, float w, float h);  // ui_nhp.cpp
  gfx::Texture2D photo_texture_;
  const Image* photo_uploaded_ = nullptr;
  /// ui_nav.cpp: the banner and the guidance table over the 3D view; returns the banner's bottom (y when
  /// none) and sets table_h to the table's height (0 when none).
  float draw_nav_overlay(float x, float y, float w, float h, float& table_h);
  void add_nav_scene(gfx::Scene3D& scene, std::string& key) const;  // ui_nav.cpp: segments, points, tools in the CT frame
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
  float* selected_opacity();  ///< the selected segment's opacity, null when none is selected
  void set_cursor(const Eigen::Vector3f& p_mm);
};

}  // namespace og::app
