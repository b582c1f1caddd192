#pragma once
// The two ways the UI runs: in a window (GLFW), or headless (EGL) rendering frames to PNG.
#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "app_state.h"
#include "demo.h"
#include "nhp_controller.h"
#include "plan_controller.h"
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

/// Opens the window on `case_path`, or on the demo (demo.h) when `demo` is given, and runs until
/// closed. Returns the exit code.
int run_window(const std::string& case_path, const DemoOptions* demo = nullptr);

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
  std::optional<NhpStep> nhp_step;  ///< with nhp_photo: the NHP step open (none: Solve, Apply with nhp_after)
  /// Stages the session after the plan and NHP options, before the frames (the tests' Navigate
  /// scenes: tests/app/nav_scenes.h).
  std::function<void(Session&)> stage;
  std::string frame_segment;        ///< frames this plan segment in the 3D view ("" = the standard view)
  /// The Plan step open in the panel (none: as the window opens it; Moves with select_segment).
  std::optional<PlanStep> plan_step;
  std::string out;                  ///< PNG path
};

/// Renders the full UI (ImGui included) headless through EGL, deterministically: the case is
/// loaded and its surface extracted before the frame is captured. Throws on failure.
void snapshot(const SnapshotOptions& options);
/// The same for several snapshots of one case (loaded once).
void snapshots(const std::vector<SnapshotOptions>& list);

/// The demo (demo.h) run headless until it is ready, then each mode rendered to its PNG (width x
/// height at `scale`), as the window shows it. Throws std::runtime_error with the demo's message
/// when it fails or takes longer than 10 minutes.
struct DemoShot {
  Mode mode = Mode::Plan;
  std::string out;  ///< PNG path
};
void demo_snapshots(const DemoOptions& demo, const std::vector<DemoShot>& shots, int width = 1600, int height = 1000,
                    float scale = 1.0f);

}  // namespace og::app
