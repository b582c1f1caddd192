// The guidance session (navigation/guidance_session.h): the navigation workflow, once.
#include "navigation/guidance_session.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

#include "engine/error.h"

namespace og::nav {
namespace {

/// Frames of each tool kept for a one-frame (window 0) capture.
constexpr std::size_t kRecentFrames = 16;

/// Points 100 mm from a marker's origin along its axes, and the origin: where a capture's stillness
/// is measured (a marker-to-landmark lever: the maxilla's landmarks are about that far from it).
const std::vector<Eigen::Vector3d>& lever_points() {
  static const std::vector<Eigen::Vector3d> p{{0, 0, 0},    {100, 0, 0}, {-100, 0, 0}, {0, 100, 0},
                                              {0, -100, 0}, {0, 0, 100}, {0, 0, -100}};
  return p;
}

Eigen::Isometry3d iso(const TrackerSample& s) {
  Eigen::Isometry3d T;
  T.matrix() = s.T_tracker_tool_matrix();
  return T;
}

std::string fixed(double v, int decimals) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

bool finite_pose(const TrackerSample& s) {
  for (double v : s.T_tracker_tool)
    if (!std::isfinite(v)) return false;
  return true;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return s;
}

}  // namespace

const char* role_name(Role role) noexcept {
  switch (role) {
    case Role::Head: return "head reference";
    case Role::Maxilla: return "maxilla marker";
    case Role::Probe: return "probe";
    case Role::RegistrationBody: return "registration body";
  }
  return "tool";
}

const char* hold_kind_name(HoldKind kind) noexcept {
  switch (kind) {
    case HoldKind::RegistrationPose: return "registration pose";
    case HoldKind::InitialMaxilla: return "initial maxilla";
    case HoldKind::BothCaptures: return "registration pose and initial maxilla";
    case HoldKind::Fiducial: return "fiducial";
    case HoldKind::Measure: return "measurement";
  }
  return "hold";
}

std::string source_state_text(SourceState state, bool any_sample) {
  if (state == SourceState::Tracking && !any_sample) return "connected, waiting for the first sample";
  return state_name(state);
}

int ProbeCollection::next() const {
  for (std::size_t i = 0; i < p_mm.size(); ++i)
    if (!p_mm[i]) return static_cast<int>(i);
  return -1;
}

std::size_t ProbeCollection::recorded() const {
  return static_cast<std::size_t>(std::count_if(p_mm.begin(), p_mm.end(), [](const auto& p) { return p.has_value(); }));
}

std::optional<double> ProbeCollection::residual_mm(std::size_t i) const {
  if (!fit || i >= ct.size() || !p_mm[i]) return std::nullopt;
  for (std::size_t k = 0; k < fit->names.size(); ++k)
    if (fit->names[k] == ct[i].name) return fit->fit.residual_mm[k];
  return std::nullopt;
}

/// A hold-still measurement in progress: the frames in which every needed tool was visible.
struct GuidanceSession::Hold {
  HoldKind kind = HoldKind::Measure;
  std::string what;                                  ///< "the registration pose", "fiducial F2"
  std::vector<std::string> tools;                    ///< needed tools (captures / measure: head, marker)
  std::vector<std::string> labels;                   ///< their roles, for messages
  std::int64_t started_ns = 0;
  std::vector<std::vector<Eigen::Isometry3d>> T_tracker_tool;  ///< per tool, per frame
  std::int64_t first_ns = 0, last_ns = 0;            ///< host times of the first and last frame
  std::uint64_t first_frame = 0, last_frame = 0;
  /// Per tool: its samples since the hold started, not yet part of a frame (the newest few: a
  /// tool whose samples arrive a frame or two after the others still pairs by frame number).
  std::vector<std::deque<TrackerSample>> received;
  int fiducial = -1;                                 ///< for Fiducial holds
  std::size_t unnumbered = 0;                        ///< samples without a device frame number (not usable)

  std::size_t frames() const { return T_tracker_tool.empty() ? 0 : T_tracker_tool.front().size(); }
  int index_of(std::string_view tool) const {
    for (std::size_t i = 0; i < tools.size(); ++i)
      if (tools[i] == tool) return static_cast<int>(i);
    return -1;
  }
  /// Adds one frame (every tool's sample of one device frame).
  void add(const std::vector<TrackerSample>& frame) {
    std::int64_t t = frame.front().host_time_ns;
    for (std::size_t i = 0; i < frame.size(); ++i) {
      T_tracker_tool[i].push_back(iso(frame[i]));
      t = std::max(t, frame[i].host_time_ns);
    }
    if (frames() == 1) {
      first_ns = t;
      first_frame = frame.front().device_frame;
    }
    last_ns = t;
    last_frame = frame.front().device_frame;
  }
};

GuidanceSession::GuidanceSession() : GuidanceSession(GuidanceOptions{}) {}
GuidanceSession::GuidanceSession(GuidanceOptions options) : options_(options) {
  if (options_.max_age_ns <= 0) throw ArgumentError("GuidanceSession: max_age_ns must be positive");
  set_hold_window_ns(options_.hold.window_ns);
}
// The source's destructor stops its thread (TrackerSource implementations do).
GuidanceSession::~GuidanceSession() = default;
GuidanceSession::GuidanceSession(GuidanceSession&&) noexcept = default;
GuidanceSession& GuidanceSession::operator=(GuidanceSession&&) noexcept = default;

void GuidanceSession::set_hold_window_ns(std::int64_t window_ns) {
  if (window_ns < 0) throw ArgumentError("the hold-still window must be >= 0 ms");
  options_.hold.window_ns = window_ns;
}

// ---- Samples ------------------------------------------------------------------------------------

void GuidanceSession::connect(std::unique_ptr<TrackerSource> source) {
  disconnect();
  source_ = std::move(source);
  if (source_) source_->start();
}

void GuidanceSession::disconnect() {
  if (source_) {
    source_->stop();
    source_.reset();
  }
  latest_.clear();
  recent_.clear();
  rate_window_.clear();
  rate_hz_.clear();
  if (hold_) refuse_hold("the tracker was disconnected", hold_->last_ns);
}

std::string GuidanceSession::source_state() const {
  return source_ ? source_state_text(source_->state(), any_sample()) : std::string();
}

std::size_t GuidanceSession::poll(std::int64_t now_ns, const std::function<void(const TrackerSample&)>& on_sample) {
  std::size_t kept = 0;
  if (source_) {
    TrackerSample s;
    while (source_->samples().try_pop(s)) {
      if (!ingest(s)) continue;
      ++kept;
      if (on_sample) on_sample(s);
    }
  }
  update(now_ns);
  return kept;
}

bool GuidanceSession::ingest(const TrackerSample& s) {
  const std::string name(s.name());
  if (s.device_frame != 0) {
    const auto held = latest_.find(name, s.host_time_ns);
    if (held && held->sample.device_frame == s.device_frame) {
      ++repeated_;
      return false;
    }
  }
  latest_.update(s);
  auto& recent = recent_[name];
  recent.push_back(s);
  if (recent.size() > kRecentFrames) recent.pop_front();
  // Frame rate: device frames per host second over windows of at least 0.5 s.
  auto it = rate_window_.find(name);
  if (it == rate_window_.end() || s.device_frame < it->second.first || s.host_time_ns < it->second.second) {
    rate_window_[name] = {s.device_frame, s.host_time_ns};
  } else if (const std::int64_t dt = s.host_time_ns - it->second.second; dt >= 500'000'000) {
    rate_hz_[name] = double(s.device_frame - it->second.first) * 1e9 / double(dt);
    it->second = {s.device_frame, s.host_time_ns};
  }
  ++ingested_;
  if (hold_ && hold_->index_of(name) >= 0) hold_frame(s);
  return true;
}

void GuidanceSession::update(std::int64_t now_ns) {
  if (!hold_) return;
  const std::int64_t limit = options_.hold.window_ns + options_.hold.give_up_margin_ns;
  if (now_ns - hold_->started_ns <= limit) return;
  if (hold_->frames() == 0 && hold_->unnumbered > 0) {
    refuse_hold(std::string("the source gives no device frame numbers: ").append(hold_->labels.front()).append(" and ")
                    .append(hold_->labels.back()).append(" cannot be paired in one instant"),
                now_ns);
    return;
  }
  std::string who;
  for (std::size_t i = 0; i < hold_->tools.size(); ++i)
    who.append(i ? " and " : "").append(hold_->labels[i]).append(" '").append(hold_->tools[i]).append("'");
  refuse_hold(std::string("only ")
                  .append(std::to_string(hold_->frames()))
                  .append(hold_->tools.size() > 1 ? " frames with every tool" : " frames")
                  .append(" in ")
                  .append(fixed(double(now_ns - hold_->started_ns) * 1e-9, 1))
                  .append(" s (")
                  .append(fixed(double(options_.hold.window_ns) * 1e-9, 2))
                  .append(" s needed): keep ")
                  .append(who)
                  .append(" in view"),
              now_ns);
}

std::optional<PoseSample> GuidanceSession::latest(std::string_view tool) const {
  if (tool.empty()) return std::nullopt;
  const auto r = latest_.find(tool, 0);
  if (!r) return std::nullopt;
  return pose_sample(r->sample);
}

std::optional<TrackerSample> GuidanceSession::latest_sample(std::string_view tool) const {
  if (tool.empty()) return std::nullopt;
  const auto r = latest_.find(tool, 0);
  if (!r) return std::nullopt;
  return r->sample;
}

std::optional<Eigen::Isometry3d> GuidanceSession::current_pose(std::string_view tool, std::int64_t now_ns, std::string* why) const {
  const auto p = latest(tool);
  const std::string problem = pose_problem(p, now_ns, options_.max_age_ns);
  if (problem.empty()) return p->T_tracker_tool;
  if (why) *why = std::string("'").append(tool).append("': ").append(problem);
  return std::nullopt;
}

std::vector<ToolRow> GuidanceSession::tools(std::int64_t now_ns) const {
  std::vector<ToolRow> rows;
  for (const ToolReading& r : latest_.all(now_ns)) {
    ToolRow row;
    row.name = std::string(r.sample.name());
    row.status = r.sample.status;
    const auto it = rate_hz_.find(row.name);
    row.rate_hz = it == rate_hz_.end() ? 0.0 : it->second;
    row.age_ms = double(r.age_ns) * 1e-6;
    row.problem = pose_problem(pose_sample(r.sample), now_ns, options_.max_age_ns);
    rows.push_back(std::move(row));
  }
  return rows;
}

// ---- Roles --------------------------------------------------------------------------------------

void GuidanceSession::set_role(Role role, std::string tool) { roles_[static_cast<std::size_t>(role)] = std::move(tool); }

void GuidanceSession::assign_roles_by_name() {
  static const char* const kKeys[kRoleCount][3] = {
      {"head", "ref", "skull"}, {"max", "splint", "maxilla"}, {"probe", "pointer", "stylus"}, {"reg", "body", "fiducial"}};
  const std::vector<ToolReading> seen = latest_.all(0);
  for (std::size_t role = 0; role < kRoleCount; ++role) {
    if (!roles_[role].empty()) continue;
    for (const ToolReading& t : seen) {
      const std::string name(t.sample.name());
      if (std::find(roles_.begin(), roles_.end(), name) != roles_.end()) continue;
      const std::string l = lower(name);
      if (std::any_of(std::begin(kKeys[role]), std::end(kKeys[role]), [&](const char* k) { return l.find(k) != std::string::npos; })) {
        roles_[role] = name;
        break;
      }
    }
  }
}

const std::string& GuidanceSession::registration_marker() const {
  return role(Role::RegistrationBody).empty() ? role(Role::Maxilla) : role(Role::RegistrationBody);
}

// ---- Plan ---------------------------------------------------------------------------------------

namespace {
std::vector<std::pair<std::string, double>> tre_at(const NamedRegistration& fit, const std::optional<plan::NavigationPlan>& p) {
  std::vector<std::pair<std::string, double>> out;
  if (!p) return out;
  for (const plan::PointOfInterest& poi : p->points) {
    try {
      out.emplace_back(poi.name, fit.predicted_tre_mm(poi.initial_ct_mm));
    } catch (const ArgumentError&) {  // collinear used fiducials cannot happen after a fit; keep going
    }
  }
  return out;
}
}  // namespace

void GuidanceSession::forget_case() {
  hold_.reset();
  plan_.reset();
  segment_.clear();
  registration_.reset();
  collection_.reset();
  calibration_.reset();
  initial_captured_ = false;
  chain_.reset();
  measurement_.reset();
}

void GuidanceSession::set_plan(plan::NavigationPlan p, const std::string& segment) {
  std::string chosen = segment;
  if (!chosen.empty() && !p.find_segment(chosen)) {
    std::string names;
    for (const auto& s : p.segments) names.append(names.empty() ? "" : ", ").append(s.name);
    throw ArgumentError(std::string("segment '").append(chosen).append("': the plan has no such segment (it has: ").append(names).append(")"));
  }
  if (chosen.empty()) {
    if (p.find_segment("maxilla")) chosen = "maxilla";
    else if (p.segments.size() == 1) chosen = p.segments.front().name;
  }
  plan_ = std::move(p);
  segment_ = chosen;
  if (registration_ && registration_->fit) registration_->predicted_tre_mm = tre_at(*registration_->fit, plan_);
  if (collection_) refit_collection();
  rebuild_chain();
}

void GuidanceSession::select_segment(const std::string& segment) {
  if (!plan_) throw ArgumentError("no plan: choose the plan first");
  if (!plan_->find_segment(segment)) throw ArgumentError(std::string("segment '").append(segment).append("': not in the plan"));
  segment_ = segment;
  rebuild_chain();
}

void GuidanceSession::rebuild_chain() {
  chain_.reset();
  measurement_.reset();
  if (!plan_ || segment_.empty() || !calibration_ || !initial_captured_) return;
  ChainOptions o;
  o.max_age_ns = options_.max_age_ns;
  chain_.emplace(*calibration_, *plan_, segment_, o);
}

// ---- Registration -------------------------------------------------------------------------------

void GuidanceSession::set_registration(RegistrationResult r, std::string from) {
  if (r.T_ct_tracker.has_value() == r.T_ct_maxR.has_value())
    throw ArgumentError("a registration has exactly one of T_ct_tracker and T_ct_maxR");
  RegistrationState st;
  st.result = std::move(r);
  st.from = std::move(from);
  registration_ = std::move(st);
  calibration_.reset();
  initial_captured_ = false;
  if (hold_ && hold_->kind != HoldKind::Fiducial) hold_.reset();
  rebuild_chain();
  GuidanceEvent e;
  e.kind = "registration";
  e.message = std::string("Registration from ").append(registration_->from).append(".");
  if (registration_->result.fre_rms_mm) e.sd_mm = *registration_->result.fre_rms_mm;
  emit(std::move(e));
}

const RegistrationState& GuidanceSession::register_named_points(const std::vector<NamedPoint>& fixed_ct,
                                                                const std::vector<NamedPoint>& moving, bool marker_frame,
                                                                const std::string& marker_tool, std::string from,
                                                                const std::string& exclude, const std::string& fixed_label) {
  NamedRegistration fit = register_named(fixed_ct, moving, exclude, fixed_label);
  set_registration(registration_result_of(fit, marker_frame, marker_tool), std::move(from));
  registration_->predicted_tre_mm = tre_at(fit, plan_);
  registration_->fit = std::move(fit);
  if (marker_frame && !marker_tool.empty()) set_role(Role::RegistrationBody, marker_tool);
  return *registration_;
}

std::vector<RegistrationTarget> GuidanceSession::predicted_tre_at(const std::vector<NamedPoint>& targets) const {
  if (!registration_ || !registration_->fit) throw ArgumentError("no registration made here to predict the TRE of");
  std::vector<RegistrationTarget> out;
  for (const NamedPoint& t : targets) {
    try {
      out.push_back({t.name, t.p_mm, registration_->fit->predicted_tre_mm(t.p_mm)});
    } catch (const ArgumentError& e) {
      throw ArgumentError(std::string("target '").append(t.name).append("': ").append(e.what()));
    }
  }
  return out;
}

// ---- Probe collection ---------------------------------------------------------------------------

void GuidanceSession::start_collection(const ProbeTip& tip, std::vector<NamedPoint> ct) {
  if (ct.size() < 3) throw ArgumentError(std::string("needs at least 3 CT fiducials, got ").append(std::to_string(ct.size())));
  for (std::size_t i = 0; i < ct.size(); ++i)
    for (std::size_t k = 0; k < i; ++k)
      if (ct[i].name == ct[k].name) throw ArgumentError(std::string("fiducial '").append(ct[i].name).append("' given twice"));
  if (role(Role::Probe).empty()) set_role(Role::Probe, tip.tool);
  if (role(Role::Probe).empty()) throw ArgumentError("no probe: assign the probe's tool");
  if (!tip.tip_probe_mm.allFinite()) throw ArgumentError("the probe tip is not finite");
  if (hold_ && hold_->kind == HoldKind::Fiducial) hold_.reset();
  ProbeCollection c;
  c.probe_tool = role(Role::Probe);
  c.reference_tool = role(Role::RegistrationBody) == c.probe_tool ? "" : role(Role::RegistrationBody);
  c.tip_probe_mm = tip.tip_probe_mm;
  c.ct = std::move(ct);
  c.p_mm.assign(c.ct.size(), std::nullopt);
  c.frames.assign(c.ct.size(), 0);
  c.sd_mm.assign(c.ct.size(), 0.0);
  collection_ = std::move(c);
}

bool GuidanceSession::record_next_fiducial(std::int64_t now_ns, std::string* why) {
  if (!collection_) {
    if (why) *why = "start the collection first";
    return false;
  }
  const int next = collection_->next();
  if (next < 0) {
    if (why) *why = "every fiducial is recorded: accept, or redo";
    return false;
  }
  std::vector<std::string> tools{collection_->probe_tool};
  if (!collection_->reference_tool.empty()) tools.push_back(collection_->reference_tool);
  if (!start_hold(HoldKind::Fiducial, tools, now_ns, why)) return false;
  if (hold_) {
    hold_->fiducial = next;
    hold_->what = "fiducial " + collection_->ct[static_cast<std::size_t>(next)].name;
  }
  return true;
}

void GuidanceSession::toggle_exclude(std::size_t index) {
  if (!collection_ || index >= collection_->ct.size()) return;
  const std::string& name = collection_->ct[index].name;
  collection_->excluded = collection_->excluded == name ? "" : name;
  refit_collection();
}

void GuidanceSession::redo_collection() {
  if (!collection_) return;
  ProbeCollection& c = *collection_;
  c.p_mm.assign(c.ct.size(), std::nullopt);
  c.frames.assign(c.ct.size(), 0);
  c.sd_mm.assign(c.ct.size(), 0.0);
  c.excluded.clear();
  if (hold_ && hold_->kind == HoldKind::Fiducial) hold_.reset();
  refit_collection();
}

void GuidanceSession::refit_collection() {
  ProbeCollection& c = *collection_;
  c.fit.reset();
  c.predicted_tre_mm.clear();
  c.fit_problem.clear();
  std::vector<NamedPoint> fixed, moving;
  bool excluded_recorded = false;
  std::size_t used = 0;
  for (std::size_t i = 0; i < c.ct.size(); ++i) {
    if (!c.p_mm[i]) continue;
    fixed.push_back(c.ct[i]);
    moving.push_back({c.ct[i].name, *c.p_mm[i]});
    if (c.ct[i].name == c.excluded) excluded_recorded = true;
    else ++used;
  }
  if (used < 3) return;
  try {
    c.fit = register_named(fixed, moving, excluded_recorded ? c.excluded : "");
    c.predicted_tre_mm = tre_at(*c.fit, plan_);
  } catch (const ArgumentError& e) {
    c.fit_problem = e.what();
  }
}

bool GuidanceSession::accept_collection(std::string* why) {
  if (!collection_ || !collection_->fit) {
    if (why) *why = "record at least 3 fiducials first";
    return false;
  }
  ProbeCollection c = std::move(*collection_);
  collection_.reset();
  const bool body = !c.reference_tool.empty();
  const std::string from =
      body ? std::string("probe collection (relative to '").append(c.reference_tool).append("')") : "probe collection (tracker frame)";
  set_registration(registration_result_of(*c.fit, body, c.reference_tool), from);
  registration_->predicted_tre_mm = c.predicted_tre_mm;
  registration_->fit = std::move(c.fit);
  return true;
}

void GuidanceSession::cancel_collection() {
  if (hold_ && hold_->kind == HoldKind::Fiducial) hold_.reset();
  collection_.reset();
}

// ---- Holds --------------------------------------------------------------------------------------

bool GuidanceSession::request_capture(HoldKind kind, std::int64_t now_ns, std::string* why) {
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  if (kind == HoldKind::Fiducial || kind == HoldKind::Measure) return fail("not a capture");
  if (!registration_) return fail("load or make the registration first");
  if (kind == HoldKind::InitialMaxilla && !calibration_) return fail("capture the registration pose first");
  if (role(Role::Head).empty()) return fail("no head reference assigned");
  if (role(Role::Maxilla).empty()) return fail("no maxilla marker assigned");
  if (kind == HoldKind::BothCaptures && registration_marker() != role(Role::Maxilla))
    return fail("one capture for both needs the registration marker to be the maxilla marker");
  const std::string& marker = kind == HoldKind::InitialMaxilla ? role(Role::Maxilla) : registration_marker();
  if (marker == role(Role::Head)) return fail("the head reference and the marker are the same tool '" + marker + "'");
  if (!start_hold(kind, {role(Role::Head), marker}, now_ns, why)) return false;
  return true;
}

void GuidanceSession::set_calibration(const ChainCalibration& c) {
  calibration_ = c;
  initial_captured_ = true;
  rebuild_chain();
}

bool GuidanceSession::request_measure(std::int64_t now_ns, std::string* why) {
  if (!chain_) {
    if (why) *why = "the chain is not calibrated: " + next_step();
    return false;
  }
  return start_hold(HoldKind::Measure, {role(Role::Head), role(Role::Maxilla)}, now_ns, why);
}

std::optional<HoldProgress> GuidanceSession::hold() const {
  if (!hold_) return std::nullopt;
  HoldProgress p;
  p.kind = hold_->kind;
  p.what = hold_->what;
  p.frames = hold_->frames();
  p.elapsed_s = p.frames ? double(hold_->last_ns - hold_->first_ns) * 1e-9 : 0.0;
  p.window_s = double(options_.hold.window_ns) * 1e-9;
  return p;
}

void GuidanceSession::cancel_hold() { hold_.reset(); }

std::optional<std::vector<TrackerSample>> GuidanceSession::newest_common_frame(const std::vector<std::string>& tools) const {
  const auto first = recent_.find(tools.front());
  if (first == recent_.end()) return std::nullopt;
  for (auto it = first->second.rbegin(); it != first->second.rend(); ++it) {
    std::vector<TrackerSample> frame{*it};
    for (std::size_t k = 1; k < tools.size(); ++k) {
      const auto other = recent_.find(tools[k]);
      if (other == recent_.end()) return std::nullopt;
      const auto m = std::find_if(other->second.rbegin(), other->second.rend(),
                                  [&](const TrackerSample& x) { return x.device_frame == it->device_frame; });
      if (m == other->second.rend()) break;
      frame.push_back(*m);
    }
    if (frame.size() == tools.size()) return frame;
  }
  return std::nullopt;
}

bool GuidanceSession::start_hold(HoldKind kind, std::vector<std::string> tools, std::int64_t now_ns, std::string* why) {
  if (hold_) {
    if (why) *why = std::string("wait for ").append(hold_->what).append(" to finish, or cancel it");
    return false;
  }
  auto h = std::make_unique<Hold>();
  h->kind = kind;
  h->started_ns = now_ns;
  h->what = kind == HoldKind::Measure ? "the measurement" : std::string("the ").append(hold_kind_name(kind));
  for (const std::string& t : tools) {
    const Role r = t == role(Role::Head) ? Role::Head
                   : t == role(Role::Probe) ? Role::Probe
                   : t == role(Role::RegistrationBody) ? Role::RegistrationBody
                                                       : Role::Maxilla;
    h->labels.emplace_back(role_name(r));
  }
  h->tools = std::move(tools);
  h->T_tracker_tool.resize(h->tools.size());
  h->received.resize(h->tools.size());
  if (options_.hold.window_ns > 0) {
    hold_ = std::move(h);
    return true;
  }
  // One frame: the newest device frame that has every tool, at once.
  auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  for (std::size_t k = 0; k < h->tools.size(); ++k) {
    const auto r = latest_sample(h->tools[k]);
    if (!r) return fail(h->labels[k] + " '" + h->tools[k] + "': no sample");
    if (r->device_frame == 0)
      return fail(std::string("the source gives no device frame numbers: ").append(h->labels.front()).append(" and ")
                      .append(h->labels.back()).append(" cannot be paired in one instant"));
  }
  const auto frame = newest_common_frame(h->tools);
  if (!frame) {
    std::string who;
    for (std::size_t k = 0; k < h->tools.size(); ++k) who.append(k ? " and " : "").append(h->labels[k]).append(" '").append(h->tools[k]).append("'");
    return fail("no recent device frame has both " + who);
  }
  for (std::size_t k = 0; k < frame->size(); ++k) {
    const std::string problem = pose_problem(pose_sample((*frame)[k]), now_ns, options_.max_age_ns);
    if (!problem.empty())
      return fail(std::string(h->labels[k]).append(" '").append(h->tools[k]).append("' in device frame ")
                      .append(std::to_string((*frame)[k].device_frame)).append(": ").append(problem));
  }
  h->add(*frame);
  hold_ = std::move(h);
  finish_hold(hold_->last_ns);
  return true;
}

void GuidanceSession::hold_frame(const TrackerSample& s) {
  Hold& h = *hold_;
  const int k = h.index_of(s.name());
  if (s.device_frame == 0) {  // of no known instant: never paired (update() says so if nothing else comes)
    ++h.unnumbered;
    return;
  }
  if (!status_gives_pose(s.status) || !finite_pose(s)) {
    refuse_hold(std::string(h.labels[std::size_t(k)]).append(" '").append(h.tools[std::size_t(k)]).append("': ")
                    .append(pose_problem(pose_sample(s), s.host_time_ns, options_.max_age_ns))
                    .append(" during the hold"),
                s.host_time_ns);
    return;
  }
  auto& mine = h.received[std::size_t(k)];
  mine.push_back(s);
  if (mine.size() > kRecentFrames) mine.pop_front();
  // A frame is complete when every tool has a sample of this device frame (never a sample of
  // another frame: the head may have moved in between).
  std::vector<TrackerSample> frame;
  for (const auto& r : h.received) {
    const auto it = std::find_if(r.begin(), r.end(), [&](const TrackerSample& x) { return x.device_frame == s.device_frame; });
    if (it == r.end()) return;
    frame.push_back(*it);
  }
  for (auto& r : h.received)  // this frame and older ones are done with
    r.erase(std::remove_if(r.begin(), r.end(), [&](const TrackerSample& x) { return x.device_frame <= s.device_frame; }), r.end());
  h.add(frame);
  if (h.last_ns - h.first_ns >= options_.hold.window_ns) finish_hold(h.last_ns);
}

void GuidanceSession::refuse_hold(const std::string& reason, std::int64_t host_time_ns) {
  const Hold& h = *hold_;
  GuidanceEvent e;
  e.hold = h.kind;
  e.kind = h.kind == HoldKind::Fiducial ? "fiducial_refused" : h.kind == HoldKind::Measure ? "measurement_refused" : "capture_refused";
  switch (h.kind) {
    case HoldKind::Fiducial: e.message = "Fiducial " + (collection_ ? collection_->ct[std::size_t(h.fiducial)].name : "") + " not recorded: "; break;
    case HoldKind::Measure: e.message = "Measurement not taken: "; break;
    case HoldKind::RegistrationPose: e.message = "Registration pose not captured: "; break;
    case HoldKind::InitialMaxilla: e.message = "Initial maxilla not captured: "; break;
    case HoldKind::BothCaptures: e.message = "Registration pose and initial maxilla not captured: "; break;
  }
  e.message.append(reason).append(".");
  e.host_time_ns = host_time_ns;
  e.frames = h.frames();
  e.first_frame = h.first_frame;
  e.last_frame = h.last_frame;
  if (h.kind == HoldKind::Fiducial && collection_) e.name = collection_->ct[std::size_t(h.fiducial)].name;
  hold_.reset();
  emit(std::move(e));
}

void GuidanceSession::finish_hold(std::int64_t host_time_ns) {
  Hold& h = *hold_;
  const std::size_t n = h.frames();
  const double window_s = double(h.last_ns - h.first_ns) * 1e-9;
  GuidanceEvent e;
  e.hold = h.kind;
  e.host_time_ns = host_time_ns;
  e.frames = n;
  e.first_frame = h.first_frame;
  e.last_frame = h.last_frame;
  const auto too_much = [&](const PoseSpread& sp, const char* where) -> std::string {
    if (sp.drift_mm > options_.hold.max_drift_mm)
      return std::string("moved ").append(fixed(sp.drift_mm, 2)).append(" mm ").append(where).append(" during ")
          .append(fixed(window_s, 2)).append(" s (limit ").append(fixed(options_.hold.max_drift_mm, 2)).append(" mm): hold still and try again");
    if (sp.sd_mm > options_.hold.max_sd_mm)
      return std::string("spread ").append(fixed(sp.sd_mm, 2)).append(" mm RMS ").append(where).append(" (limit ")
          .append(fixed(options_.hold.max_sd_mm, 2)).append(" mm): hold still and try again");
    return "";
  };
  const auto done = [&](const std::string& what_done, const PoseSpread& sp) {
    e.sd_mm = sp.sd_mm;
    e.drift_mm = sp.drift_mm;
    e.message = what_done + " (" + std::to_string(n) + (n == 1 ? " frame" : " frames") +
                (n > 1 ? " over " + fixed(window_s, 2) + " s, SD " + fixed(sp.sd_mm, 2) + " mm" : std::string()) + ").";
  };

  if (h.kind == HoldKind::Fiducial) {
    ProbeCollection& c = *collection_;
    const std::size_t i = std::size_t(h.fiducial);
    e.name = c.ct[i].name;
    std::vector<Eigen::Isometry3d> T_ref_probe;
    for (std::size_t f = 0; f < n; ++f)
      T_ref_probe.push_back(h.tools.size() > 1 ? h.T_tracker_tool[1][f].inverse(Eigen::Isometry) * h.T_tracker_tool[0][f]
                                               : h.T_tracker_tool[0][f]);
    const PoseSpread sp = pose_spread(T_ref_probe, {c.tip_probe_mm});
    if (const std::string problem = too_much(sp, "at the tip"); !problem.empty()) {
      refuse_hold(problem, host_time_ns);
      return;
    }
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& T : T_ref_probe) mean += T * c.tip_probe_mm;
    mean /= double(n);
    c.p_mm[i] = mean;
    c.frames[i] = n;
    c.sd_mm[i] = sp.sd_mm;
    e.kind = "fiducial_recorded";
    done("Recorded " + c.ct[i].name, sp);
    hold_.reset();
    refit_collection();
    emit(std::move(e));
    return;
  }

  // Captures and measurements: tool 0 is the head reference, tool 1 the marker.
  std::vector<Eigen::Isometry3d> T_head_marker, T_marker_head;
  for (std::size_t f = 0; f < n; ++f) {
    T_head_marker.push_back(relative_pose(h.T_tracker_tool[0][f], h.T_tracker_tool[1][f]));
    T_marker_head.push_back(T_head_marker.back().inverse(Eigen::Isometry));
  }

  if (h.kind == HoldKind::Measure) {
    const TransformChain& chain = *chain_;
    std::vector<Eigen::Vector3d> points;
    for (const plan::PointOfInterest& p : chain.points()) points.push_back(p.initial_ct_mm);
    if (points.empty()) points.push_back(chain.reference_initial_ct_mm());
    std::vector<Eigen::Isometry3d> T_now_init;
    for (const auto& T : T_head_marker) T_now_init.push_back(chain.reading_of(T).T_now_init);
    const PoseSpread sp = pose_spread(T_now_init, points);
    if (const std::string problem = too_much(sp, "at the landmarks"); !problem.empty()) {
      refuse_hold(problem, host_time_ns);
      return;
    }
    AveragedReading a;
    a.reading = chain.reading_of(mean_pose(T_head_marker));
    for (const plan::PointOfInterest& p : chain.points()) {
      Eigen::Vector3d m = Eigen::Vector3d::Zero();
      for (const auto& T : T_now_init) m += T * p.initial_ct_mm;
      m /= double(n);
      double sq = 0;
      for (const auto& T : T_now_init) sq += (T * p.initial_ct_mm - m).squaredNorm();
      a.point_sd_mm.push_back(std::sqrt(sq / double(n)));
    }
    a.frames = n;
    a.window_s = window_s;
    a.drift_mm = sp.drift_mm;
    a.host_time_ns = h.last_ns;
    measurement_ = std::move(a);
    e.kind = "measurement";
    done("Measured", sp);
    hold_.reset();
    emit(std::move(e));
    return;
  }

  // Captures: stillness of the marker relative to the head, and, when the registration is in the
  // tracker frame (probed fiducials), of the marker relative to the camera too.
  PoseSpread sp = pose_spread(T_head_marker, lever_points());
  std::string problem = too_much(sp, "relative to the head reference");
  const bool absolute = h.kind != HoldKind::InitialMaxilla && registration_->result.T_ct_tracker.has_value();
  if (problem.empty() && absolute) {
    const PoseSpread abs_sp = pose_spread(h.T_tracker_tool[1], lever_points());
    problem = too_much(abs_sp, "relative to the camera (the registration is in the camera's frame)");
    sp.sd_mm = std::max(sp.sd_mm, abs_sp.sd_mm);
    sp.drift_mm = std::max(sp.drift_mm, abs_sp.drift_mm);
  }
  if (!problem.empty()) {
    refuse_hold(problem, host_time_ns);
    return;
  }
  const HoldKind kind = h.kind;
  ChainCalibration c = calibration_.value_or(ChainCalibration{});
  if (kind == HoldKind::RegistrationPose || kind == HoldKind::BothCaptures) {
    const RegistrationResult& r = registration_->result;
    c.T_ct_maxR = r.T_ct_maxR ? *r.T_ct_maxR : ct_from_registration_marker(*r.T_ct_tracker, mean_pose(h.T_tracker_tool[1]));  // eq. 12
    c.T_maxR_head = mean_pose(T_marker_head);
  }
  if (kind == HoldKind::InitialMaxilla || kind == HoldKind::BothCaptures) c.T_head_maxPi = mean_pose(T_head_marker);  // eq. 13
  calibration_ = c;
  initial_captured_ = kind != HoldKind::RegistrationPose;
  e.kind = kind == HoldKind::RegistrationPose ? "capture_registration_pose"
           : kind == HoldKind::InitialMaxilla ? "capture_initial_maxilla"
                                              : "capture_both";
  done(kind == HoldKind::RegistrationPose ? "Registration pose captured"
       : kind == HoldKind::InitialMaxilla ? "Initial maxilla captured"
                                          : "Registration pose and initial maxilla captured",
       sp);
  hold_.reset();
  try {
    rebuild_chain();
  } catch (const ArgumentError& err) {
    e.message.append(" The chain could not be built: ").append(err.what());
  }
  emit(std::move(e));
}

void GuidanceSession::emit(GuidanceEvent e) {
  e.samples = ingested_;
  events_.push_back(std::move(e));
}

std::vector<GuidanceEvent> GuidanceSession::take_events() {
  std::vector<GuidanceEvent> out;
  out.swap(events_);
  return out;
}

// ---- Live ---------------------------------------------------------------------------------------

std::string GuidanceSession::next_step() const {
  if (!source_ && !any_sample()) return "connect the tracker";
  if (!plan_) return "choose the plan";
  if (segment_.empty()) return "choose the tracked segment";
  if (!registration_) return collection_ ? "record the fiducials with the probe" : "load the registration";
  if (!calibration_) return "capture the registration pose";
  if (!initial_captured_) return "capture the initial maxilla (intermediate splint on)";
  if (!chain_) return "the chain is not built: check the plan's tracked segment";
  return "";
}

GuidanceReading GuidanceSession::evaluate(std::int64_t now_ns) const {
  GuidanceReading g;
  if (!chain_) {
    if (hold_ && hold_->kind != HoldKind::Measure && hold_->kind != HoldKind::Fiducial) {
      const auto p = hold();
      g.reason = std::string("capturing ").append(hold_->what).append(": hold still (").append(fixed(p->elapsed_s, 2))
                     .append(" of ").append(fixed(p->window_s, 2)).append(" s)");
    } else {
      g.reason = "next: " + next_step();
    }
    return g;
  }
  g.navigating = true;
  if (!source_ && !any_sample()) {
    g.reason = "no tracker connected";
    return g;
  }
  if (source_ && source_->state() != SourceState::Tracking) {
    g.reason = std::string("lost connection (").append(state_name(source_->state())).append(")");
    const std::string err = source_->last_error();
    if (!err.empty()) g.reason.append(": ").append(err);
    return g;
  }
  // Each marker's newest sample first (a reason then names the marker that is missing or old);
  // then, when those two are of different device frames, the newest frame that has both (a head
  // of one frame with a maxilla of another would carry the head's move in between). Without frame
  // numbers, the newest of each.
  std::optional<PoseSample> head = latest(role(Role::Head)), maxilla = latest(role(Role::Maxilla));
  ChainResult r = chain_->evaluate(head, maxilla, now_ns);
  const auto h = latest_sample(role(Role::Head)), m = latest_sample(role(Role::Maxilla));
  if (r.valid() && h->device_frame != 0 && m->device_frame != 0 && h->device_frame != m->device_frame) {
    const auto frame = newest_common_frame({role(Role::Head), role(Role::Maxilla)});
    if (!frame) {
      g.reason = "head marker and maxilla marker: no recent device frame has both";
      return g;
    }
    head = pose_sample((*frame)[0]);
    maxilla = pose_sample((*frame)[1]);
    r = chain_->evaluate(head, maxilla, now_ns);
    if (!r.valid())
      r.reason = std::string("head marker and maxilla marker: the newest device frame with both (")
                     .append(std::to_string((*frame)[0].device_frame)).append(") is not current: ").append(r.reason);
  }
  if (!r.valid()) {
    g.reason = std::move(r.reason);
    return g;
  }
  g.reading = std::move(r.reading);
  g.latency_ns = now_ns - std::min(head->host_time_ns, maxilla->host_time_ns);
  return g;
}

std::optional<Eigen::Isometry3d> GuidanceSession::tool_in_ct(std::string_view tool, std::int64_t now_ns) const {
  const auto T_tracker_tool = current_pose(tool, now_ns);
  if (!T_tracker_tool) return std::nullopt;
  if (calibration_) {
    const auto T_tracker_head = current_pose(role(Role::Head), now_ns);
    if (!T_tracker_head) return std::nullopt;
    return ct_from_current_marker(*calibration_, *T_tracker_head, *T_tracker_tool);
  }
  if (registration_ && registration_->result.T_ct_tracker) return ct_from_registration_marker(*registration_->result.T_ct_tracker, *T_tracker_tool);
  return std::nullopt;
}

}  // namespace og::nav
