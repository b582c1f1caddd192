#pragma once
// The thesis's accuracy experiments (§3.9-3.10, Tables 3-5) in simulation, every noise stated.
//
// Geometry (CT frame, mm): a maxilla cast with its evaluation fiducials (simple condition) or
// landmarks (clinical) on the dental arch, a 4-marker maxilla array on the splint in front of the
// arch, a 4-marker head array on the articulator's upper member, a registration body with 6
// fiducials around the arch, a probe (4 markers, tip 150 mm from the array), the camera 1.2 m away.
//
// Noise models (NoiseModel; docs/navigation.md cites each number):
//   tracker   `realistic` (default): every marker centre the camera reports is off by
//             (a) jitter, isotropic Gaussian of 3D RMS jitter_rms_mm (0.09 mm), independent per
//             frame, and (b) a systematic distortion, a field smooth in space: a sum of four Gaussian
//             bumps (sigma 150 mm, centres and vector amplitudes drawn at random within a 500 mm
//             cube about the scene), scaled to systematic_rms_mm (0.25 mm, NDI's Polaris volumetric
//             accuracy) RMS over that cube; drawn once per surgery (per case, clinical) and constant
//             during it. `worst-case` (the earlier model): tracker_marker_rms_mm (0.25 mm) as
//             independent noise on every frame, single-frame readings. Each tool pose is the rigid
//             fit of its noisy markers (4-marker arrays, 88 mm span, like NDI's passive tools).
//   readings  captures, probe points and final measurements average hold_window_s (0.5 s, the
//             guidance session's default hold-still window) of frames at frame_rate_hz (60 Hz), as
//             the guidance session does; the surgeon's placements are judged on live single frames.
//   probe     a probed point = the tip of the tracked probe (lever arm 150 mm) averaged over the
//             hold, plus a pointing error of 3D RMS registration_fle_mm on the registration body's
//             fiducials and probe_pointing_rms_mm on the evaluation fiducials (0.5 mm each: seating a
//             rounded tip on a 1 mm steel sphere by hand; half the sphere's diameter).
//   CT        a fiducial's CT centroid is off by a uniform error within one voxel per axis
//             (SD = ct_voxel_mm / sqrt(12), default voxel 0.5 mm).
//   surgeon   each placement of the segment is off the plan by a random rigid move (Gaussian,
//             hand_translation_sd_mm per axis, hand_rotation_sd_deg per axis about the arch centre);
//             the surgeon re-places until the guide shows every point within guide_threshold_mm
//             (one live reading per attempt), at most max_attempts (then the best one shown).
//
// Simple condition (per surgery): registration (CT fiducials with CT noise, tracker fiducials
// probed), the chain's calibration (calibrate_chain, eq. 12-14: registration-marker, head and
// maxilla-marker samples), the surgeon's relocation, then `measurements` readings. The system error
// of a fiducial = its position shown by the chain (eq. 15, segment_move_now) - its planned position;
// the conventional error = (probed final - probed initial position, rotated into the CT frame by the
// registration) - the planned displacement (thesis §9); the true error, which only a simulation
// knows, = the fiducial's true final position - its planned position. Clinical condition: the plan is transferred through a
// CT-to-articulator paired-point registration (probed, FLE as above); the cast is then mounted in
// its model-surgery position (= the transferred plan) and the system error is read at 8 landmarks.
// Errors are given per axis in the CT frame, which the experiment takes as the anatomical frame.
#include "engine/plot_canvas.h"
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/stats.h"

namespace og::nav {

/// How the simulated camera errs (header comment).
enum class TrackerModel : std::uint8_t {
  Realistic,  ///< per-frame jitter + a systematic field constant during a surgery, averaged readings
  WorstCase,  ///< the volumetric accuracy as independent noise on every frame, single-frame readings
};
/// "realistic", "worst-case".
const char* tracker_model_name(TrackerModel m) noexcept;

/// Every noise of the simulation (header comment).
struct NoiseModel {
  TrackerModel tracker = TrackerModel::Realistic;
  double jitter_rms_mm = 0.09;          ///< realistic: 3D RMS per marker per frame (IR trackers' QA, 0.08-0.10 mm)
  double systematic_rms_mm = 0.25;      ///< realistic: the field's RMS over the working volume (NDI: 0.25 mm RMS)
  double tracker_marker_rms_mm = 0.25;  ///< worst-case: 3D RMS per marker centre, every frame
  double registration_fle_mm = 0.5;     ///< 3D RMS of seating the probe on a registration fiducial
  double probe_pointing_rms_mm = 0.5;   ///< 3D RMS of seating the probe tip on an evaluation fiducial
  double ct_voxel_mm = 0.5;             ///< CT voxel edge; fiducial centroid uniform within it
  double hand_translation_sd_mm = 0.5;  ///< per-axis SD of one placement by hand
  double hand_rotation_sd_deg = 0.5;    ///< per-axis SD of one placement by hand
  double guide_threshold_mm = 0.5;      ///< the surgeon stops when every point shows < this
  int max_attempts = 200;               ///< placements before the surgeon takes the best shown
  double hold_window_s = 0.5;           ///< averaging of captures, probe points, measurements (0 = one frame)
  double frame_rate_hz = 60;            ///< the camera's frame rate

  /// No noise at all (every error is then 0): NoiseModel{}.silenced().
  static NoiseModel none();
  /// This model with every source of error at zero; the tracker model, the readings (hold window,
  /// frame rate) and the surgeon's rule (threshold, attempts) are kept.
  NoiseModel silenced() const;
  /// The earlier model: worst-case tracker, single-frame readings, the same other figures.
  static NoiseModel worst_case();
  /// Frames in one hold: floor(window * rate) + 1 (1 for a window of 0).
  int hold_frames() const;
};

/// What to simulate.
struct ExperimentOptions {
  std::uint64_t seed = 1;
  NoiseModel noise;
  int fiducials = 6;            ///< evaluation fiducials on the cast (simple condition)
  int measurements = 5;         ///< readings per fiducial / landmark
  double move_mm = 3;           ///< simple-condition translations +-move_mm
  double move_deg = 3;          ///< simple-condition rotations +-move_deg (cant = roll, pitch, yaw)
  int clinical_cases = 7;
  int clinical_landmarks = 8;
};

/// One error reading.
struct ErrorReading {
  int group = 0;        ///< surgery (simple) or case (clinical), from 0
  int point = 0;        ///< fiducial or landmark, from 0
  int measurement = 0;  ///< from 0
  Eigen::Vector3d system_mm = Eigen::Vector3d::Zero();        ///< shown - planned, CT axes
  Eigen::Vector3d conventional_mm = Eigen::Vector3d::Zero();  ///< simple only: probed - planned displacement
  Eigen::Vector3d true_mm = Eigen::Vector3d::Zero();          ///< true final - planned position (simulation only)
};

/// Summary of a set of errors.
struct ErrorSummary {
  int n = 0;
  double mean_mm = 0, sd_mm = 0, min_mm = 0, max_mm = 0;  ///< of the 3D error |e|
  Eigen::Vector3d abs_mean_mm = Eigen::Vector3d::Zero();  ///< mean |e_x|, |e_y|, |e_z|
  Eigen::Vector3d abs_sd_mm = Eigen::Vector3d::Zero();    ///< SD of |e_x|, |e_y|, |e_z|
  Eigen::Vector3d rms_mm = Eigen::Vector3d::Zero();       ///< RMS of e_x, e_y, e_z
  double rms_3d_mm = 0;                                   ///< sqrt(mean |e|^2)
};

/// Summarises errors (needs at least 2; og::ArgumentError otherwise).
ErrorSummary summarize_errors(const std::vector<Eigen::Vector3d>& errors_mm);

/// One simple-condition surgery's result.
struct SurgeryResult {
  std::string name;                        ///< "X direction (+3mm)", "Cant (-3deg)", ...
  Eigen::Isometry3d T_plan_init = Eigen::Isometry3d::Identity();  ///< the planned move (CT frame)
  int attempts = 0;                        ///< placements the surgeon needed
  ErrorSummary system, conventional, truth;
  stats::TTest t_test;                     ///< Student t-test, 3D system vs conventional errors
};

/// The simple-condition experiment (Tables 3 and 4).
struct SimpleExperiment {
  std::vector<SurgeryResult> surgeries;    ///< 12: x+, x-, y+, y-, z+, z-, cant+-, pitch+-, yaw+-
  std::vector<ErrorReading> readings;      ///< every reading, surgery-major
  ErrorSummary system_total, conventional_total, true_total;
  stats::TTest t_test;                     ///< all system vs all conventional 3D errors
  stats::Anova anova_system, anova_conventional;  ///< 3D errors grouped by surgery
};

/// One clinical case's result.
struct ClinicalCase {
  Eigen::Isometry3d T_plan_init = Eigen::Isometry3d::Identity();
  ErrorSummary system, truth;
};

/// The clinical-condition experiment (Table 5).
struct ClinicalExperiment {
  std::vector<ClinicalCase> cases;
  std::vector<ErrorReading> readings;  ///< conventional_mm is zero
  ErrorSummary total, true_total;
};

/// One line of the error budget: the simple condition with one source of error alone (every other
/// figure zero), or all together.
struct BudgetRow {
  std::string source;     ///< "tracker jitter", ..., "all together"
  std::string parameter;  ///< its figure in words: "0.09 mm RMS per marker per frame"
  ErrorSummary system, truth, conventional;
};

/// The error budget of `options` (simple condition): jitter (or, worst-case, the per-frame tracker
/// noise), the systematic field (realistic only), registration FLE, CT voxel, probe pointing, hand
/// placement within the guide threshold, each alone, then all together. Deterministic for a seed.
std::vector<BudgetRow> error_budget(const ExperimentOptions& options);

/// The 12 planned moves of the simple condition (names as the thesis's Table 3, CT frame, rotations
/// about the arch centre), in thesis order.
std::vector<std::pair<std::string, Eigen::Isometry3d>> simple_condition_moves(double move_mm, double move_deg);

/// Runs the simple condition. Deterministic for a seed. Throws og::ArgumentError for bad options.
SimpleExperiment run_simple_condition(const ExperimentOptions& options);
/// Runs the clinical condition. Deterministic for a seed.
ClinicalExperiment run_clinical_condition(const ExperimentOptions& options);

/// The predicted RMS (3D) of the system error over the fiducials when only tracker noise is on and
/// the segment sits exactly at `T_plan_init`: first-order propagation through eq. 12-15, sum of the
/// independent fits' TREs (predicted_tre_mm) at each fiducial, 2 TRE_maxilla^2 + TRE_head(initial)^2
/// + TRE_head(now)^2; the registration's and the registration-time head sample's terms only act
/// through rotation x displacement (they cancel to first order) and are left out.
/// The per-frame noise is the model's (jitter_rms_mm, or worst-case tracker_marker_rms_mm); the
/// captures and the measurement each average hold_frames() frames, which divides each term by that
/// count (a live single-frame reading is not what is measured).
double predicted_tracker_only_system_rms_mm(const ExperimentOptions& options, const Eigen::Isometry3d& T_plan_init);

}  // namespace og::nav

// ---- Figures (navigation/src/experiments_plot.cpp) ----

namespace og::nav {

/// One strip of a strip plot: 3D errors (mm), their colour, and the thesis's mean (NaN: none).
struct PlotStrip {
  std::vector<double> values_mm;
  plot::Rgba colour;
  double thesis_mean_mm;
};

/// Writes a strip plot PNG: groups of strips side by side, dots spread over each strip, our mean
/// as a solid bar, the thesis's mean as a dashed orange bar with a diamond; y = 3D error from 0 mm.
/// Group names like "X direction (+3mm)" are written on two lines. Throws og::IoError on write.
/// Writes a grouped bar chart PNG: one group per row name, one bar per series (value in mm,
/// labelled with two decimals), y from 0 mm. Throws og::IoError on write.
void write_bar_chart(const std::string& png_path, const std::string& title, const std::vector<std::string>& group_names,
                     const std::vector<std::vector<double>>& values_mm,
                     const std::vector<std::pair<std::string, plot::Rgba>>& series);

void write_strip_plot(const std::string& png_path, const std::string& title, const std::vector<std::string>& group_names,
                      const std::vector<std::vector<PlotStrip>>& groups,
                      const std::vector<std::pair<std::string, plot::Rgba>>& legend);

}  // namespace og::nav
