#pragma once
// The guidance session: the one place the navigation workflow lives. Navigate mode, `orthoguide
// guide`, `orthoguide register` and the simulated accuracy experiments (`evaluate guide`) all run
// through it, so the numbers the surgeon sees are the numbers the tests and benchmarks check.
//
// The workflow (thesis §3; the transform chain is navigation/transform_chain.h):
//   samples       from a TrackerSource (connect + poll) or handed in one by one (ingest: the
//                 experiments, tests); the newest sample per tool and its frame rate are kept, and
//                 a sample repeating its tool's last device frame is dropped (a repeated frame
//                 re-stamped on arrival would look fresher than it is).
//   roles         which tool is the head reference, the maxilla marker, the probe and the
//                 registration body (set, or taken from tool names: assign_roles_by_name).
//   plan          the navigation plan and the tracked segment.
//   registration  T_ct_tracker (fiducials probed in the tracker frame) or T_ct_maxR (fiducials in
//                 the registration marker's frame: the registration body, or probed relative to
//                 it): from a file, from named point lists (register_named: missing and extra names
//                 refused, FRE, residuals, leave-one-out, predicted TRE at the plan's points), or
//                 collected here with the probe.
//   captures      eq. 12-13: the registration pose (head reference and registration marker, the
//                 registration splint on) and the initial maxilla (head reference and maxilla
//                 marker, the intermediate splint on, before the osteotomy). Every capture is made
//                 from samples of one device frame (never a head of one frame with a marker of
//                 another: the head may have moved in between), averaged over a hold-still window.
//   evaluate      eq. 15 at a host time, from the newest device frame that has both markers (the
//                 newest of each for a source without frame numbers): a reading (per-landmark
//                 discrepancy, 6-DOF residual) or invalid with its reason and no numbers; `measure`
//                 is the reading averaged over a hold-still window, with its SD.
//
// Hold still (navigation/pose_average.h): a capture, a probe fiducial and a measurement collect
// the device frames in which every tool they need is visible, from the request on, until they
// span HoldStillOptions::window_ns of host time; the mean pose is then taken (quaternion mean).
// A tool that goes out of view, a drift or spread beyond the limits, a source without frame
// numbers or a hold not filled in time refuses the measurement with its reason. A window of 0 is
// one frame: the newest frame that has every needed tool, made at once.
//
// Threads: one thread owns a session (the UI thread, the CLI's loop); the source's own I/O thread
// only fills the source's ring.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "navigation/chain_files.h"
#include "navigation/fiducials.h"
#include "navigation/pose_average.h"
#include "navigation/registration.h"
#include "navigation/ring_buffer.h"
#include "navigation/tracker_source.h"
#include "navigation/transform_chain.h"
#include "planning/navigation_plan.h"

namespace og::nav {

/// The tools of the workflow.
enum class Role : std::uint8_t { Head = 0, Maxilla = 1, Probe = 2, RegistrationBody = 3 };
/// Number of roles.
inline constexpr std::size_t kRoleCount = 4;
/// "head reference", "maxilla marker", "probe", "registration body".
const char* role_name(Role role) noexcept;

/// A source's state as the operator reads it: "connecting", "connected, waiting for the first
/// sample" (a socket is open but nothing has arrived: an OpenIGTLink server that has not been
/// asked, a tracker without tools), "tracking", "lost contact", "finished", "stopped", "idle".
std::string source_state_text(SourceState state, bool any_sample);

/// The session's settings.
struct GuidanceOptions {
  /// The freshness limit (pose_problem): a sample older (or newer) than this is not current.
  std::int64_t max_age_ns = ChainOptions{}.max_age_ns;
  /// Hold-still limits of captures, probe fiducials and measurements.
  HoldStillOptions hold;
};

/// One row of the tool table.
struct ToolRow {
  std::string name;
  ToolStatus status = ToolStatus::Missing;  ///< of its newest sample
  double rate_hz = 0;                       ///< device frames per host second over >= 0.5 s (0 = not yet known)
  double age_ms = 0;                        ///< now - its newest sample's host time
  std::string problem;                      ///< pose_problem of its newest sample ("" = current)
};

/// The registration in use.
struct RegistrationState {
  /// The result (exactly one of T_ct_tracker / T_ct_maxR).
  RegistrationResult result;
  /// Where it came from: a file name, "body.json + ct.csv", "probe collection (tracker frame)".
  std::string from;
  /// The fit, when the registration was made here (not read from a file).
  std::optional<NamedRegistration> fit;
  /// Predicted TRE at the plan's points of interest (initial positions), with the fit and a plan.
  std::vector<std::pair<std::string, double>> predicted_tre_mm;
  /// True for T_ct_maxR (fiducials in the registration marker's frame).
  bool marker_frame() const { return result.T_ct_maxR.has_value(); }
};

/// The fiducials being collected with the probe.
struct ProbeCollection {
  std::string probe_tool;                               ///< the probe
  std::string reference_tool;                           ///< the points are taken in its frame ("" = tracker frame)
  Eigen::Vector3d tip_probe_mm = Eigen::Vector3d::Zero();  ///< the pivot-calibrated tip
  std::vector<NamedPoint> ct;                           ///< the CT fiducials, in the file's order
  std::vector<std::optional<Eigen::Vector3d>> p_mm;     ///< per fiducial: the mean tip (reference frame), once recorded
  std::vector<std::size_t> frames;                      ///< per fiducial: frames averaged
  std::vector<double> sd_mm;                            ///< per fiducial: spread of the tip over its hold
  std::string excluded;                                 ///< the fiducial left out of the fit ("" = none)
  std::optional<NamedRegistration> fit;                 ///< over the recorded ones, once >= 3 are used
  std::vector<std::pair<std::string, double>> predicted_tre_mm;  ///< at the plan's points, with the fit
  std::string fit_problem;                              ///< why there is no fit ("" = there is, or < 3 recorded)
  /// Index of the first fiducial not recorded yet, or -1.
  int next() const;
  /// Number recorded.
  std::size_t recorded() const;
  /// The residual of fiducial i in the fit (nullopt: not recorded, or no fit).
  std::optional<double> residual_mm(std::size_t i) const;
};

/// What a hold-still measurement is for.
enum class HoldKind : std::uint8_t { RegistrationPose, InitialMaxilla, BothCaptures, Fiducial, Measure };
/// "registration pose", "initial maxilla", "registration pose and initial maxilla", "fiducial", "measurement".
const char* hold_kind_name(HoldKind kind) noexcept;

/// A hold in progress.
struct HoldProgress {
  HoldKind kind = HoldKind::Measure;
  std::string what;          ///< "the registration pose", "fiducial F3", "the measurement"
  double elapsed_s = 0;      ///< host time covered by the frames gathered so far
  double window_s = 0;       ///< the window
  std::size_t frames = 0;    ///< frames gathered
};

/// Something that happened (a capture made or refused, a fiducial recorded, a measurement), in
/// order; take_events() hands them over (the window logs them, the CLI prints them).
struct GuidanceEvent {
  /// "capture_registration_pose", "capture_initial_maxilla", "capture_refused", "fiducial_recorded",
  /// "fiducial_refused", "measurement", "measurement_refused", "registration".
  std::string kind;
  /// For people: "Registration pose captured (30 frames over 0.50 s, SD 0.03 mm)." / the refusal.
  std::string message;
  std::int64_t host_time_ns = 0;  ///< the sample (or the time) that decided it
  std::optional<HoldKind> hold;   ///< the hold it ends, for hold events
  std::string name;               ///< the fiducial, for fiducial events
  std::size_t frames = 0;         ///< frames averaged
  double sd_mm = 0, drift_mm = 0; ///< stillness over the hold
  std::uint64_t first_frame = 0, last_frame = 0;  ///< the device frames used
  std::uint64_t samples = 0;      ///< samples_ingested() when it happened
};

/// A reading averaged over a hold-still window.
struct AveragedReading {
  ChainReading reading;           ///< from the mean T_head_maxP
  std::vector<double> point_sd_mm;  ///< per point of interest: RMS spread of its per-frame position
  std::size_t frames = 0;
  double window_s = 0;            ///< host time the frames span
  double drift_mm = 0;            ///< worst point
  std::int64_t host_time_ns = 0;  ///< the last frame's
};

/// The result of evaluate(): current numbers, or none and why.
struct GuidanceReading {
  std::optional<ChainReading> reading;  ///< empty when invalid: no number that looks current
  std::string reason;                   ///< "" when valid
  /// True once the chain is calibrated: an invalid reading is then "not tracking", else the
  /// workflow is not done ("not navigating", the reason names the next step).
  bool navigating = false;
  /// now - the older of the two samples used (valid readings only).
  std::optional<std::int64_t> latency_ns;
  bool valid() const { return reading.has_value(); }
};

/// The session.
class GuidanceSession {
 public:
  GuidanceSession();
  explicit GuidanceSession(GuidanceOptions options);
  ~GuidanceSession();
  GuidanceSession(GuidanceSession&&) noexcept;
  GuidanceSession& operator=(GuidanceSession&&) noexcept;
  GuidanceSession(const GuidanceSession&) = delete;
  GuidanceSession& operator=(const GuidanceSession&) = delete;

  // ---- Settings ------------------------------------------------------------------------------
  const GuidanceOptions& options() const { return options_; }
  /// Changes the hold-still window (ns, >= 0); og::ArgumentError otherwise.
  void set_hold_window_ns(std::int64_t window_ns);

  // ---- Samples -------------------------------------------------------------------------------
  /// Takes `source` (started here) in place of any other (disconnect() first).
  void connect(std::unique_ptr<TrackerSource> source);
  /// Stops and drops the source and forgets every sample and rate (no sample of an old connection
  /// may look current); a hold in progress is refused. Roles, plan, registration and calibration stay.
  void disconnect();
  /// The source, or null.
  const TrackerSource* source() const { return source_.get(); }
  /// "tracking", "connected, waiting for the first sample", ... (source_state_text); "" without a source.
  std::string source_state() const;
  /// Drains the source (if any) sample by sample: each sample kept is ingested, then handed to
  /// `on_sample` (to record or print it; the session already holds it). Then update(now_ns).
  /// Returns the number of samples kept.
  std::size_t poll(std::int64_t now_ns, const std::function<void(const TrackerSample&)>& on_sample = {});
  /// Samples waiting in the source's ring (0 without a source).
  std::size_t pending_samples() const { return source_ ? source_->samples().size_approx() : 0; }
  /// Takes one sample: false when it repeats its tool's last device frame (dropped).
  bool ingest(const TrackerSample& sample);
  /// Ends holds that have waited too long (refused) at host time now_ns; poll() calls it.
  void update(std::int64_t now_ns);
  /// Samples ingested (kept) since construction.
  std::uint64_t samples_ingested() const { return ingested_; }
  /// Samples dropped as repeated device frames.
  std::uint64_t repeated_frames() const { return repeated_; }
  /// True once any sample was ingested since the last disconnect.
  bool any_sample() const { return latest_.size() > 0; }
  /// The newest sample of `tool`.
  std::optional<PoseSample> latest(std::string_view tool) const;
  /// The newest sample of `tool` as it arrived.
  std::optional<TrackerSample> latest_sample(std::string_view tool) const;
  /// `tool`'s pose when it is current at now_ns (pose_problem), else nullopt and *why (if given)
  /// says "<role or tool>: <problem>".
  std::optional<Eigen::Isometry3d> current_pose(std::string_view tool, std::int64_t now_ns, std::string* why = nullptr) const;
  /// Every tool seen, sorted by name.
  std::vector<ToolRow> tools(std::int64_t now_ns) const;

  // ---- Roles ---------------------------------------------------------------------------------
  void set_role(Role role, std::string tool);
  const std::string& role(Role role) const { return roles_[static_cast<std::size_t>(role)]; }
  /// Each role nobody assigned takes the first tool seen (by name order) whose name says what it
  /// is (head: head/ref/skull; maxilla: max/splint/maxilla; probe: probe/pointer/stylus;
  /// registration body: reg/body/fiducial) and that has no role yet.
  void assign_roles_by_name();
  /// The tool the registration pose is captured with: the registration body if one is assigned,
  /// else the maxilla marker (the registration splint carries the maxilla marker).
  const std::string& registration_marker() const;

  /// Another patient's case: drops the plan, the registration, a probe collection, the captures,
  /// the chain and the last measurement, and cancels a hold. The source, its samples and the
  /// roles stay (the tracker and its tools are the theatre's, not the case's).
  void forget_case();

  // ---- Plan ----------------------------------------------------------------------------------
  /// Navigates `plan`; tracked segment `segment`, or when "" the one named "maxilla", else the
  /// plan's only segment; with several and none named "maxilla" no segment is tracked until
  /// select_segment(). Throws og::ArgumentError for a `segment` the plan does not have. Drops the
  /// chain (the calibration stays).
  void set_plan(plan::NavigationPlan plan, const std::string& segment = "");
  /// Tracks `segment` (og::ArgumentError when the plan has none such, or there is no plan).
  void select_segment(const std::string& segment);
  const std::optional<plan::NavigationPlan>& plan() const { return plan_; }
  /// The tracked segment ("" = none chosen).
  const std::string& segment() const { return segment_; }

  // ---- Registration --------------------------------------------------------------------------
  /// Uses `r` (exactly one transform set; og::ArgumentError otherwise). Drops the captures.
  void set_registration(RegistrationResult r, std::string from);
  /// Registers named fiducials and uses the result: `moving` in the tracker frame, or in the
  /// registration marker's frame when `marker_frame` (then `marker_tool` becomes the registration
  /// body role, when not empty). Throws og::ArgumentError as register_named() does.
  const RegistrationState& register_named_points(const std::vector<NamedPoint>& fixed_ct, const std::vector<NamedPoint>& moving,
                                                 bool marker_frame, const std::string& marker_tool, std::string from,
                                                 const std::string& exclude = "", const std::string& fixed_label = "the CT fiducials");
  const std::optional<RegistrationState>& registration() const { return registration_; }
  /// The TRE predicted at `targets` (CT frame) for the registration made here (og::ArgumentError
  /// when there is none, or naming the target the prediction refuses).
  std::vector<RegistrationTarget> predicted_tre_at(const std::vector<NamedPoint>& targets) const;

  // ---- Probe collection ----------------------------------------------------------------------
  /// Starts collecting `ct` (>= 3 fiducials) with the probe role's tool (the tip's tool when no
  /// probe is assigned), relative to the registration body when one is assigned, else in the
  /// tracker frame. Throws og::ArgumentError (fewer than 3, duplicate names, no probe).
  void start_collection(const ProbeTip& tip, std::vector<NamedPoint> ct);
  /// Starts the hold for the next fiducial not recorded. False with `why` when no collection, all
  /// are recorded, or another hold runs.
  bool record_next_fiducial(std::int64_t now_ns, std::string* why = nullptr);
  /// Leaves fiducial `index` out of the fit, or puts it back when it is the excluded one; refits.
  void toggle_exclude(std::size_t index);
  /// Forgets every recorded point.
  void redo_collection();
  /// Uses the fit as the registration (T_ct_maxR relative to a body, else T_ct_tracker). False
  /// with `why` when there is no fit.
  bool accept_collection(std::string* why = nullptr);
  /// Ends the collection without using it.
  void cancel_collection();
  const std::optional<ProbeCollection>& collection() const { return collection_; }

  // ---- Captures (eq. 12-13) and measurements -------------------------------------------------
  /// Starts the capture (or makes it at once when the window is 0). RegistrationPose needs a
  /// registration; InitialMaxilla needs the registration pose; BothCaptures (one splint carries
  /// the maxilla marker through both: `orthoguide guide` without --init-after-s) needs a
  /// registration. False with `why` when a precondition is missing, another hold runs, or (window
  /// 0) the newest frame cannot be used; the outcome of a started hold comes as an event.
  bool request_capture(HoldKind kind, std::int64_t now_ns, std::string* why = nullptr);
  /// Uses a calibration made elsewhere (a chain-calibration file): both captures done.
  void set_calibration(const ChainCalibration& c);
  /// Starts an averaged reading (needs the chain). False with `why` otherwise.
  bool request_measure(std::int64_t now_ns, std::string* why = nullptr);
  /// The hold in progress, if any.
  std::optional<HoldProgress> hold() const;
  /// Abandons the hold in progress (no event).
  void cancel_hold();
  /// The registration pose is captured (T_ct_maxR and T_maxR_head known).
  bool registration_pose_captured() const { return calibration_.has_value(); }
  /// The initial maxilla is captured (T_head_maxPi known).
  bool initial_captured() const { return initial_captured_; }
  /// The calibration so far (T_head_maxPi meaningful only once initial_captured()).
  const std::optional<ChainCalibration>& calibration() const { return calibration_; }
  /// The chain, once plan, segment and both captures are there.
  const std::optional<TransformChain>& chain() const { return chain_; }
  /// The last averaged reading.
  const std::optional<AveragedReading>& last_measurement() const { return measurement_; }

  // ---- Live ----------------------------------------------------------------------------------
  /// Eq. 15 at host time now_ns (header comment). Invalid reasons: the next workflow step when not
  /// navigating ("next: capture the registration pose", "capturing the registration pose: hold
  /// still (0.20 of 0.50 s)"); when navigating, "no tracker connected", "lost connection
  /// (lost contact): <error>", or the chain's "head marker: sample 150.0 ms old (limit 100.0 ms)".
  GuidanceReading evaluate(std::int64_t now_ns) const;
  /// The next step of the workflow for the operator ("connect the tracker", "choose the plan",
  /// "choose the tracked segment", "load the registration", "record the fiducials with the probe",
  /// "capture the registration pose", "capture the initial maxilla"); "" once navigating.
  std::string next_step() const;
  /// `tool`'s pose in the CT frame now, for drawing it: through the head reference (eq. 15) once
  /// the registration pose is captured, else through T_ct_tracker; nullopt when either pose is not
  /// current or there is no way to the CT frame.
  std::optional<Eigen::Isometry3d> tool_in_ct(std::string_view tool, std::int64_t now_ns) const;

  /// The events since the last call, in order.
  std::vector<GuidanceEvent> take_events();

 private:
  struct Hold;
  void rebuild_chain();
  void refit_collection();
  void finish_hold(std::int64_t host_time_ns);
  void refuse_hold(const std::string& reason, std::int64_t host_time_ns);
  void hold_frame(const TrackerSample& s);
  bool start_hold(HoldKind kind, std::vector<std::string> tools, std::int64_t now_ns, std::string* why);
  void emit(GuidanceEvent e);
  /// The samples of `tools` from the newest device frame that has them all (recent_ history).
  std::optional<std::vector<TrackerSample>> newest_common_frame(const std::vector<std::string>& tools) const;

  GuidanceOptions options_;
  std::unique_ptr<TrackerSource> source_;
  LatestPerTool latest_;
  std::map<std::string, std::deque<TrackerSample>, std::less<>> recent_;  ///< last frames per tool (window-0 captures)
  std::map<std::string, std::pair<std::uint64_t, std::int64_t>, std::less<>> rate_window_;
  std::map<std::string, double, std::less<>> rate_hz_;
  std::uint64_t ingested_ = 0, repeated_ = 0;
  std::array<std::string, kRoleCount> roles_;
  std::optional<plan::NavigationPlan> plan_;
  std::string segment_;
  std::optional<RegistrationState> registration_;
  std::optional<ProbeCollection> collection_;
  std::optional<ChainCalibration> calibration_;
  bool initial_captured_ = false;
  std::optional<TransformChain> chain_;
  std::optional<AveragedReading> measurement_;
  std::unique_ptr<Hold> hold_;
  std::vector<GuidanceEvent> events_;
};

}  // namespace og::nav
