#pragma once
// The two ways the UI runs: in a window (GLFW), or headless (EGL) rendering frames to PNG.
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "app_state.h"
#include "engine/image.h"

namespace og::app {

class Session;

/// The UI without a display: an EGL context and Dear ImGui, driven one frame at a time with a
/// fixed time step. Create it before any Session (the session needs its OpenGL context).
class HeadlessUi {
 public:
  explicit HeadlessUi(float scale = 1.0f);
  ~HeadlessUi();
  HeadlessUi(const HeadlessUi&) = delete;
  HeadlessUi& operator=(const HeadlessUi&) = delete;
  /// Builds one frame of `session` at width x height.
  void frame(Session& session, int width, int height);
  /// Renders the last frame (ImGui included) offscreen and reads it back.
  Image capture();
  /// Rebuilds fonts for a new UI scale (between frames).
  void rescale(float scale);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Opens the window on `case_path` and runs until closed. Returns the exit code.
int run_window(const std::string& case_path);

/// Navigate-mode states a snapshot can stage with injected samples and a fixed clock (gui.cpp):
/// no tracker; the registration loaded (its residuals shown); tracking with the maxilla at its plan;
/// tracking 2.5 mm off (CT +x: beyond the default 2 mm red line, not on it); the maxilla marker
/// missing; the samples 250 ms old.
enum class NavScene { None, Disconnected, Registration, Capturing, WithinTolerance, OutOfTolerance, ToolMissing, Stale, Collecting };

struct SnapshotOptions {
  std::string volume;               ///< case to open
  Mode mode = Mode::Plan;
  StandardView view = StandardView::Frontal;
  int width = 1600, height = 1000;
  float scale = 1.0f;
  bool show_help = false;
  std::string plan;                 ///< plan script replayed before the capture ("" = none)
  bool preview_cut = false;         ///< show the cutting plane typed in the Plan panel
  std::array<float, 7> cut{0, 0, 0, 0, 0, 1, 40};  ///< that plane: point xyz (mm), normal xyz, radius (mm)
  std::string select_segment;       ///< plan segment selected in the Plan panel ("" = none)
  float selected_opacity = 1.0f;    ///< that segment's opacity (to look into an interference)
  std::string nhp_photo;            ///< NHP mode: a photograph loaded, its markers detected and solved ("" = none)
  bool nhp_after = false;           ///< with nhp_photo: show the skull in NHP axes instead of the photo
  NavScene nav = NavScene::None;    ///< Navigate mode staged in this state (needs `plan` with a maxilla)
  std::string out;                  ///< PNG path
};

/// Stages Navigate mode in `scene` on the session's current plan (a segment "maxilla"): fixed
/// tracker poses (tools "head", "maxilla", "probe" at 60 Hz), a registration T_ct_tracker, the
/// two captures, then the live samples; the clock is fixed. Throws when the plan has no maxilla.
void stage_nav_scene(Session& session, NavScene scene);

/// Renders the full UI (ImGui included) headless through EGL, deterministically: the case is
/// loaded and its surface extracted before the frame is captured. Throws on failure.
void snapshot(const SnapshotOptions& options);
/// The same for several snapshots of one case (loaded once).
void snapshots(const std::vector<SnapshotOptions>& list);

}  // namespace og::app
