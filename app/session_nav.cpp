// Navigate mode, the session side: the tracker source, the per-tool table and roles, the plan, the
// registration, the two capture touches (eq. 12-14) and the live evaluation (eq. 15). Every number
// is computed by og_navigation (TransformChain, relative_pose, ct_from_registration_marker).
#include <algorithm>
#include <cctype>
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
#include "navigation/ndi_device.h"
#include "navigation/registration.h"
#include "navigation/registration_body.h"
#include "planning/plan_export.h"
#include "session.h"

namespace og::app {
namespace {

constexpr std::int64_t kMaxAgeNs = nav::ChainOptions{}.max_age_ns;

// The source a spec names. (navigation's open_source is being written; until it is, the NDI
// kinds are built here, behind this one function.)
std::unique_ptr<nav::TrackerSource> open_nav_source(const nav::SourceSpec& spec, const std::vector<std::string>& tools) {
  nav::SourceOptions options;
  options.tool_names = tools;
  return nav::open_source(spec, options);
}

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

// A tool's sample usable for a capture: seen, tracked, not older (or newer) than the chain's limit.
std::optional<Eigen::Isometry3d> fresh_pose(const NavState& n, const std::string& tool, std::int64_t now_ns,
                                            const char* role, std::string& why) {
  if (tool.empty()) {
    why = std::string(role).append(": no tool assigned");
    return std::nullopt;
  }
  const auto r = n.latest.find(tool, now_ns);
  if (!r) {
    why = std::string(role).append(" '").append(tool).append("': not seen");
    return std::nullopt;
  }
  const nav::PoseSample p = nav::pose_sample(r->sample);
  if (p.status != nav::ToolStatus::Ok && p.status != nav::ToolStatus::PartiallyOutOfVolume) {
    why = std::string(role).append(" '").append(tool).append("': not visible");
    return std::nullopt;
  }
  if (std::llabs(r->age_ns) > kMaxAgeNs) {
    why = std::string(role).append(" '").append(tool).append("': sample too old");
    return std::nullopt;
  }
  return p.T_tracker_tool;
}

void update_rate(NavState& n, const nav::TrackerSample& s) {
  const std::string name(s.name());
  auto it = n.rate_window.find(name);
  if (it == n.rate_window.end() || s.device_frame < it->second.first || s.host_time_ns < it->second.second) {
    n.rate_window[name] = {s.device_frame, s.host_time_ns};
    return;
  }
  const std::int64_t dt = s.host_time_ns - it->second.second;
  if (dt >= 500'000'000) {
    n.rate_hz[name] = double(s.device_frame - it->second.first) * 1e9 / double(dt);
    it->second = {s.device_frame, s.host_time_ns};
  }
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
    const nlohmann::json j = nlohmann::json::parse(read_whole_file(path));
    if (!j.is_object()) throw IoError(path, "expected a JSON object");
    for (const char* key : {"source", "tools"})
      if (j.contains(key) && !j[key].is_string()) throw IoError(path, std::string(key).append(": expected a string"));
    if (j.contains("source")) n.source_text = j["source"].get<std::string>();
    if (j.contains("tools")) n.tool_names_text = j["tools"].get<std::string>();
  } catch (const nlohmann::json::exception& e) {
    n.message = std::string("Settings ignored: ").append(path).append(": not JSON (").append(e.what()).append(")");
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
    const nlohmann::json j = {{"source", n.source_text}, {"tools", n.tool_names_text}};
    write_file_atomic(n.settings_path, j.dump(2).append("\n"));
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
    const std::string description = n.source_description.empty() ? std::string(n.injected ? "test samples" : "none") : n.source_description;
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
    nav_source_ = open_nav_source(spec, split_names(n.tool_names_text));
    nav_source_->start();
    n.source_description = nav_source_->description();
    n.source_state = nav_source_->state();
    n.injected = false;
    n.message = "Connecting to " + n.source_description;
    nav_event("connect", {{"source", n.source_description}});
  } catch (const std::exception& e) {
    nav_source_.reset();
    n.message = std::string("Not connected: ").append(e.what());
  }
}

void Session::nav_disconnect() {
  NavState& n = state_.nav;
  if (nav_source_) {
    nav_source_->stop();
    nav_source_.reset();
    n.message = "Disconnected from " + n.source_description;
    nav_event("disconnect", {{"source", n.source_description}});
  }
  n.source_description.clear();
  n.source_state = nav::SourceState::Idle;
  n.source_error.clear();
  // No sample of the old session may look current.
  n.latest.clear();
  n.rate_window.clear();
  n.rate_hz.clear();
  n.tools.clear();
}

void Session::nav_inject(const nav::TrackerSample& sample) {
  state_.nav.injected = true;
  nav_record(sample);
  state_.nav.latest.update(sample);
  nav_collect_sample(sample);
  update_rate(state_.nav, sample);
}

void Session::nav_update() {
  NavState& n = state_.nav;
  if (nav_source_) {
    nav::TrackerSample s;
    while (nav_source_->samples().try_pop(s)) {
      nav_record(s);
      n.latest.update(s);
      nav_collect_sample(s);
      update_rate(n, s);
    }
    n.source_state = nav_source_->state();
    n.source_error = nav_source_->last_error();
  }
  const std::int64_t now = nav_now_ns();
  n.tools.clear();
  for (const nav::ToolReading& r : n.latest.all(now)) {
    NavToolRow row;
    row.name = std::string(r.sample.name());
    row.status = r.sample.status;
    const auto it = n.rate_hz.find(row.name);
    row.rate_hz = it == n.rate_hz.end() ? 0.0 : it->second;
    row.age_ms = double(r.age_ns) * 1e-6;
    row.stale = std::llabs(r.age_ns) > kMaxAgeNs;
    n.tools.push_back(std::move(row));
  }
  // Roles: a role nobody assigned takes the first seen tool whose name says what it is.
  static const char* const kKeys[NavState::kRoleCount][3] = {
      {"head", "ref", "skull"}, {"max", "splint", "maxilla"}, {"probe", "pointer", "stylus"}, {"reg", "body", "fiducial"}};
  for (int role = 0; role < NavState::kRoleCount; ++role) {
    std::string& assigned = n.roles[size_t(role)];
    if (!assigned.empty()) continue;
    for (const NavToolRow& t : n.tools) {
      if (std::find(n.roles.begin(), n.roles.end(), t.name) != n.roles.end()) continue;
      std::string lower = t.name;
      std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return char(std::tolower(c)); });
      if (std::any_of(std::begin(kKeys[role]), std::end(kKeys[role]), [&](const char* k) { return lower.find(k) != std::string::npos; })) {
        assigned = t.name;
        break;
      }
    }
  }
  // Events (when recording): contact with the source, threshold edits, the banner (on exit).
  const bool tracking = nav_source_ && n.source_state == nav::SourceState::Tracking;
  if (nav_source_ && tracking != n.last_tracking) {
    nlohmann::json d = {{"state", nav::state_name(n.source_state)}};
    if (!n.source_error.empty()) d["error"] = n.source_error;
    nav_event(tracking ? "contact" : "lost_contact", d);
  }
  n.last_tracking = tracking;
  if (n.thresholds_mm != n.last_thresholds_mm) {
    nav_event("thresholds", {{"thresholds_mm", {n.thresholds_mm[0], n.thresholds_mm[1], n.thresholds_mm[2]}}});
    n.last_thresholds_mm = n.thresholds_mm;
  }
  struct BannerEvents {
    Session& s;
    ~BannerEvents() {
      NavState& st = s.state_.nav;
      if (st.not_tracking == st.last_banner) return;
      if (st.not_tracking.empty()) s.nav_event("banner_cleared", {{"was", st.last_banner}});
      else s.nav_event("banner_shown", {{"banner", "NOT TRACKING"}, {"reason", st.not_tracking}});
      st.last_banner = st.not_tracking;
    }
  } banner_events{*this};
  // Guidance.
  n.result = {};
  n.latency_ns.reset();
  n.not_tracking.clear();
  if (!n.chain) return;
  if (!n.injected && !nav_source_) {
    n.not_tracking = "no tracker connected";
    return;
  }
  if (nav_source_ && n.source_state != nav::SourceState::Tracking) {
    n.not_tracking = std::string("lost connection (").append(nav::state_name(n.source_state)).append(")");
    if (!n.source_error.empty()) n.not_tracking.append(": ").append(n.source_error);
    return;
  }
  auto pose_of = [&](const std::string& tool) -> std::optional<nav::PoseSample> {
    if (tool.empty()) return std::nullopt;
    const auto r = n.latest.find(tool, now);
    if (!r) return std::nullopt;
    return nav::pose_sample(r->sample);
  };
  const auto head = pose_of(n.roles[NavState::kHead]), maxilla = pose_of(n.roles[NavState::kMaxilla]);
  n.result = n.chain->evaluate(head, maxilla, now);
  if (!n.result.valid()) {
    n.not_tracking = n.result.reason;
    return;
  }
  n.latency_ns = now - std::min(head->host_time_ns, maxilla->host_time_ns);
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
  if (!p.find_segment(n.segment) && !p.segments.empty()) n.segment = p.find_segment("maxilla") ? "maxilla" : p.segments.front().name;
  n.plan = std::move(p);
  n.plan_from = from;
  n.message = "Plan: " + from + ", tracked segment " + n.segment;
  nav_rebuild_chain();
}

void Session::nav_rebuild_chain() {
  NavState& n = state_.nav;
  n.chain.reset();
  if (!n.plan || !n.calibration || !n.maxilla_captured) return;
  try {
    n.chain.emplace(*n.calibration, *n.plan, n.segment);
  } catch (const std::exception& e) {
    n.message = std::string("Guidance not started: ").append(e.what());
  }
}

void Session::nav_load_registration(const std::string& path) {
  try {
    const nav::RegistrationResult r = nav::read_registration_result(path);
    std::vector<std::pair<std::string, double>> residuals;
    for (const nav::RegistrationResidual& e : r.residuals) residuals.emplace_back(e.name, e.residual_mm);
    nav_set_registration(r.T_ct_tracker, r.T_ct_maxR, r.fre_rms_mm, std::move(residuals), path);
  } catch (const std::exception& e) {
    state_.nav.message = std::string("Registration not loaded: ").append(e.what());
  }
}

void Session::nav_set_registration(std::optional<Eigen::Isometry3d> T_ct_tracker, std::optional<Eigen::Isometry3d> T_ct_maxR,
                                   std::optional<double> fre_mm, std::vector<std::pair<std::string, double>> residuals_mm,
                                   const std::string& from) {
  NavState& n = state_.nav;
  n.T_ct_tracker = T_ct_tracker;
  n.T_ct_maxR_loaded = T_ct_maxR;
  n.fre_mm = fre_mm;
  n.residuals_mm = std::move(residuals_mm);
  n.registration_from = from;
  n.calibration.reset();
  n.maxilla_captured = false;
  n.confirm_intermediate = false;
  n.chain.reset();
  n.message = "Registration loaded. Next: capture the registration pose (registration splint on).";
  nlohmann::json d = {{"from", from}, {"kind", T_ct_maxR ? "T_ct_maxR" : "T_ct_tracker"}};
  if (fre_mm) d["fre_rms_mm"] = *fre_mm;
  nav_event("registration_accepted", d);
}

bool Session::nav_register_body(const std::string& body_path, const std::string& ct_path) {
  NavState& n = state_.nav;
  try {
    const nav::RegistrationBody body = nav::read_registration_body(body_path);
    const std::vector<nav::NamedPoint> ct = nav::read_points_csv(ct_path);
    std::vector<Eigen::Vector3d> fixed_ct, moving_marker;
    std::string missing;
    for (const nav::NamedPoint& p : ct) {
      const auto it = std::find_if(body.fiducials.begin(), body.fiducials.end(), [&](const nav::BodyFiducial& f) { return f.name == p.name; });
      if (it == body.fiducials.end()) {
        missing.append(missing.empty() ? "" : ", ").append(p.name);
        continue;
      }
      fixed_ct.push_back(p.p_mm);
      moving_marker.push_back(it->p_marker_mm);
    }
    if (!missing.empty()) throw IoError(body_path, std::string("fiducials: no ").append(missing).append(" (named in ").append(ct_path).append(")"));
    nav::Registration reg;
    try {
      reg = nav::register_points(fixed_ct, moving_marker);
    } catch (const ArgumentError& e) {
      throw IoError(ct_path, e.what());
    }
    std::vector<std::pair<std::string, double>> residuals;
    for (size_t i = 0; i < ct.size(); ++i) residuals.emplace_back(ct[i].name, reg.residual_mm[i]);
    nav_set_registration(std::nullopt, reg.T_ct_tracker, reg.fre_rms_mm, std::move(residuals),
                         std::string(body_path).append(" + ").append(ct_path));
    if (!body.marker_tool.empty()) n.roles[NavState::kRegBody] = body.marker_tool;
    return true;
  } catch (const std::exception& e) {
    n.message = std::string("Registration not made: ").append(e.what());
    return false;
  }
}

bool Session::nav_collect_start() {
  NavState& n = state_.nav;
  NavCollect& c = n.collect;
  try {
    const nav::ProbeTip tip = nav::read_probe_tip(c.tip_path);
    const std::vector<nav::NamedPoint> ct = nav::read_points_csv(n.ct_fiducials_path);
    if (ct.size() < 3) throw IoError(n.ct_fiducials_path, "needs at least 3 fiducials");
    const std::string keep_tip = c.tip_path;
    const double keep_average = c.average_s;
    c = NavCollect{};
    c.tip_path = keep_tip;
    c.average_s = keep_average;
    c.tip_probe_mm = tip.tip_probe_mm;
    for (const nav::NamedPoint& p : ct) {
      c.names.push_back(p.name);
      c.ct_mm.push_back(p.p_mm);
    }
    c.p_mm.assign(ct.size(), std::nullopt);
    c.frames.assign(ct.size(), 0);
    c.residual_mm.assign(ct.size(), std::nullopt);
    c.reference = n.roles[NavState::kRegBody];
    if (n.roles[NavState::kProbe].empty()) n.roles[NavState::kProbe] = tip.tool;
    c.active = true;
    n.message = std::string("Collecting ").append(std::to_string(ct.size())).append(" fiducials with '").append(n.roles[NavState::kProbe])
                    .append(c.reference.empty() ? "' in the tracker frame" : std::string("' relative to '").append(c.reference).append("'"));
    return true;
  } catch (const std::exception& e) {
    c.active = false;
    n.message = std::string("Collection not started: ").append(e.what());
    return false;
  }
}

bool Session::nav_collect_record() {
  NavState& n = state_.nav;
  NavCollect& c = n.collect;
  if (!c.active) {
    n.message = "Start the collection first.";
    return false;
  }
  if (c.recording >= 0) {  // a second touch cancels
    c.recording = -1;
    c.acc.clear();
    n.message = "Recording cancelled.";
    return false;
  }
  int next = -1;
  for (size_t i = 0; i < c.p_mm.size() && next < 0; ++i)
    if (!c.p_mm[i]) next = int(i);
  if (next < 0) {
    n.message = "All fiducials are recorded: accept or redo.";
    return false;
  }
  c.recording = next;
  c.acc.clear();
  c.first_ns = c.last_frame_ns = 0;
  n.message = "Recording " + c.names[size_t(next)] + ": hold the probe tip in the divot.";
  return true;
}

void Session::nav_collect_sample(const nav::TrackerSample& s) {
  NavState& n = state_.nav;
  NavCollect& c = n.collect;
  if (!c.active || c.recording < 0 || s.name() != n.roles[NavState::kProbe]) return;
  auto usable = [](const nav::TrackerSample& t) {
    return t.status == nav::ToolStatus::Ok || t.status == nav::ToolStatus::PartiallyOutOfVolume;
  };
  if (!usable(s)) return;
  Eigen::Isometry3d T_ref_tracker = Eigen::Isometry3d::Identity();
  if (!c.reference.empty()) {
    // The marker's sample of the same instant (same device frame, else within 20 ms).
    const auto r = n.latest.find(c.reference, s.host_time_ns);
    if (!r || !usable(r->sample)) return;
    const bool same = s.device_frame != 0 && r->sample.device_frame != 0 ? r->sample.device_frame == s.device_frame
                                                                          : std::llabs(r->age_ns) <= 20'000'000;
    if (!same) return;
    Eigen::Isometry3d T_tracker_ref;
    T_tracker_ref.matrix() = r->sample.T_tracker_tool_matrix();
    T_ref_tracker = T_tracker_ref.inverse();
  }
  Eigen::Isometry3d T_tracker_probe;
  T_tracker_probe.matrix() = s.T_tracker_tool_matrix();
  if (c.acc.empty()) c.first_ns = s.host_time_ns;
  c.last_frame_ns = s.host_time_ns;
  c.acc.push_back(T_ref_tracker * T_tracker_probe * c.tip_probe_mm);
  if (double(c.last_frame_ns - c.first_ns) * 1e-9 < c.average_s) return;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : c.acc) mean += p;
  mean /= double(c.acc.size());
  const size_t i = size_t(c.recording);
  c.p_mm[i] = mean;
  c.frames[i] = c.acc.size();
  c.recording = -1;
  c.acc.clear();
  n.message = std::string("Recorded ").append(c.names[i]).append(" (").append(std::to_string(c.frames[i])).append(" frames)");
  nav_event("fiducial_recorded", {{"name", c.names[i]}, {"frames", c.frames[i]}, {"p_mm", {mean.x(), mean.y(), mean.z()}}});
  nav_collect_fit();
}

void Session::nav_collect_fit() {
  NavState& n = state_.nav;
  NavCollect& c = n.collect;
  c.fre_mm.reset();
  c.T_ct_ref.reset();
  c.tre_mm.clear();
  c.residual_mm.assign(c.names.size(), std::nullopt);
  std::vector<size_t> idx;
  std::vector<Eigen::Vector3d> fixed, moving, used_ct;
  size_t excluded = nav::Registration::npos;
  for (size_t i = 0; i < c.p_mm.size(); ++i) {
    if (!c.p_mm[i]) continue;
    if (int(i) == c.excluded) excluded = idx.size();
    else used_ct.push_back(c.ct_mm[i]);
    idx.push_back(i);
    fixed.push_back(c.ct_mm[i]);
    moving.push_back(*c.p_mm[i]);
  }
  if (used_ct.size() < 3) return;
  try {
    const nav::Registration reg = excluded == nav::Registration::npos ? nav::register_points(fixed, moving)
                                                                      : nav::register_points_excluding(fixed, moving, excluded);
    c.fre_mm = reg.fre_rms_mm;
    c.T_ct_ref = reg.T_ct_tracker;
    for (size_t k = 0; k < idx.size(); ++k) c.residual_mm[idx[k]] = reg.residual_mm[k];
    // FLE from FRE (Fitzpatrick: <FRE^2> = (1 - 2/N) FLE^2), as `orthoguide register` does.
    const double N = double(used_ct.size());
    const double fle = reg.fre_rms_mm * std::sqrt(N / (N - 2.0));
    if (n.plan)
      for (const auto& p : n.plan->points) c.tre_mm.emplace_back(p.name, nav::predicted_tre_mm(used_ct, fle, p.initial_ct_mm));
  } catch (const std::exception& e) {
    n.message = std::string("No fit yet: ").append(e.what());
  }
}

void Session::nav_collect_toggle_exclude(int index) {
  NavCollect& c = state_.nav.collect;
  if (index < 0 || size_t(index) >= c.names.size()) return;
  c.excluded = c.excluded == index ? -1 : index;
  nav_event(c.excluded == index ? "fiducial_excluded" : "fiducial_included", {{"name", c.names[size_t(index)]}});
  nav_collect_fit();
}

bool Session::nav_collect_accept() {
  NavState& n = state_.nav;
  NavCollect& c = n.collect;
  if (!c.active || !c.T_ct_ref || !c.fre_mm) {
    n.message = "Record at least 3 fiducials first.";
    return false;
  }
  std::vector<std::pair<std::string, double>> residuals;
  for (size_t i = 0; i < c.names.size(); ++i)
    if (c.residual_mm[i]) residuals.emplace_back(c.names[i] + (int(i) == c.excluded ? " (excluded)" : ""), *c.residual_mm[i]);
  const std::string from = std::string("probe collection (").append(c.reference.empty() ? "tracker frame" : c.reference).append(")");
  const bool body = !c.reference.empty();
  const Eigen::Isometry3d T = *c.T_ct_ref;
  const double fre = *c.fre_mm;
  c.active = false;
  nav_set_registration(body ? std::nullopt : std::optional<Eigen::Isometry3d>(T), body ? std::optional<Eigen::Isometry3d>(T) : std::nullopt,
                       fre, std::move(residuals), from);
  return true;
}

void Session::nav_collect_redo() {
  NavCollect& c = state_.nav.collect;
  c.p_mm.assign(c.names.size(), std::nullopt);
  c.frames.assign(c.names.size(), 0);
  c.residual_mm.assign(c.names.size(), std::nullopt);
  c.excluded = c.recording = -1;
  c.acc.clear();
  c.fre_mm.reset();
  c.T_ct_ref.reset();
  c.tre_mm.clear();
  nav_event("collection_redo");
  state_.nav.message = "Collection cleared: record the fiducials again.";
}

bool Session::nav_capture_registration() {
  NavState& n = state_.nav;
  if (!n.T_ct_tracker && !n.T_ct_maxR_loaded) {
    n.message = "Load a registration first.";
    return false;
  }
  const std::int64_t now = nav_now_ns();
  const std::string& reg_tool = n.roles[NavState::kRegBody].empty() ? n.roles[NavState::kMaxilla] : n.roles[NavState::kRegBody];
  std::string why;
  const auto head = fresh_pose(n, n.roles[NavState::kHead], now, "head reference", why);
  const auto maxR = head ? fresh_pose(n, reg_tool, now, "registration marker", why) : std::nullopt;
  if (!head || !maxR) {
    n.message = "Not captured: " + why;
    return false;
  }
  try {
    nav::ChainCalibration c;
    c.T_ct_maxR = n.T_ct_maxR_loaded ? *n.T_ct_maxR_loaded : nav::ct_from_registration_marker(*n.T_ct_tracker, *maxR);
    c.T_maxR_head = nav::relative_pose(*maxR, *head);
    n.calibration = c;
  } catch (const std::exception& e) {
    n.message = std::string("Not captured: ").append(e.what());
    return false;
  }
  n.maxilla_captured = false;
  n.chain.reset();
  n.message = "Registration pose captured. Next: mount the intermediate splint, capture the initial maxilla.";
  nav_event("capture_registration_pose", {{"head", n.roles[NavState::kHead]}, {"marker", reg_tool}});
  return true;
}

bool Session::nav_capture_maxilla() {
  NavState& n = state_.nav;
  n.confirm_intermediate = false;
  if (!n.calibration) {
    n.message = "Capture the registration pose first.";
    return false;
  }
  if (!n.plan) {
    n.message = "Choose the plan first.";
    return false;
  }
  const std::int64_t now = nav_now_ns();
  std::string why;
  const auto head = fresh_pose(n, n.roles[NavState::kHead], now, "head reference", why);
  const auto maxPi = head ? fresh_pose(n, n.roles[NavState::kMaxilla], now, "maxilla marker", why) : std::nullopt;
  if (!head || !maxPi) {
    n.message = "Not captured: " + why;
    return false;
  }
  n.calibration->T_head_maxPi = nav::relative_pose(*head, *maxPi);
  n.maxilla_captured = true;
  nav_rebuild_chain();
  if (!n.chain) {
    n.maxilla_captured = false;
    return false;
  }
  n.message = "Initial maxilla captured: guidance running.";
  if (n.record_on_guidance && n.recording_folder.empty() && !n.record_root.empty()) nav_start_recording();
  nav_event("capture_initial_maxilla", {{"head", n.roles[NavState::kHead]}, {"maxilla", n.roles[NavState::kMaxilla]}});
  return true;
}

const char* const kToolModelFiles[NavState::kRoleCount] = {"head_reference.glb", "maxilla_marker.glb", "probe.glb",
                                                           "registration_body.glb"};

void Session::nav_load_tool_models() {
  if (nav_tools_loaded_) return;
  nav_tools_loaded_ = true;
  const char* env = std::getenv("OG_TOOL_MODELS_DIR");
  const std::string dir = env && *env ? std::string(env) : std::string(OG_ASSET_DIR).append("/tools");
  std::string missing;
  for (int i = 0; i < NavState::kRoleCount; ++i) {
    const std::string path = dir + "/" + kToolModelFiles[i];
    try {
      nav_tool_gpu_[size_t(i)] = renderer_.upload(read_glb(path));
    } catch (const std::exception& e) {
      missing.append(missing.empty() ? "" : "; ").append(e.what());
    }
  }
  if (!missing.empty()) state_.nav.message = "Tool models not loaded: " + missing;
}

}  // namespace og::app
