// Navigate mode, the session side: the tracker source, the per-tool table and roles, the plan, the
// registration, the two capture touches (eq. 12-14) and the live evaluation (eq. 15). Every number
// is computed by og_navigation (TransformChain, relative_pose, ct_from_registration_marker).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "engine/error.h"
#include "engine/file_io.h"
#include "engine/mesh_io.h"
#include "navigation/ndi_device.h"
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

// A 4x4 matrix given as 4 rows of 4 finite numbers.
Eigen::Isometry3d matrix_of(const nlohmann::json& j, const std::string& path, const char* key) {
  if (!j.is_array() || j.size() != 4) throw IoError(path, std::string(key).append(": expected 4 rows of 4 numbers"));
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    const auto& row = j[size_t(r)];
    if (!row.is_array() || row.size() != 4) throw IoError(path, std::string(key).append(": expected 4 rows of 4 numbers"));
    for (int c = 0; c < 4; ++c) {
      if (!row[size_t(c)].is_number()) throw IoError(path, std::string(key).append(": not a number"));
      m(r, c) = row[size_t(c)].get<double>();
      if (!std::isfinite(m(r, c))) throw IoError(path, std::string(key).append(": not finite"));
    }
  }
  Eigen::Isometry3d T;
  T.matrix() = m;
  return T;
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

std::int64_t Session::nav_now_ns() const {
  return state_.nav.clock_override_ns ? *state_.nav.clock_override_ns : nav::host_now_ns();
}

void Session::nav_connect() {
  NavState& n = state_.nav;
  nav_disconnect();
  try {
    const nav::SourceSpec spec = nav::parse_source_spec(n.source_text);
    nav_source_ = open_nav_source(spec, split_names(n.tool_names_text));
    nav_source_->start();
    n.source_description = nav_source_->description();
    n.source_state = nav_source_->state();
    n.injected = false;
    n.message = "Connecting to " + n.source_description;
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
  state_.nav.latest.update(sample);
  update_rate(state_.nav, sample);
}

void Session::nav_update() {
  NavState& n = state_.nav;
  if (nav_source_) {
    nav::TrackerSample s;
    while (nav_source_->samples().try_pop(s)) {
      n.latest.update(s);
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
    const nlohmann::json j = nlohmann::json::parse(read_whole_file(path), nullptr, true);
    std::optional<Eigen::Isometry3d> T_ct_tracker, T_ct_maxR;
    if (j.contains("T_ct_tracker")) T_ct_tracker = matrix_of(j["T_ct_tracker"], path, "T_ct_tracker");
    if (j.contains("T_ct_maxR")) T_ct_maxR = matrix_of(j["T_ct_maxR"], path, "T_ct_maxR");
    if (!T_ct_tracker && !T_ct_maxR) throw IoError(path, "neither T_ct_tracker nor T_ct_maxR is there");
    std::optional<double> fre;
    if (j.contains("fre_rms_mm") && j["fre_rms_mm"].is_number()) fre = j["fre_rms_mm"].get<double>();
    std::vector<std::pair<std::string, double>> residuals;
    if (j.contains("residuals") && j["residuals"].is_array())
      for (const auto& r : j["residuals"])
        if (r.is_object() && r.contains("name") && r.contains("residual_mm") && r["residual_mm"].is_number())
          residuals.emplace_back(r["name"].get<std::string>(), r["residual_mm"].get<double>());
    nav_set_registration(T_ct_tracker, T_ct_maxR, fre, std::move(residuals), path);
  } catch (const nlohmann::json::exception& e) {
    state_.nav.message = std::string("Registration not loaded: ").append(path).append(": ").append(e.what());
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
