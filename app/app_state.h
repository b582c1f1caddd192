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
  std::string open_path;        ///< the case path typed in the Case step
  bool show_tool_models = false;  ///< Navigate: the tracked tools drawn at their poses (off: they hide the face)
};

struct AppState {
  Mode mode = Mode::Plan;
  CaseData case_data;
  ViewState view;
  UiSettings ui;
  JobStatus job;
  std::string status_message;
  /// Folder of the plan autosaves ("" = none: tests and snapshots); the window sets default_autosave_dir().
  std::string autosave_dir;
  bool show_identifiers = false;  ///< the UI shows patient name and ID (off by default: screenshots stay anonymous)
  int frame = 0;
  bool quit_requested = false;
};

}  // namespace og::app
