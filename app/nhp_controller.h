#pragma once
// NHP mode's controller: the photograph, its markers and the CT's, the camera, the solution (all
// og_nhp's), as a plain state struct the panel and the photo view read, the actions they emit, and
// update(). Slow work (reading the photograph, finding the markers, solving) runs as jobs on the
// Session's worker; the calibration file is read through the I/O runner: no draw function reads a
// file. What the mode asks of the rest of the window (a `frame nhp` plan operation, a view frame)
// comes back from apply() as an NhpEffect. No GL context: unit-tested on its own
// (tests/app/test_nhp_controller.cpp).
#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "background.h"
#include "engine/image.h"
#include "engine/volume.h"
#include "nhp/solve.h"
#include "planning/plan_script.h"

namespace og::app {

/// NHP mode's panel steps, in the order of the work (one is open at a time).
enum class NhpStep : int { Photo, Markers, Solve, Apply };
inline constexpr int kNhpStepCount = 4;
/// "Photo", "Markers", "Solve", "Apply".
const char* nhp_step_name(NhpStep step);

/// NHP mode: the photograph, its markers and the CT's, the solution, and the editing fields.
struct NhpState {
  NhpStep step = NhpStep::Photo;                ///< the step open in the panel
  std::string photo_path;                       ///< typed in the panel
  std::shared_ptr<const Image> photo;           ///< the loaded photograph (null until loaded)
  std::string photo_loaded;                     ///< its path
  float focal_mm = 105.0f, sensor_mm = 23.6f;   ///< lens (eq. 11); the thesis's camera by default
  float f_px = 0.0f;                            ///< typed focal length in pixels (0 = from the lens)
  std::string camera_file;                      ///< typed: a calibration (camera.json from `nhp calibrate`)
  std::optional<nhp::CameraModel> calibration;  ///< the calibration read (it overrides the lens fields)
  std::string calibration_from;                 ///< the file it was read from
  /// The camera the solve uses (update(): the calibration, else the lens fields, for the photo);
  /// nullopt with camera_problem saying why (no photo, a calibration for another size, ...).
  std::optional<nhp::CameraModel> camera;
  std::string camera_problem;
  /// The CT markers' diameter when known (one size per box of spheres): the sphere fits use it;
  /// 0 = each fit measures its own.
  float marker_diameter_mm = 0.0f;
  std::vector<nhp::PhotoMarker> photo_markers;  ///< detected, then edited by the user
  std::vector<nhp::CtMarker> ct_markers;        ///< detected in the CT
  std::optional<nhp::NhpSolution> solution;     ///< the last solve
  int selected_marker = -1;                     ///< photo marker selected in the photo view
  std::vector<nhp::MarkerPair> manual_pairs;    ///< the user's pairing (photo marker = CT marker)
  bool use_manual_pairs = false;                ///< solve with manual_pairs instead of the search
  enum class Tool { None, Add, Move } tool = Tool::None;  ///< what the next click on the photo does
  bool view_photo = true;                       ///< the centre shows the photograph (else the skull)
  bool show_after = true;                       ///< skull view: in NHP axes (after) or the CT's (before)
  std::string message;
};

/// What NHP mode's panel and photo view ask for.
namespace nhp_action {
struct SetText {
  enum class Field : std::uint8_t { PhotoPath, CameraFile } field;
  std::string text;
};
/// The lens fields (eq. 11): focal length and sensor width in mm, or f in pixels (0 = from the lens).
struct SetLens {
  float focal_mm = 105.0f, sensor_mm = 23.6f, f_px = 0.0f;
};
/// Reads a photograph: `path`, or the typed one when "" (the panel's button).
struct LoadPhoto {
  std::string path;
};
/// Reads the typed calibration file (an empty field drops the calibration).
struct LoadCalibration {};
struct Detect {};
/// The CT markers' known diameter in mm (0: measured by each fit); the next Detect uses it.
struct SetMarkerDiameter {
  float diameter_mm = 0.0f;
};
/// Switches a photo tool on, or off when it is the active one.
struct ToggleTool {
  NhpState::Tool tool = NhpState::Tool::None;
};
/// A click on the photograph at p_px: the active tool's (add or move a marker), else a selection.
struct ClickPhoto {
  Eigen::Vector2d p_px{0, 0};
};
struct DeleteSelected {};
struct DeleteCtMarker {
  int index = 0;  ///< a CT marker that is not one (a dense speck)
};
struct AddCtMarkerAtCursor {};  ///< one the detection missed, at the slice cursor
/// Manual pairing: the selected photo marker is CT marker ct_index.
struct PairSelected {
  int ct_index = 0;
};
struct UseManualPairs {
  bool use = true;
};
struct ClearPairs {};
struct Solve {};
struct ShowPhoto {};
/// The skull in the centre: before (the CT's axes) or after (the NHP's).
struct ShowSkull {
  bool after = true;
};
struct ApplyToCase {};  ///< a `frame nhp` plan operation
struct SetStep {        ///< opens a step of the panel
  NhpStep step = NhpStep::Photo;
};
}  // namespace nhp_action

using NhpAction =
    std::variant<nhp_action::SetText, nhp_action::SetLens, nhp_action::LoadPhoto, nhp_action::LoadCalibration,
                 nhp_action::Detect, nhp_action::ToggleTool, nhp_action::ClickPhoto, nhp_action::DeleteSelected,
                 nhp_action::DeleteCtMarker, nhp_action::AddCtMarkerAtCursor, nhp_action::PairSelected,
                 nhp_action::UseManualPairs, nhp_action::ClearPairs, nhp_action::Solve, nhp_action::ShowPhoto,
                 nhp_action::ShowSkull, nhp_action::ApplyToCase, nhp_action::SetStep, nhp_action::SetMarkerDiameter>;

/// Which steps are done, from the state alone: Photo (a photograph and a camera for it), Markers (4
/// or more in the photograph and in the CT), Solve (a solution), Apply (`case_in_nhp`: the plan's
/// frame is the NHP's).
std::array<bool, kNhpStepCount> nhp_steps_done(const NhpState& n, bool case_in_nhp);
/// The first step not done (Apply when every one is).
NhpStep suggested_nhp_step(const std::array<bool, kNhpStepCount>& done);

/// What an action needs from the rest of the window.
struct NhpContext {
  std::shared_ptr<const Volume> volume;      ///< the CT (null until loaded)
  std::optional<Eigen::Vector3f> cursor_mm;  ///< the slice cursor, CT frame
};

/// What an action asks of the rest of the window.
struct NhpEffect {
  std::optional<plan::OpFrame> frame_op;  ///< add this `frame nhp` operation to the plan
  /// Show the skull frontally in this view frame (identity: the CT's axes; else the NHP's).
  std::optional<Eigen::Matrix3d> view_frame;
};

/// The camera from NHP mode's fields, the calibration read and the photo's size (throws
/// ArgumentError naming what is missing or wrong). No file is read.
nhp::CameraModel nhp_camera_of(const NhpState& n);

class NhpController {
 public:
  /// `jobs` runs the photograph, detection and solve work (the Session's worker; run_job_inline in
  /// tests), `io` the calibration file's reading (run_inline in tests).
  explicit NhpController(JobRunner jobs = run_job_inline, IoRunner io = run_inline);
  NhpController(const NhpController&) = delete;  // its jobs' results refer to it
  NhpController& operator=(const NhpController&) = delete;

  const NhpState& state() const { return n_; }
  /// For tests and snapshot staging.
  NhpState& state() { return n_; }
  /// Starts afresh (the typed lens and calibration fields stay).
  void reset();

  /// Carries out an action; `busy`: a job is running (the job actions are refused then).
  NhpEffect apply(const NhpAction& action, const NhpContext& context, bool busy = false);
  /// Once a frame: the camera from the fields (cheap, no I/O).
  void update();

 private:
  void load_photo(const std::string& path);
  void load_calibration(const std::string& path);
  void detect(const std::shared_ptr<const Volume>& volume);
  void solve();
  void click_photo(const Eigen::Vector2d& p_px);
  void delete_selected();
  void delete_ct_marker(int index);
  void add_ct_marker(const std::optional<Eigen::Vector3f>& cursor_mm);
  void pair_selected(int ct_index);

  JobRunner jobs_;
  IoRunner io_;
  NhpState n_;
};

}  // namespace og::app
