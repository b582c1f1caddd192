#pragma once
// Navigate mode's controller: its state (a plain struct the panel reads), the actions the panel
// emits, and update() once a frame. Every navigation rule and number is NavState::guidance's
// (og::nav::GuidanceSession, the one `orthoguide guide` runs); the controller adds the typed setup
// and its settings file, the session recording and its event log. No GL context: it is unit-tested
// on its own (tests/app/test_nav_controller.cpp). The window's Session owns one and draws from it.
#include <array>
#include <cstdint>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "background.h"
#include "navigation/guidance_session.h"
#include "navigation/recording.h"
#include "navigation/usb_devices.h"
#include "planning/plan_replay.h"

namespace og::app {

/// Navigate mode's panel steps, in the order of the work in theatre (one is open at a time).
enum class NavStep : int { Tracker, Registration, Capture, Guide };
inline constexpr int kNavStepCount = 4;
/// "Tracker", "Registration", "Capture", "Guide".
const char* nav_step_name(NavStep step);

/// Navigate mode: the typed setup, the guidance session, this frame's view of it, the recording.
struct NavState {
  NavStep step = NavStep::Tracker;                          ///< the step open in the panel
  std::string source_text = "ndi-tcp:192.168.1.10";        ///< a parse_source_spec text
  std::string tool_names_text = "head,maxilla,probe,registration-body";  ///< NDI port handles in PHSR order
  std::string settings_path;                                ///< navigate.json remembering the typed source ("" = none: tests)
  std::vector<nav::UsbDevice> usb_devices;                  ///< USB-serial adapters found by the last listing
  bool usb_listed = false;                                  ///< a listing has been asked for
  std::string usb_message;                                  ///< why the list is empty or failed
  nav::GuidanceSession guidance;                            ///< the workflow
  // Typed file names.
  std::string plan_path = "navigation-plan.json";
  std::string plan_from;                                    ///< "the current plan" or the file ("" = none)
  std::string registration_path = "registration.json";     ///< orthoguide register --out
  std::string body_path = "registration-body.json";         ///< orthoguide regbody
  std::string ct_fiducials_path = "fiducials-ct.csv";       ///< the CT fiducials, name,x,y,z mm
  std::string tip_path = "probe-tip.json";                  ///< orthoguide pivot --out
  // This frame's view of the session (update()).
  std::vector<nav::ToolRow> tools;                          ///< the tool table, sorted by name
  nav::GuidanceReading reading;                             ///< this frame's evaluation
  std::optional<nav::HoldProgress> hold;                    ///< the hold-still measurement in progress
  std::string not_tracking;                                 ///< "" unless navigating and the reading is invalid: the banner's reason
  bool confirm_intermediate = false;                        ///< the "intermediate splint mounted?" question is up
  /// The outcome of the last hold-still action (capture, fiducial, measurement), shown beside its button.
  struct HoldNote {
    nav::HoldKind kind = nav::HoldKind::Measure;
    std::string text;  ///< "" = nothing to show
    bool ok = false;   ///< made (green) or refused (orange)
  } hold_note;
  std::array<float, 3> thresholds_mm{0.5f, 1.0f, 2.0f};     ///< green < t0 <= yellow < t1 <= orange < t2 <= red
  std::optional<std::int64_t> clock_override_ns;            ///< fixed "now" (tests, snapshots)
  // Session recording (samples + events, next to each other in one folder per session).
  std::string record_root;                                  ///< where session folders go ("" = none set: no recording)
  std::string recording_folder;                             ///< the folder being written ("" = not recording)
  std::size_t recorded_samples = 0;                         ///< samples written to it
  std::size_t recorded_events = 0;                          ///< events written to it
  bool record_on_guidance = true;                           ///< start recording when guidance starts
  std::string last_banner;                                  ///< the banner's reason last frame (events on change)
  bool last_tracking = false;                               ///< the source was Tracking last frame
  std::array<float, 3> last_thresholds_mm{0.5f, 1.0f, 2.0f}; ///< thresholds last frame (events on change)
  std::string message;                                      ///< last action's outcome or error
};

/// What the Navigate panel asks for (one struct per touch or edit).
namespace nav_action {
/// A typed field: which, and its new text.
struct SetText {
  enum class Field : std::uint8_t { Source, ToolNames, PlanPath, RegistrationPath, BodyPath, CtFiducialsPath, TipPath } field;
  std::string text;
};
struct RefreshUsb {};
struct Connect {};
struct Disconnect {};
struct StartRecording {};
struct StopRecording {};
struct SetRole {
  nav::Role role;
  std::string tool;  ///< "" = none
};
struct UseCurrentPlan {};
struct LoadPlan {};
struct SelectSegment {
  std::string name;
};
struct LoadRegistration {};
struct RegisterBody {};
struct CollectStart {};
struct CollectRecord {};
struct ToggleExclude {
  int index = 0;
};
struct CollectAccept {};
struct CollectRedo {};
struct SetHoldWindow {
  double seconds = 0.5;
};
struct CaptureRegistration {};
/// The "intermediate splint mounted?" question shown (true) or cancelled (false).
struct AskIntermediate {
  bool ask = true;
};
struct CaptureMaxilla {};
struct Measure {};
struct SetThreshold {
  int index = 0;
  float mm = 0;
};
struct SetStep {  ///< opens a step of the panel
  NavStep step = NavStep::Tracker;
};
}  // namespace nav_action

using NavAction = std::variant<nav_action::SetText, nav_action::RefreshUsb, nav_action::Connect, nav_action::Disconnect,
                               nav_action::StartRecording, nav_action::StopRecording, nav_action::SetRole,
                               nav_action::UseCurrentPlan, nav_action::LoadPlan, nav_action::SelectSegment,
                               nav_action::LoadRegistration, nav_action::RegisterBody, nav_action::CollectStart,
                               nav_action::CollectRecord, nav_action::ToggleExclude, nav_action::CollectAccept,
                               nav_action::CollectRedo, nav_action::SetHoldWindow, nav_action::CaptureRegistration,
                               nav_action::AskIntermediate, nav_action::CaptureMaxilla, nav_action::Measure,
                               nav_action::SetThreshold, nav_action::SetStep>;

/// Which steps are done, from the state alone: Tracker (tracking, with the head and maxilla roles
/// set), Registration (a plan and a registration), Capture (the chain calibrated: both captures),
/// Guide (a current reading).
std::array<bool, kNavStepCount> nav_steps_done(const NavState& n);
/// The first step not done (Guide when every one is).
NavStep suggested_nav_step(const std::array<bool, kNavStepCount>& done);

/// Where Navigate mode remembers the typed source: $XDG_CONFIG_HOME/orthoguide/navigate.json, else
/// $HOME/.config/orthoguide/navigate.json; "" when neither variable is set (or empty).
std::string default_nav_settings_path(const char* xdg_config_home, const char* home);

/// The controller.
class NavController {
 public:
  /// `io` does the slow I/O (the USB listing) off the UI thread (run_inline in tests).
  explicit NavController(IoRunner io = run_inline);
  ~NavController();
  NavController(const NavController&) = delete;
  NavController& operator=(const NavController&) = delete;

  const NavState& state() const { return n_; }
  /// For tests and snapshot staging: the state itself (the panel only reads it).
  NavState& state() { return n_; }
  /// Starts afresh (the source disconnected, the recording stopped), keeping the settings path.
  void reset();
  /// Another case was opened: its plan, registration and captures are not this one's
  /// (nav::GuidanceSession::forget_case); the tracker stays connected. Said in message and the
  /// event log.
  void forget_case();

  /// Carries out an action of the panel; `current_plan` is Plan mode's result (may be null).
  void apply(const NavAction& action, const plan::CaseResult* current_plan);
  /// Once a frame: polls the session, takes its events (messages, log, recording), rebuilds the
  /// tool table, evaluates; asks for the USB listing the first time.
  void update();
  /// "Now": NavState::clock_override_ns when set, else the host clock.
  std::int64_t now_ns() const;

  // The actions, by name (the panel's go through apply()).
  /// Uses `path` as the settings file and reads it (nav::parse_nav_settings): "source" and "tools"
  /// fill the typed fields. A missing file is fine; a bad one is ignored with a message naming it.
  void use_settings(const std::string& path);
  /// Writes the typed source and tool names to settings_path atomically, through the I/O runner
  /// (nothing when "").
  void save_settings();
  /// Opens the typed source (disconnecting first) and starts it; remembers a text that parses.
  void connect();
  /// Stops the source and forgets its samples (the calibration stays: a reconnection resumes).
  void disconnect();
  /// Lists the USB-serial adapters through the I/O runner (usb_message on failure).
  void refresh_usb();
  /// Starts recording into a new folder <record_root>/session-YYYYMMDD-HHMMSS[-N]/ holding
  /// samples.ogrec (every sample the session keeps) and events.jsonl (one JSON object a line:
  /// host_time_ns, event, details). False with a message when record_root is "" or it fails.
  bool start_recording();
  void stop_recording();
  /// Appends an event to events.jsonl (when recording).
  void event(const std::string& name, const nlohmann::json& details);
  void event(const std::string& name);
  /// Feeds one sample as if a source had delivered it (tests, snapshots).
  void inject(const nav::TrackerSample& sample);
  /// The plan navigated: Plan mode's result, a navigation-plan.json, or one given.
  void use_current_plan(const plan::CaseResult* current_plan);
  void load_plan(const std::string& path);
  void set_plan(plan::NavigationPlan p, const std::string& from);
  void select_segment(const std::string& segment);
  /// Reads a registration file (nav::read_registration_result, through the I/O runner) and uses it;
  /// drops the captures.
  void load_registration(const std::string& path);
  void set_registration(nav::RegistrationResult r, const std::string& from);
  /// The registration body's fiducials paired by name with the CT fiducials: T_ct_maxR, no probing
  /// (the files read through the I/O runner; the outcome in message).
  void register_body(const std::string& body_path, const std::string& ct_path);
  /// Probe collection: start (reads tip_path and ct_fiducials_path through the I/O runner); record
  /// the next fiducial (a second touch cancels its hold); exclude / include one; accept or redo.
  void collect_start();
  bool collect_record();
  void collect_toggle_exclude(int index);
  bool collect_accept();
  void collect_redo();
  /// Eq. 12 / eq. 13 holds, and the averaged measurement (false with the reason in message).
  bool capture_registration();
  bool capture_maxilla();
  bool measure();
  /// The hold-still window, seconds (0 = one frame).
  void set_hold_window(double seconds);

 private:
  void take_event(const nav::GuidanceEvent& e);
  void take_events();
  void record(const nav::TrackerSample& s);
  bool request_capture(nav::HoldKind kind, const char* hold_text);

  IoRunner io_;
  NavState n_;
  std::unique_ptr<nav::RecordingWriter> recorder_;
  std::unique_ptr<nav::LineWriter> events_;
};

}  // namespace og::app
