// Navigate mode's controller (nav_controller.h): the actions, update(), and the calls into
// NavState::guidance (nav::GuidanceSession), which holds every navigation rule: freshness, roles,
// registration, probe collection, captures of one device frame averaged while held still, and the
// live evaluation (eq. 12-15). Its files and devices: nav_files.cpp.
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <type_traits>

#include "engine/error.h"
#include "planning/plan_export.h"
#include "nav_controller.h"
#include "steps.h"

#include <algorithm>

namespace og::app {
namespace {

std::vector<std::string> split_names(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
    if (b != std::string::npos) out.push_back(item.substr(b, e - b + 1));
  }
  return out;
}

}  // namespace

std::int64_t NavController::now_ns() const {
  return n_.clock_override_ns ? *n_.clock_override_ns : nav::host_now_ns();
}

void NavController::connect() {
  NavState& n = n_;
  disconnect();
  try {
    const nav::SourceSpec spec = nav::parse_source_spec(n.source_text);
    save_settings();  // a text that parses is remembered, whether or not the device answers
    nav::SourceOptions options;
    options.tool_names = split_names(n.tool_names_text);
    n.guidance.connect(nav::open_source(spec, options));
    n.message = "Connecting to " + n.guidance.source()->description();
    event("connect", {{"source", n.guidance.source()->description()}});
  } catch (const std::exception& e) {
    n.message = std::string("Not connected: ").append(e.what());
  }
}

void NavController::disconnect() {
  NavState& n = n_;
  if (const nav::TrackerSource* src = n.guidance.source()) {
    const std::string description = src->description();
    n.message = "Disconnected from " + description;
    event("disconnect", {{"source", description}});
  }
  n.guidance.disconnect();  // no sample of the old connection may look current
  n.tools.clear();
}

void NavController::inject(const nav::TrackerSample& sample) {
  if (n_.guidance.ingest(sample)) record(sample);
}

void NavController::take_event(const nav::GuidanceEvent& e) {
  NavState& n = n_;
  n.message = e.message;
  // The outcome of a hold goes beside the button that started it too.
  if (e.hold) n.hold_note = {*e.hold, e.message, e.kind.find("refused") == std::string::npos};
  nlohmann::json d = {{"message", e.message}};
  if (!e.name.empty()) d["name"] = e.name;
  if (e.frames) {
    d["frames"] = e.frames;
    d["device_frames"] = {e.first_frame, e.last_frame};
    d["sd_mm"] = e.sd_mm;
    d["drift_mm"] = e.drift_mm;
  }
  if (e.kind == "fiducial_recorded" && n.guidance.collection())
    for (size_t i = 0; i < n.guidance.collection()->ct.size(); ++i)
      if (n.guidance.collection()->ct[i].name == e.name && n.guidance.collection()->p_mm[i]) {
        const Eigen::Vector3d& p = *n.guidance.collection()->p_mm[i];
        d["p_mm"] = {p.x(), p.y(), p.z()};
      }
  if (e.kind == "registration" && n.guidance.registration()) {
    const nav::RegistrationState& r = *n.guidance.registration();
    d["from"] = r.from;
    d["kind"] = r.marker_frame() ? "T_ct_maxR" : "T_ct_tracker";
    if (r.result.fre_rms_mm) d["fre_rms_mm"] = *r.result.fre_rms_mm;
  }
  // Guidance starts: the recording first, so that it holds the capture that started it.
  const bool guiding = e.kind == "capture_initial_maxilla" || e.kind == "capture_both";
  if (guiding && n.guidance.chain() && n.record_on_guidance && n.recording_folder.empty() && !n.record_root.empty() &&
      start_recording())
    n.message = e.message + " Recording to " + n.recording_folder;
  event(e.kind == "registration" ? "registration_accepted" : e.kind, d);
}

void NavController::update() {
  NavState& n = n_;
  if (!n.usb_listed) refresh_usb();
  nav::GuidanceSession& g = n.guidance;
  const std::int64_t now = now_ns();
  g.poll(now, [this](const nav::TrackerSample& s) { record(s); });
  g.assign_roles_by_name();
  take_events();
  n.tools = g.tools(now);
  n.hold = g.hold();
  n.reading = g.evaluate(now);
  n.not_tracking = n.reading.navigating && !n.reading.valid() ? n.reading.reason : "";
  // Events (when recording): contact with the source, threshold edits, the banner.
  const nav::TrackerSource* src = g.source();
  const bool tracking = src && src->state() == nav::SourceState::Tracking;
  if (src && tracking != n.last_tracking) {
    nlohmann::json d = {{"state", nav::state_name(src->state())}};
    if (const std::string err = src->last_error(); !err.empty()) d["error"] = err;
    event(tracking ? "contact" : "lost_contact", d);
  }
  n.last_tracking = tracking;
  if (n.thresholds_mm != n.last_thresholds_mm) {
    event("thresholds", {{"thresholds_mm", {n.thresholds_mm[0], n.thresholds_mm[1], n.thresholds_mm[2]}}});
    n.last_thresholds_mm = n.thresholds_mm;
  }
  if (n.not_tracking != n.last_banner) {
    if (n.not_tracking.empty()) event("banner_cleared", {{"was", n.last_banner}});
    else event("banner_shown", {{"banner", "NOT TRACKING"}, {"reason", n.not_tracking}});
    n.last_banner = n.not_tracking;
  }
}

void NavController::use_current_plan(const plan::CaseResult* current_plan) {
  if (!current_plan) {
    n_.message = "No plan in Plan mode: make or load one first, or load a navigation-plan.json.";
    return;
  }
  try {
    set_plan(plan::navigation_plan_of(*current_plan), "the current plan");
  } catch (const std::exception& e) {
    n_.message = std::string("Plan not used: ").append(e.what());
  }
}

void NavController::set_plan(plan::NavigationPlan p, const std::string& from) {
  NavState& n = n_;
  // Keep the tracked segment the operator chose, when the new plan has it.
  const std::string keep = n.guidance.segment();
  const std::string segment = p.find_segment(keep) ? keep : "";
  n.guidance.set_plan(std::move(p), segment);
  n.plan_from = from;
  n.message = n.guidance.segment().empty() ? "Plan: " + from + ": choose the tracked segment."
                                           : "Plan: " + from + ", tracked segment " + n.guidance.segment() + ".";
}

void NavController::select_segment(const std::string& segment) {
  try {
    n_.guidance.select_segment(segment);
  } catch (const std::exception& e) {
    n_.message = std::string("Segment not tracked: ").append(e.what());
  }
}

void NavController::set_registration(nav::RegistrationResult r, const std::string& from) {
  NavState& n = n_;
  n.confirm_intermediate = false;
  n.guidance.set_registration(std::move(r), from);
  take_events();
  n.message = "Registration loaded. Next: " + n.guidance.next_step() + ".";
}

bool NavController::collect_record() {
  NavState& n = n_;
  const auto hold = n.guidance.hold();
  if (hold && hold->kind == nav::HoldKind::Fiducial) {  // a second touch cancels
    n.guidance.cancel_hold();
    n.message = "Recording cancelled.";
    return false;
  }
  std::string why;
  n.hold_note = {nav::HoldKind::Fiducial, "", false};
  if (!n.guidance.record_next_fiducial(now_ns(), &why)) {
    n.message = "Not recording: " + why + ".";
    n.hold_note.text = n.message;
    return false;
  }
  if (const auto h = n.guidance.hold()) n.message = "Recording " + h->what + ": hold the probe tip still in the divot.";
  take_events();  // window 0: done at once
  return true;
}

void NavController::collect_toggle_exclude(int index) {
  NavState& n = n_;
  const auto& c = n.guidance.collection();
  if (!c || index < 0 || size_t(index) >= c->ct.size()) return;
  const std::string name = c->ct[size_t(index)].name;
  const bool was = c->excluded == name;
  n.guidance.toggle_exclude(size_t(index));
  event(was ? "fiducial_included" : "fiducial_excluded", {{"name", name}});
}

bool NavController::collect_accept() {
  NavState& n = n_;
  std::string why;
  if (!n.guidance.accept_collection(&why)) {
    n.message = "Not accepted: " + why + ".";
    return false;
  }
  take_events();
  n.confirm_intermediate = false;
  n.message = "Registration accepted. Next: " + n.guidance.next_step() + ".";
  return true;
}

void NavController::collect_redo() {
  n_.guidance.redo_collection();
  event("collection_redo");
  n_.message = "Collection cleared: record the fiducials again.";
}

bool NavController::request_capture(nav::HoldKind kind, const char* hold_text) {
  std::string why;
  n_.hold_note = {kind, "", false};
  if (!n_.guidance.request_capture(kind, now_ns(), &why)) {
    n_.message = "Not captured: " + why + ".";
    n_.hold_note.text = n_.message;
    return false;
  }
  n_.message = hold_text;
  take_events();
  return true;
}

bool NavController::capture_registration() {
  return request_capture(nav::HoldKind::RegistrationPose,
                         "Hold still: capturing the registration pose (head reference and registration marker).");
}

bool NavController::capture_maxilla() {
  n_.confirm_intermediate = false;
  return request_capture(nav::HoldKind::InitialMaxilla,
                         "Hold still: capturing the initial maxilla (head reference and maxilla marker).");
}

bool NavController::measure() {
  NavState& n = n_;
  std::string why;
  n.hold_note = {nav::HoldKind::Measure, "", false};
  if (!n.guidance.request_measure(now_ns(), &why)) {
    n.message = "Not measured: " + why + ".";
    n.hold_note.text = n.message;
    return false;
  }
  n.message = "Hold still: measuring.";
  take_events();
  return true;
}

void NavController::set_hold_window(double seconds) {
  try {
    n_.guidance.set_hold_window_ns(static_cast<std::int64_t>(std::llround(seconds * 1e9)));
  } catch (const std::exception& e) {
    n_.message = e.what();
  }
}

NavController::NavController(IoRunner io) : io_(std::move(io)) {}

NavController::~NavController() {
  n_.guidance.disconnect();
  stop_recording();
}

void NavController::reset() {
  const std::string settings = n_.settings_path;
  disconnect();
  stop_recording();
  n_ = NavState{};
  n_.settings_path = settings;
}

void NavController::forget_case() {
  NavState& n = n_;
  const bool had = n.guidance.plan() || n.guidance.registration() || n.guidance.calibration();
  n.guidance.forget_case();
  n.plan_from.clear();
  n.hold_note = {};
  n.confirm_intermediate = false;
  n.step = n.step == NavStep::Tracker ? NavStep::Tracker : NavStep::Registration;
  if (had) {
    n.message = "Another case was opened: its plan, registration and captures are needed again";
    event("case_changed");
  }
}

void NavController::take_events() {
  for (const nav::GuidanceEvent& e : n_.guidance.take_events()) take_event(e);
}

void NavController::apply(const NavAction& action, const plan::CaseResult* current_plan) {
  namespace a = nav_action;
  std::visit(
      [&](const auto& x) {
        using T = std::decay_t<decltype(x)>;
        if constexpr (std::is_same_v<T, a::SetText>) {
          using F = a::SetText::Field;
          std::string* field = x.field == F::Source            ? &n_.source_text
                               : x.field == F::ToolNames        ? &n_.tool_names_text
                               : x.field == F::PlanPath         ? &n_.plan_path
                               : x.field == F::RegistrationPath ? &n_.registration_path
                               : x.field == F::BodyPath         ? &n_.body_path
                               : x.field == F::CtFiducialsPath  ? &n_.ct_fiducials_path
                                                                : &n_.tip_path;
          *field = x.text;
        } else if constexpr (std::is_same_v<T, a::RefreshUsb>) {
          refresh_usb();
        } else if constexpr (std::is_same_v<T, a::Connect>) {
          connect();
        } else if constexpr (std::is_same_v<T, a::Disconnect>) {
          disconnect();
        } else if constexpr (std::is_same_v<T, a::StartRecording>) {
          start_recording();
        } else if constexpr (std::is_same_v<T, a::StopRecording>) {
          stop_recording();
        } else if constexpr (std::is_same_v<T, a::SetRole>) {
          n_.guidance.set_role(x.role, x.tool);
        } else if constexpr (std::is_same_v<T, a::UseCurrentPlan>) {
          use_current_plan(current_plan);
        } else if constexpr (std::is_same_v<T, a::LoadPlan>) {
          load_plan(n_.plan_path);
        } else if constexpr (std::is_same_v<T, a::SelectSegment>) {
          select_segment(x.name);
        } else if constexpr (std::is_same_v<T, a::LoadRegistration>) {
          load_registration(n_.registration_path);
        } else if constexpr (std::is_same_v<T, a::RegisterBody>) {
          register_body(n_.body_path, n_.ct_fiducials_path);
        } else if constexpr (std::is_same_v<T, a::CollectStart>) {
          collect_start();
        } else if constexpr (std::is_same_v<T, a::CollectRecord>) {
          collect_record();
        } else if constexpr (std::is_same_v<T, a::ToggleExclude>) {
          collect_toggle_exclude(x.index);
        } else if constexpr (std::is_same_v<T, a::CollectAccept>) {
          collect_accept();
        } else if constexpr (std::is_same_v<T, a::CollectRedo>) {
          collect_redo();
        } else if constexpr (std::is_same_v<T, a::SetHoldWindow>) {
          set_hold_window(x.seconds);
        } else if constexpr (std::is_same_v<T, a::CaptureRegistration>) {
          capture_registration();
        } else if constexpr (std::is_same_v<T, a::AskIntermediate>) {
          n_.confirm_intermediate = x.ask;
        } else if constexpr (std::is_same_v<T, a::CaptureMaxilla>) {
          capture_maxilla();
        } else if constexpr (std::is_same_v<T, a::Measure>) {
          measure();
        } else if constexpr (std::is_same_v<T, a::SetThreshold>) {
          if (x.index >= 0 && x.index < 3) n_.thresholds_mm[std::size_t(x.index)] = x.mm;
        } else if constexpr (std::is_same_v<T, a::SetStep>) {
          n_.step = x.step;
        }
      },
      action);
}

const char* nav_step_name(NavStep step) {
  switch (step) {
    case NavStep::Tracker: return "Tracker";
    case NavStep::Registration: return "Registration";
    case NavStep::Capture: return "Capture";
    case NavStep::Guide: return "Guide";
  }
  return "";
}

std::array<bool, kNavStepCount> nav_steps_done(const NavState& n) {
  const nav::GuidanceSession& g = n.guidance;
  std::array<bool, kNavStepCount> d{};
  const bool tools_ok = !n.tools.empty() && std::all_of(n.tools.begin(), n.tools.end(), [&](const nav::ToolRow& t) {
    const bool needed = t.name == g.role(nav::Role::Head) || t.name == g.role(nav::Role::Maxilla);
    return !needed || t.status == nav::ToolStatus::Ok;
  });
  d[size_t(NavStep::Tracker)] = g.any_sample() && !g.role(nav::Role::Head).empty() && !g.role(nav::Role::Maxilla).empty() && tools_ok;
  d[size_t(NavStep::Registration)] = g.plan().has_value() && g.registration().has_value();
  d[size_t(NavStep::Capture)] = g.chain().has_value();
  d[size_t(NavStep::Guide)] = n.reading.valid();
  return d;
}

NavStep suggested_nav_step(const std::array<bool, kNavStepCount>& done) { return first_step_not_done<NavStep>(done); }

}  // namespace og::app
