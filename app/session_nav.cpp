// Navigate mode, the session side: the typed setup and its settings file, the recording and
// event log, and the calls into NavState::guidance (nav::GuidanceSession), which holds every
// navigation rule: freshness, roles, registration, probe collection, captures of one device frame
// averaged while held still, and the live evaluation (eq. 12-15). `orthoguide guide` runs the same.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "engine/error.h"
#include "engine/file_io.h"
#include "engine/mesh_io.h"
#include "navigation/chain_files.h"
#include "navigation/fiducials.h"
#include "navigation/registration_body.h"
#include "planning/plan_export.h"
#include "session.h"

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

std::string default_nav_settings_path(const char* xdg_config_home, const char* home) {
  if (xdg_config_home && *xdg_config_home) return std::string(xdg_config_home).append("/orthoguide/navigate.json");
  if (home && *home) return std::string(home).append("/.config/orthoguide/navigate.json");
  return "";
}

void Session::nav_use_settings(const std::string& path) {
  NavState& n = state_.nav;
  n.settings_path = path;
  if (path.empty() || !std::filesystem::exists(path)) return;
  try {
    const nav::NavSettings s = nav::parse_nav_settings(read_whole_file(path), path);
    if (s.source) n.source_text = *s.source;
    if (s.tools) n.tool_names_text = *s.tools;
  } catch (const std::exception& e) {
    n.message = std::string("Settings ignored: ").append(e.what());
  }
}

void Session::nav_save_settings() {
  NavState& n = state_.nav;
  if (n.settings_path.empty()) return;
  try {
    const std::filesystem::path dir = std::filesystem::path(n.settings_path).parent_path();
    if (!dir.empty()) std::filesystem::create_directories(dir);
    write_file_atomic(n.settings_path, nav::format_nav_settings({n.source_text, n.tool_names_text}));
  } catch (const std::exception& e) {
    n.message = std::string("Settings not saved: ").append(n.settings_path).append(": ").append(e.what());
  }
}

void Session::nav_refresh_usb() {
  NavState& n = state_.nav;
  n.usb_listed = true;
  n.usb_devices.clear();
  try {
    n.usb_devices = nav::list_usb_serial_devices();
    n.usb_message = n.usb_devices.empty() ? "no USB-serial adapter found" : "";
  } catch (const std::exception& e) {
    n.usb_message = std::string("USB not listed: ").append(e.what());
  }
}

bool Session::nav_start_recording() {
  NavState& n = state_.nav;
  if (!n.recording_folder.empty()) return true;
  if (n.record_root.empty()) {
    n.message = "Not recording: no session folder set.";
    return false;
  }
  try {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    localtime_r(&t, &tm);
    char stamp[32];
    std::strftime(stamp, sizeof stamp, "session-%Y%m%d-%H%M%S", &tm);
    std::filesystem::path folder = std::filesystem::path(n.record_root) / stamp;
    for (int k = 2; std::filesystem::exists(folder); ++k)
      folder = std::filesystem::path(n.record_root) / std::string(stamp).append("-").append(std::to_string(k));
    std::filesystem::create_directories(folder);
    const std::string description = n.guidance.source() ? n.guidance.source()->description()
                                                        : std::string(n.guidance.any_sample() ? "test samples" : "none");
    nav_recorder_ = std::make_unique<nav::RecordingWriter>((folder / "samples.ogrec").string(), description);
    const std::string events = (folder / "events.jsonl").string();
    nav_events_ = std::make_unique<std::ofstream>(events, std::ios::trunc);
    if (!*nav_events_) throw IoError(events, "cannot be created");
    n.recording_folder = folder.string();
    n.recorded_samples = 0;
    n.recorded_events = 0;
    nav_event("recording_started", {{"source", description}});
    n.message = "Recording to " + n.recording_folder;
    return true;
  } catch (const std::exception& e) {
    nav_recorder_.reset();
    nav_events_.reset();
    n.recording_folder.clear();
    n.message = std::string("Not recording: ").append(e.what());
    return false;
  }
}

void Session::nav_stop_recording() {
  NavState& n = state_.nav;
  if (n.recording_folder.empty()) return;
  nav_event("recording_stopped", {{"samples", n.recorded_samples}});
  try {
    if (nav_recorder_) nav_recorder_->close();
  } catch (const std::exception& e) {
    n.message = std::string("Recording not closed cleanly: ").append(e.what());
  }
  nav_recorder_.reset();
  nav_events_.reset();
  n.message = "Recorded " + std::to_string(n.recorded_samples) + " samples to " + n.recording_folder;
  n.recording_folder.clear();
}

void Session::nav_event(const std::string& name) { nav_event(name, nlohmann::json::object()); }

void Session::nav_event(const std::string& name, const nlohmann::json& details) {
  NavState& n = state_.nav;
  if (!nav_events_) return;
  nlohmann::json j = {{"host_time_ns", nav_now_ns()}, {"event", name}};
  for (auto it = details.begin(); it != details.end(); ++it) j[it.key()] = it.value();
  *nav_events_ << j.dump() << '\n';
  nav_events_->flush();
  if (!*nav_events_) {
    n.message = "Events not written: " + n.recording_folder;
    nav_events_.reset();
    return;
  }
  ++n.recorded_events;
}

void Session::nav_record(const nav::TrackerSample& s) {
  if (!nav_recorder_) return;
  try {
    nav_recorder_->write(s);
    ++state_.nav.recorded_samples;
  } catch (const std::exception& e) {
    state_.nav.message = std::string("Recording stopped: ").append(e.what());
    nav_recorder_.reset();
  }
}

std::int64_t Session::nav_now_ns() const {
  return state_.nav.clock_override_ns ? *state_.nav.clock_override_ns : nav::host_now_ns();
}

void Session::nav_connect() {
  NavState& n = state_.nav;
  nav_disconnect();
  try {
    const nav::SourceSpec spec = nav::parse_source_spec(n.source_text);
    nav_save_settings();  // a text that parses is remembered, whether or not the device answers
    nav::SourceOptions options;
    options.tool_names = split_names(n.tool_names_text);
    n.guidance.connect(nav::open_source(spec, options));
    n.message = "Connecting to " + n.guidance.source()->description();
    nav_event("connect", {{"source", n.guidance.source()->description()}});
  } catch (const std::exception& e) {
    n.message = std::string("Not connected: ").append(e.what());
  }
}

void Session::nav_disconnect() {
  NavState& n = state_.nav;
  if (const nav::TrackerSource* src = n.guidance.source()) {
    const std::string description = src->description();
    n.message = "Disconnected from " + description;
    nav_event("disconnect", {{"source", description}});
  }
  n.guidance.disconnect();  // no sample of the old connection may look current
  n.tools.clear();
}

void Session::nav_inject(const nav::TrackerSample& sample) {
  if (state_.nav.guidance.ingest(sample)) nav_record(sample);
}

void Session::nav_take_event(const nav::GuidanceEvent& e) {
  NavState& n = state_.nav;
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
      nav_start_recording())
    n.message = e.message + " Recording to " + n.recording_folder;
  nav_event(e.kind == "registration" ? "registration_accepted" : e.kind, d);
}

void Session::nav_update() {
  NavState& n = state_.nav;
  nav::GuidanceSession& g = n.guidance;
  const std::int64_t now = nav_now_ns();
  g.poll(now, [this](const nav::TrackerSample& s) { nav_record(s); });
  g.assign_roles_by_name();
  for (const nav::GuidanceEvent& e : g.take_events()) nav_take_event(e);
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
    nav_event(tracking ? "contact" : "lost_contact", d);
  }
  n.last_tracking = tracking;
  if (n.thresholds_mm != n.last_thresholds_mm) {
    nav_event("thresholds", {{"thresholds_mm", {n.thresholds_mm[0], n.thresholds_mm[1], n.thresholds_mm[2]}}});
    n.last_thresholds_mm = n.thresholds_mm;
  }
  if (n.not_tracking != n.last_banner) {
    if (n.not_tracking.empty()) nav_event("banner_cleared", {{"was", n.last_banner}});
    else nav_event("banner_shown", {{"banner", "NOT TRACKING"}, {"reason", n.not_tracking}});
    n.last_banner = n.not_tracking;
  }
}

void Session::nav_use_current_plan() {
  if (!state_.plan.result) {
    state_.nav.message = "No plan in Plan mode: make or load one first, or load a navigation-plan.json.";
    return;
  }
  try {
    nav_set_plan(plan::navigation_plan_of(*state_.plan.result), "the current plan");
  } catch (const std::exception& e) {
    state_.nav.message = std::string("Plan not used: ").append(e.what());
  }
}

void Session::nav_load_plan(const std::string& path) {
  try {
    nav_set_plan(plan::read_navigation_plan(path), path);
  } catch (const std::exception& e) {
    state_.nav.message = std::string("Plan not loaded: ").append(e.what());
  }
}

void Session::nav_set_plan(plan::NavigationPlan p, const std::string& from) {
  NavState& n = state_.nav;
  // Keep the tracked segment the operator chose, when the new plan has it.
  const std::string keep = n.guidance.segment();
  const std::string segment = p.find_segment(keep) ? keep : "";
  n.guidance.set_plan(std::move(p), segment);
  n.plan_from = from;
  n.message = n.guidance.segment().empty() ? "Plan: " + from + ": choose the tracked segment."
                                           : "Plan: " + from + ", tracked segment " + n.guidance.segment() + ".";
}

void Session::nav_select_segment(const std::string& segment) {
  try {
    state_.nav.guidance.select_segment(segment);
  } catch (const std::exception& e) {
    state_.nav.message = std::string("Segment not tracked: ").append(e.what());
  }
}

void Session::nav_load_registration(const std::string& path) {
  try {
    nav_set_registration(nav::read_registration_result(path), path);
  } catch (const std::exception& e) {
    state_.nav.message = std::string("Registration not loaded: ").append(e.what());
  }
}

void Session::nav_set_registration(nav::RegistrationResult r, const std::string& from) {
  NavState& n = state_.nav;
  n.confirm_intermediate = false;
  n.guidance.set_registration(std::move(r), from);
  for (const nav::GuidanceEvent& e : n.guidance.take_events()) nav_take_event(e);
  n.message = "Registration loaded. Next: " + n.guidance.next_step() + ".";
}

bool Session::nav_register_body(const std::string& body_path, const std::string& ct_path) {
  NavState& n = state_.nav;
  try {
    const nav::RegistrationBody body = nav::read_registration_body(body_path);
    const std::vector<nav::NamedPoint> ct = nav::read_points_csv(ct_path);
    std::vector<nav::NamedPoint> moving;
    for (const nav::BodyFiducial& f : body.fiducials) moving.push_back({f.name, f.p_marker_mm});
    try {
      n.guidance.register_named_points(ct, moving, true, body.marker_tool, std::string(body_path).append(" + ").append(ct_path), "", ct_path);
    } catch (const ArgumentError& e) {
      throw IoError(body_path, e.what());
    }
    for (const nav::GuidanceEvent& e : n.guidance.take_events()) nav_take_event(e);
    n.confirm_intermediate = false;
    n.message = "Registration made. Next: " + n.guidance.next_step() + ".";
    return true;
  } catch (const std::exception& e) {
    n.message = std::string("Registration not made: ").append(e.what());
    return false;
  }
}

bool Session::nav_collect_start() {
  NavState& n = state_.nav;
  try {
    n.guidance.start_collection(nav::read_probe_tip(n.tip_path), nav::read_points_csv(n.ct_fiducials_path));
    const nav::ProbeCollection& c = *n.guidance.collection();
    n.message = std::string("Collecting ").append(std::to_string(c.ct.size())).append(" fiducials with '").append(c.probe_tool)
                    .append(c.reference_tool.empty() ? "' in the tracker frame" : std::string("' relative to '").append(c.reference_tool).append("'"));
    return true;
  } catch (const std::exception& e) {
    n.message = std::string("Collection not started: ").append(e.what());
    return false;
  }
}

bool Session::nav_collect_record() {
  NavState& n = state_.nav;
  const auto hold = n.guidance.hold();
  if (hold && hold->kind == nav::HoldKind::Fiducial) {  // a second touch cancels
    n.guidance.cancel_hold();
    n.message = "Recording cancelled.";
    return false;
  }
  std::string why;
  n.hold_note = {nav::HoldKind::Fiducial, "", false};
  if (!n.guidance.record_next_fiducial(nav_now_ns(), &why)) {
    n.message = "Not recording: " + why + ".";
    n.hold_note.text = n.message;
    return false;
  }
  if (const auto h = n.guidance.hold()) n.message = "Recording " + h->what + ": hold the probe tip still in the divot.";
  for (const nav::GuidanceEvent& e : n.guidance.take_events()) nav_take_event(e);  // window 0: done at once
  return true;
}

void Session::nav_collect_toggle_exclude(int index) {
  NavState& n = state_.nav;
  const auto& c = n.guidance.collection();
  if (!c || index < 0 || size_t(index) >= c->ct.size()) return;
  const std::string name = c->ct[size_t(index)].name;
  const bool was = c->excluded == name;
  n.guidance.toggle_exclude(size_t(index));
  nav_event(was ? "fiducial_included" : "fiducial_excluded", {{"name", name}});
}

bool Session::nav_collect_accept() {
  NavState& n = state_.nav;
  std::string why;
  if (!n.guidance.accept_collection(&why)) {
    n.message = "Not accepted: " + why + ".";
    return false;
  }
  for (const nav::GuidanceEvent& e : n.guidance.take_events()) nav_take_event(e);
  n.confirm_intermediate = false;
  n.message = "Registration accepted. Next: " + n.guidance.next_step() + ".";
  return true;
}

void Session::nav_collect_redo() {
  state_.nav.guidance.redo_collection();
  nav_event("collection_redo");
  state_.nav.message = "Collection cleared: record the fiducials again.";
}

namespace {
// Starts capture `kind` now: the message says to hold still, or why not (beside the button too).
bool request_capture(NavState& n, nav::HoldKind kind, std::int64_t now, const char* hold_text) {
  std::string why;
  n.hold_note = {kind, "", false};
  if (!n.guidance.request_capture(kind, now, &why)) {
    n.message = "Not captured: " + why + ".";
    n.hold_note.text = n.message;
    return false;
  }
  n.message = hold_text;
  return true;
}
}  // namespace

bool Session::nav_capture_registration() {
  const bool ok = request_capture(state_.nav, nav::HoldKind::RegistrationPose, nav_now_ns(),
                                  "Hold still: capturing the registration pose (head reference and registration marker).");
  for (const nav::GuidanceEvent& e : state_.nav.guidance.take_events()) nav_take_event(e);
  return ok;
}

bool Session::nav_capture_maxilla() {
  state_.nav.confirm_intermediate = false;
  const bool ok = request_capture(state_.nav, nav::HoldKind::InitialMaxilla, nav_now_ns(),
                                  "Hold still: capturing the initial maxilla (head reference and maxilla marker).");
  for (const nav::GuidanceEvent& e : state_.nav.guidance.take_events()) nav_take_event(e);
  return ok;
}

bool Session::nav_measure() {
  NavState& n = state_.nav;
  std::string why;
  n.hold_note = {nav::HoldKind::Measure, "", false};
  if (!n.guidance.request_measure(nav_now_ns(), &why)) {
    n.message = "Not measured: " + why + ".";
    n.hold_note.text = n.message;
    return false;
  }
  n.message = "Hold still: measuring.";
  for (const nav::GuidanceEvent& e : n.guidance.take_events()) nav_take_event(e);
  return true;
}

void Session::nav_set_hold_window(double seconds) {
  try {
    state_.nav.guidance.set_hold_window_ns(static_cast<std::int64_t>(std::llround(seconds * 1e9)));
  } catch (const std::exception& e) {
    state_.nav.message = e.what();
  }
}

const char* const kToolModelFiles[nav::kRoleCount] = {"head_reference.glb", "maxilla_marker.glb", "probe.glb",
                                                           "registration_body.glb"};

void Session::nav_load_tool_models() {
  if (nav_tools_loaded_) return;
  nav_tools_loaded_ = true;
  const char* env = std::getenv("OG_TOOL_MODELS_DIR");
  const std::string dir = env && *env ? std::string(env) : std::string(OG_ASSET_DIR).append("/tools");
  std::string missing;
  for (size_t i = 0; i < nav::kRoleCount; ++i) {
    const std::string path = dir + "/" + kToolModelFiles[i];
    try {
      nav_tool_gpu_[i] = renderer_.upload(read_glb(path));
    } catch (const std::exception& e) {
      missing.append(missing.empty() ? "" : "; ").append(e.what());
    }
  }
  if (!missing.empty()) state_.nav.message = "Tool models not loaded: " + missing;
}

}  // namespace og::app
