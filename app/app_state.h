#pragma once
// Everything the window shows, as plain data. Modes and panels draw themselves from it each frame
// (immediate mode); background jobs reach it only through the run queue in Session.
#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "engine/camera.h"
#include "engine/mesh.h"
#include "engine/picking.h"
#include "engine/progress.h"
#include "engine/renderer.h"
#include "engine/slice_view.h"
#include "engine/volume.h"
#include "planning/plan_replay.h"
#include "planning/plan_script.h"
#include "planning/plan_export.h"

namespace og::app {

enum class Mode { Plan, Nhp, Navigate };
const char* mode_name(Mode m);
bool parse_mode(const std::string& s, Mode& out);

/// A long job shown as a progress bar (loading, surface extraction).
struct JobStatus {
  std::string label;            ///< "" when no job runs
  std::shared_ptr<Progress> progress;
  bool running() const { return !label.empty(); }
};

/// Measurements of the bone surface, made on the worker when it is extracted.
struct SurfaceStats {
  size_t triangles = 0, vertices = 0, components = 0;
  double area_mm2 = 0, volume_mm3 = 0;
  bool watertight = false;
};

struct CaseData {
  std::string path;                         ///< what was opened
  std::shared_ptr<const Volume> volume;     ///< null until loaded
  std::shared_ptr<const Mesh> bone;         ///< the bone surface (CT frame), null until extracted
  SurfaceStats bone_stats;
  float bone_iso_hu = 226.0f;
  std::string error;                        ///< last load/extract error, shown in the status bar
};

struct ViewState {
  Camera camera;
  bool camera_initialised = false;
  float bone_opacity = 1.0f;
  std::optional<Eigen::Vector3f> cursor_mm;  ///< picked / clicked point, linked between views
  std::optional<PickHit> last_pick;
  int window_preset = 0;                     ///< index into kWindowPresets
  std::array<SliceView, 3> slices;           ///< axial, coronal, sagittal
};

struct UiSettings {
  float scale = 1.0f;       ///< UI scale (touch targets grow with it)
  bool show_help = false;
  bool show_slices = true;
  float iso_field_hu = 226.0f;  ///< the threshold typed in the Plan panel
};

/// The plan being edited: an ordered list of operations (the plan script), of which the first
/// `applied` are in effect (the rest can be redone), the case they replay to, and the Plan panel's
/// editing fields.
struct PlanState {
  std::vector<plan::Operation> ops;
  size_t applied = 0;
  std::shared_ptr<const plan::CaseResult> result;  ///< replay of ops[0, applied); null before any
  std::vector<bool> segment_visible;               ///< per result segment
  std::vector<float> segment_opacity;
  // Editing fields (typed values are what counts; the cursor only fills them in).
  int landmark_choice = 0;            ///< index into standard_landmarks()
  std::array<float, 3> typed_landmark_mm{0, 0, 0};  ///< a landmark position typed instead of picked
  float resample_mm = 0.0f;           ///< label grid for cuts: 0 = the CT's, else isotropic (mm)
  /// What the next click on the bone (or, for landmarks, on a slice) does.
  enum class Tool { None, PlaceLandmark, MoveLandmark, PlanePoints, Curve } tool = Tool::None;
  std::string moving_landmark;        ///< the landmark the Move tool places
  std::vector<Eigen::Vector3f> plane_points;  ///< clicked so far for the 3-point plane (up to 3)
  std::vector<Eigen::Vector3f> curve_points;  ///< the cutting curve's polyline, in click order
  float curve_depth_mm = 10.0f;
  float curve_kerf_mm = 1.0f;
  bool curve_closed = false;
  int selected_segment = -1;          ///< row in result->segments, -1 = none
  std::string segment_name_field;     ///< typed new name for the selected segment
  std::string join_into_field;        ///< typed name of the segment to join the selected one into
  std::string import_path;            ///< mesh file (STL/PLY/OBJ, CT frame) to import
  std::string import_segment = "imported";
  std::array<float, 3> cut_point_mm{0, 0, 0};
  std::array<float, 3> cut_normal{0, 0, 1};
  float cut_radius_mm = 40.0f;
  float cut_kerf_mm = 1.0f;
  bool preview_cut = false;
  float min_fragment_mm3 = 50.0f;
  bool merge_fragments = true;
  std::string script_path = "plan.ogplan";
  std::string base_dir;               ///< the loaded script's folder: its relative paths start there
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
  size_t nudge_op = size_t(-1);            ///< the translate op the last nudge added (nudges add up into it)
  std::string plan_table_path = "plan-table.csv";
  float plan_tolerance_mm = 0.5f;
  bool show_collision_lines = true;
  bool scroll_to_move = false;             ///< scroll the side panel to the Move panel once
  std::string message;                ///< the last plan action's outcome or error
  // Autosave of the history (session_plan.cpp): the whole script after every change.
  std::string autosave_path;          ///< this case's autosave file ("" = autosave off)
  bool autosave_checked = false;      ///< the case was looked at for an autosave to offer
  std::optional<size_t> recover_ops;  ///< set while "Recover unsaved plan" is offered: its operation count
  std::string recover_time;           ///< the offered autosave's time, local "YYYY-MM-DD HH:MM:SS"
  std::string autosave_error;         ///< the last autosave failure ("" = the last one worked)
};

struct AppState {
  Mode mode = Mode::Plan;
  CaseData case_data;
  ViewState view;
  UiSettings ui;
  JobStatus job;
  PlanState plan;
  std::string status_message;
  /// Folder of the plan autosaves ("" = none: tests and snapshots); the window sets default_autosave_dir().
  std::string autosave_dir;
  bool show_identifiers = false;  ///< the UI shows patient name and ID (off by default: screenshots stay anonymous)
  int frame = 0;
  bool quit_requested = false;
};

}  // namespace og::app
