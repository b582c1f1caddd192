#pragma once
// Plan mode's controller: the plan being edited (its operations, how many are applied, the case
// they replay to) and the panel's fields, as a plain state struct the panels and views read, the
// actions they emit, and update(). Every plan rule is og_planning's: an action adds operations to
// the script and the replay (on the Session's worker, as a job) makes the result. File work (load,
// save, import checks, the landmark export, the autosave and the look for one to recover) goes
// through the I/O runner: no draw function touches a file. No GL context: unit-tested on its own
// (tests/app/test_plan_controller.cpp); the Session uploads a new result's surfaces.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "background.h"
#include "engine/volume.h"
#include "planning/plan_replay.h"
#include "planning/plan_script.h"

namespace og::app {

/// The Plan panel's steps, in the order of the work (one is open at a time).
enum class PlanStep : int { Case, Landmarks, Osteotomy, Segments, Moves, Check, Export };
inline constexpr int kPlanStepCount = 7;
/// "Case", "Landmarks", "Osteotomy", "Segments", "Moves", "Check", "Export".
const char* plan_step_name(PlanStep step);

/// The values typed, chosen or ticked in the Plan panel. The panel edits a copy and hands it back
/// as one SetFields action; the actions read them when they run (typed values are what counts; the
/// cursor only fills them in).
struct PlanFields {
  PlanStep step = PlanStep::Case;     ///< the step open in the panel
  int landmark_choice = 0;            ///< index into standard_landmarks()
  std::array<float, 3> typed_landmark_mm{0, 0, 0};  ///< a landmark position typed instead of picked
  float resample_mm = 0.0f;           ///< label grid for cuts: 0 = the CT's, else isotropic (mm)
  float curve_depth_mm = 10.0f;
  float curve_kerf_mm = 1.0f;
  bool curve_closed = false;
  std::string segment_name_field;     ///< typed new name for the selected segment
  std::string join_into_field;        ///< typed name of the segment to join the selected one into
  std::string import_path;            ///< mesh file (STL/PLY/OBJ, CT frame) to import
  std::string import_segment = "imported";
  std::array<float, 3> cut_point_mm{0, 0, 0};
  std::array<float, 3> cut_normal{0, 0, 1};
  float cut_radius_mm = 40.0f;
  float cut_kerf_mm = 1.0f;
  bool preview_cut = false;
  float min_fragment_mm3 = 500.0f;  ///< mm^3 (0.5 cm^3): smaller pieces of bone are no osteotomy segment
  bool merge_fragments = true;
  std::string script_path = "plan.ogplan";
  std::map<std::string, std::string> landmark_rename_fields;  ///< typed new name, per landmark row
  std::string landmarks_path = "landmarks.mrk.json";        ///< landmark file to import or export (.mrk.json or .csv)
  std::array<float, 3> segment_color{1, 1, 1};               ///< the colour picker's value while it is edited
  int segment_color_for = -1;                                ///< the segment that value is for; -1 = follow the case
  // Move panel (the selected segment; amounts in the anatomical frame: x patient left->right,
  // y posterior->anterior, z inferior->superior).
  std::array<float, 3> move_mm{0, 0, 0};   ///< typed translation
  int rotation_kind = 0;                   ///< 0 roll, 1 pitch, 2 yaw
  bool rotate_by_landmarks = true;         ///< centre + target + displacement (eq. 1-5), else an angle
  float rotate_angle_deg = 0;
  std::string rotate_center, rotate_target;  ///< landmark names
  float rotate_displacement_mm = 0;
  int rotate_along = -1;                   ///< displacement axis 0..2; -1 = the rotation's default
  float nudge_step_mm = 1.0f;              ///< the +/- buttons' and Alt+arrow keys' step
  std::string plan_table_path = "plan-table.csv";
  float plan_tolerance_mm = 0.5f;
  bool show_collision_lines = true;
  std::vector<bool> segment_visible;       ///< per result segment
  std::vector<float> segment_opacity;
  // Templates: the one previewed (its cuts drawn, not yet in the plan) and its editable values.
  std::optional<plan::OpTemplate::Kind> template_preview;
  float template_kerf_mm = 1.0f;
  float template_height_mm = 27.0f;        ///< Le Fort I: the horizontal cut above the occlusal plane
  float template_depth_mm = 8.0f;          ///< sagittal splits: the sweep into the bone
  std::string export_dir = "orthoguide-plan";  ///< where Export writes the case (relative: to the working folder)
  bool operator==(const PlanFields&) const = default;
};

/// The plan being edited: an ordered list of operations (the plan script), of which the first
/// `applied` are in effect (the rest can be redone), the case they replay to, the click tools and
/// the autosave.
struct PlanState : PlanFields {
  std::vector<plan::Operation> ops;
  size_t applied = 0;
  std::shared_ptr<const plan::CaseResult> result;  ///< replay of ops[0, applied); null before any
  /// What the next click on the bone (or, for landmarks, on a slice) does.
  enum class Tool { None, PlaceLandmark, MoveLandmark, PlanePoints, Curve } tool = Tool::None;
  std::string moving_landmark;        ///< the landmark the Move tool places
  std::vector<Eigen::Vector3f> plane_points;  ///< clicked so far for the 3-point plane (up to 3)
  std::vector<Eigen::Vector3f> curve_points;  ///< the cutting curve's polyline, in click order
  int selected_segment = -1;          ///< row in result->segments, -1 = none
  std::string base_dir;               ///< the loaded script's folder: its relative paths start there
  size_t nudge_op = size_t(-1);       ///< the translate op the last nudge added (nudges add up into it)
  bool scroll_to_move = false;        ///< scroll the side panel to the Move panel once
  std::string message;                ///< the last plan action's outcome or error
  // Autosave of the history: the whole script after every change.
  std::string autosave_path;          ///< this case's autosave file ("" = autosave off)
  bool autosave_checked = false;      ///< the case was looked at for an autosave to offer
  std::optional<size_t> recover_ops;  ///< set while "Recover unsaved plan" is offered: its operation count
  std::string recover_time;           ///< the offered autosave's time, local "YYYY-MM-DD HH:MM:SS"
  std::string autosave_error;         ///< the last autosave failure ("" = the last one worked)
  /// The previewed template's cuts from the landmarks placed so far, or why there are none.
  std::vector<plan::Op> template_cuts;
  std::string template_problem;
  /// The result last saved as a plan or exported as a case (the Export step is done while it is
  /// the current one).
  std::shared_ptr<const plan::CaseResult> saved_result;
};

/// Which steps the plan has done, from the state alone: Case (a CT and its bone surface), Landmarks
/// (three or more), Osteotomy (a cut in effect), Segments (two or more), Moves (a segment moved),
/// Check (moved, and no segments collide in their planned positions), Export (the current result
/// saved or exported).
std::array<bool, kPlanStepCount> plan_steps_done(const PlanState& p, bool case_open);
/// Whether an applied operation leaves the holder out (`holder remove`, either form).
bool holder_removed(const PlanState& p);
/// The first step not done (Export when every one is).
PlanStep suggested_plan_step(const std::array<bool, kPlanStepCount>& done);
/// The first standard landmark after `from` (wrapping) that `placed` does not hold; `from` when all are.
int next_unplaced_landmark(int from, const plan::LandmarkSet& placed);

/// What the Plan panel, the views and the keys ask for.
namespace plan_action {
struct SetFields {
  PlanFields fields;
};
/// Operations added after the applied ones (the undone ones go), then a replay.
struct AddOps {
  std::vector<plan::Op> ops;
};
/// A click on the bone (on_bone) or a slice at p_mm (CT frame), for the active tool: landmarks
/// are placed or moved from either; plane points and curve points only from the bone.
struct Click {
  Eigen::Vector3f p_mm{0, 0, 0};
  bool on_bone = true;
};
/// Switches a click tool on (or off when it is the active one); starting one clears its points.
struct ToggleTool {
  PlanState::Tool tool = PlanState::Tool::None;
};
struct CancelTool {};
struct PlaceTypedLandmark {};  ///< the chosen landmark at the typed position
struct MoveLandmark {          ///< the next click moves it
  std::string name;
};
struct RenameLandmark {  ///< to its row's typed name
  std::string name;
};
struct RemoveLandmark {
  std::string name;
};
struct ImportLandmarks {};  ///< the landmark file, made absolute (an operation)
struct ExportLandmarks {};  ///< the current landmarks to the landmark file (not an operation)
/// Moves the typed cutting plane by offset_mm along its normal (when `move`), or tilts its normal
/// by tilt_a_deg / tilt_b_deg about its two in-plane axes; turns the preview on.
struct NudgePlane {
  float offset_mm = 0, tilt_a_deg = 0, tilt_b_deg = 0;
  bool move = true;
};
struct TogglePreview {};
struct CutPlane {};
struct ClearCurve {};
/// The curve points cut along `direction` (the view's forward), to the typed depth and kerf.
struct CutCurve {
  Eigen::Vector3f direction{0, 0, 1};
};
/// A template expanded from the current landmarks into its cuts.
/// Shows a template's cuts (with the typed kerf and extent) without adding them; again hides them.
struct PreviewTemplate {
  plan::OpTemplate::Kind kind = plan::OpTemplate::Kind::LeFort1;
};
/// Adds a template's cuts, with the typed kerf and extent, to the plan.
struct ApplyTemplate {
  plan::OpTemplate::Kind kind = plan::OpTemplate::Kind::LeFort1;
};
/// Writes the case (segments as STL, the glTF scene, ITK transforms, landmarks as markups and CSV,
/// the movement table, the navigation plan, the plan script) into export_dir.
struct ExportCase {};
struct Split {};
struct SelectSegment {  ///< a row (-1 = none)
  int index = -1;
};
struct SelectStep {  ///< the next (1) or previous (-1) segment
  int step = 1;
};
struct SetSegmentOpacity {
  int index = 0;
  float opacity = 1.0f;
};
struct ColorSelected {
  Eigen::Vector3f rgb{1, 1, 1};
};
struct NameSelected {};
struct JoinSelected {};
struct ImportSegment {};
struct RemoveHolder {};  ///< `holder remove`: the parts holder.h takes for a head holder leave the bone
/// The selected segment moved by the typed translation (translate) or rotation.
struct MoveSelected {
  bool translate = true;
};
/// The selected segment moved by step_mm along an anatomical axis (0 x, 1 y, 2 z); consecutive
/// nudges of one segment add up into one translate operation (one undo step).
struct Nudge {
  int axis = 0;
  float step_mm = 1.0f;
};
struct LoadTable {};
struct ToggleCollisionLines {};
struct Undo {};
struct Redo {};
struct Save {  ///< the applied operations to `path` ("" = script_path)
  std::string path;
};
struct Load {  ///< the operations of `path` ("" = script_path), replayed
  std::string path;
};
struct Recover {};
struct DiscardAutosave {};
struct Focus {};  ///< the view fitted to the selected segment (an effect)
}  // namespace plan_action

using PlanAction =
    std::variant<plan_action::SetFields, plan_action::AddOps, plan_action::Click, plan_action::ToggleTool,
                 plan_action::CancelTool, plan_action::PlaceTypedLandmark, plan_action::MoveLandmark,
                 plan_action::RenameLandmark, plan_action::RemoveLandmark, plan_action::ImportLandmarks,
                 plan_action::ExportLandmarks, plan_action::NudgePlane, plan_action::TogglePreview,
                 plan_action::CutPlane, plan_action::ClearCurve, plan_action::CutCurve, plan_action::PreviewTemplate,
                 plan_action::ApplyTemplate, plan_action::ExportCase,
                 plan_action::Split, plan_action::SelectSegment, plan_action::SelectStep,
                 plan_action::SetSegmentOpacity, plan_action::ColorSelected, plan_action::NameSelected,
                 plan_action::JoinSelected, plan_action::ImportSegment, plan_action::RemoveHolder, plan_action::MoveSelected, plan_action::Nudge,
                 plan_action::LoadTable, plan_action::ToggleCollisionLines, plan_action::Undo, plan_action::Redo,
                 plan_action::Save, plan_action::Load, plan_action::Recover, plan_action::DiscardAutosave,
                 plan_action::Focus>;

/// The case the plan is for.
struct PlanContext {
  std::shared_ptr<const Volume> volume;  ///< the CT (null until loaded: no operation is added then)
  std::string case_path;                 ///< what was opened (the replay's and the autosave's name)
  float bone_iso_hu = 226.0f;            ///< the bone surface's threshold: the first cut's label threshold
  std::string autosave_dir;              ///< where autosaves go ("" = none)
};

/// What an action asks of the rest of the window.
struct PlanEffect {
  bool took_click = false;      ///< a Click went to a tool
  bool focus_selected = false;  ///< fit the view to the selected segment
};

/// Fills p's cutting plane from p.plane_points (three): the point is their centroid, the normal
/// their plane's (pointing superior, +z; for a vertical plane posterior, then left), the radius 1.5
/// times the largest distance from the centroid; turns the preview on. False (with p.message) when
/// the points are fewer than three or (nearly) on one line.
bool plane_from_points(PlanState& p);
/// A point on segment i of r that `name ... at` / `join ... at` find it by: its centroid when
/// label_at finds the segment there, else a vertex of its surface. nullopt for imported segments.
std::optional<Eigen::Vector3d> point_on_segment(const plan::CaseResult& r, size_t i);

class PlanController {
 public:
  /// `jobs` runs the replay (the Session's worker; run_job_inline in tests), `io` the file work
  /// (the window's background I/O thread; run_inline in tests).
  explicit PlanController(JobRunner jobs = run_job_inline, IoRunner io = run_inline);
  PlanController(const PlanController&) = delete;  // its jobs' results refer to it
  PlanController& operator=(const PlanController&) = delete;

  const PlanState& state() const { return p_; }
  /// For tests and snapshot staging.
  PlanState& state() { return p_; }
  /// A new case: no plan, nothing checked for an autosave yet (keeps the typed file names).
  void reset();

  PlanEffect apply(const PlanAction& action, const PlanContext& context);
  /// Once a frame: once per case, when it has loaded, looks for an autosave newer than the saved
  /// plan (script_path) to offer.
  void update(const PlanContext& context);

 private:
  /// Whether `name` can name a segment; otherwise says why in the message.
  bool segment_name_ok(const std::string& name);
  void push(std::vector<plan::Op> ops, const PlanContext& c);
  void replay(const PlanContext& c);
  void take_result(std::shared_ptr<const plan::CaseResult> r, size_t applied);
  bool click(const Eigen::Vector3f& p_mm, bool on_bone, const PlanContext& c);
  void toggle_tool(PlanState::Tool tool);
  void move_landmark(const std::string& name);
  void rename_landmark(const std::string& name, const PlanContext& c);
  void remove_landmark(const std::string& name, const PlanContext& c);
  void import_landmarks(const PlanContext& c);
  void export_landmarks();
  void nudge_plane(float offset_mm, float tilt_a_deg, float tilt_b_deg, bool move);
  void cut_plane(const PlanContext& c);
  void cut_curve(const Eigen::Vector3f& direction, const PlanContext& c);
  void apply_template(plan::OpTemplate::Kind kind, const PlanContext& c);
  plan::OpTemplate typed_template(plan::OpTemplate::Kind kind) const;
  void refresh_template_preview();
  void export_case(const PlanContext& c);
  void place_landmark(plan::OpLandmark l, const PlanContext& c);
  void select_step(int step);
  void color_selected(const Eigen::Vector3f& rgb, const PlanContext& c);
  void name_selected(const PlanContext& c);
  void join_selected(const PlanContext& c);
  void import_segment(const PlanContext& c);
  void move_selected(bool translate, const PlanContext& c);
  void nudge(int axis, float step_mm, const PlanContext& c);
  void load_table(const PlanContext& c);
  void save(const std::string& path, const PlanContext& c);
  void load(const std::string& path, const PlanContext& c);
  void check_autosave(const PlanContext& c);
  void autosave();
  void recover(const PlanContext& c);
  void discard_autosave();

  JobRunner jobs_;
  IoRunner io_;
  PlanState p_;
  bool autosave_check_pending_ = false;  // the look for an autosave is on the I/O thread
  bool autosave_dirty_ = false;          // a change waits for that look before it is written
  std::string replay_note_;  // said before the next replay's own line (a loaded plan's warnings)
  size_t name_after_split_ = size_t(-1);  // the op count whose result is a fresh split to name
  void name_segments(const PlanContext& c);
  std::uint64_t case_generation_ = 0;    // bumped by reset(): a late result of the last case is dropped
};

}  // namespace og::app
