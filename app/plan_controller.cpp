// Plan mode's controller: the plan script's operations added from the panel's actions and
// replayed on the worker with og_planning; files through the I/O runner (see plan_controller.h).
#include "plan_controller.h"
#include "planning/segment_names.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <utility>
#include <cmath>
#include <cstdint>
#include <filesystem>

#include "engine/error.h"
#include "engine/frames.h"
#include "overloaded.h"
#include "planning/landmarks.h"
#include "planning/plane_fit.h"
#include "planning/templates.h"

namespace og::app {
namespace {

using Tool = PlanState::Tool;

}  // namespace

bool plane_from_points(PlanState& p) {
  if (p.plane_points.size() < 3) {
    p.message = "The plane needs three points on the bone.";
    return false;
  }
  const auto plane = plan::plane_through_points(p.plane_points[0].cast<double>(), p.plane_points[1].cast<double>(),
                                                p.plane_points[2].cast<double>());
  if (!plane) {
    p.message = "The three points lie on one line: pick them again.";
    return false;
  }
  for (int i = 0; i < 3; ++i) {
    p.cut_point_mm[size_t(i)] = float(plane->point_mm[i]);
    p.cut_normal[size_t(i)] = float(plane->normal[i]);
  }
  p.cut_radius_mm = float(plane->radius_mm);
  p.preview_cut = true;
  p.message = "Plane from three points: check the preview, then Cut.";
  return true;
}


PlanController::PlanController(JobRunner jobs, IoRunner io) : jobs_(std::move(jobs)), io_(std::move(io)) {}

void PlanController::reset() {
  PlanState fresh;
  fresh.script_path = p_.script_path;
  fresh.landmarks_path = p_.landmarks_path;
  fresh.plan_table_path = p_.plan_table_path;
  fresh.import_path = p_.import_path;
  p_ = std::move(fresh);
  autosave_check_pending_ = autosave_dirty_ = false;
  replay_note_.clear();
  name_after_split_ = size_t(-1);
  ++case_generation_;
}

void PlanController::update(const PlanContext& context) { check_autosave(context); }

PlanEffect PlanController::apply(const PlanAction& action, const PlanContext& c) {
  namespace a = plan_action;
  PlanEffect effect;
  std::visit(Overloaded{
                 [&](const a::SetFields& f) {
                   const bool template_changed = f.fields.template_preview != p_.template_preview ||
                                                 f.fields.template_kerf_mm != p_.template_kerf_mm ||
                                                 f.fields.template_height_mm != p_.template_height_mm ||
                                                 f.fields.template_depth_mm != p_.template_depth_mm;
                   static_cast<PlanFields&>(p_) = f.fields;
                   if (template_changed) refresh_template_preview();
                 },
                 [&](const a::AddOps& o) { push(o.ops, c); },
                 [&](const a::Click& k) { effect.took_click = click(k.p_mm, k.on_bone, c); },
                 [&](const a::ToggleTool& t) { toggle_tool(t.tool); },
                 [&](const a::CancelTool&) { p_.tool = Tool::None; },
                 [&](const a::PlaceTypedLandmark&) {
                   plan::OpLandmark l;
                   l.name = std::string(plan::standard_landmarks()[size_t(p_.landmark_choice)].name);
                   l.p_mm = Eigen::Vector3f(p_.typed_landmark_mm.data()).cast<double>();
                   place_landmark(std::move(l), c);
                 },
                 [&](const a::MoveLandmark& m) { move_landmark(m.name); },
                 [&](const a::RenameLandmark& r) { rename_landmark(r.name, c); },
                 [&](const a::RemoveLandmark& r) { remove_landmark(r.name, c); },
                 [&](const a::ImportLandmarks&) { import_landmarks(c); },
                 [&](const a::ExportLandmarks&) { export_landmarks(); },
                 [&](const a::NudgePlane& n) { nudge_plane(n.offset_mm, n.tilt_a_deg, n.tilt_b_deg, n.move); },
                 [&](const a::TogglePreview&) { p_.preview_cut = !p_.preview_cut; },
                 [&](const a::CutPlane&) { cut_plane(c); },
                 [&](const a::ClearCurve&) { p_.curve_points.clear(); },
                 [&](const a::CutCurve& k) { cut_curve(k.direction, c); },
                 [&](const a::PreviewTemplate& t) {
                   p_.template_preview = p_.template_preview == t.kind ? std::nullopt : std::optional(t.kind);
                   refresh_template_preview();
                 },
                 [&](const a::ApplyTemplate& t) { apply_template(t.kind, c); },
                 [&](const a::ExportCase&) { export_case(c); },
                 [&](const a::Split&) {
                   plan::OpSplit sp;
                   sp.min_fragment_mm3 = std::max(0.0f, p_.min_fragment_mm3);
                   sp.merge = p_.merge_fragments;
                   push({sp}, c);
                   name_after_split_ = p_.applied;  // its result names the segments (take_result)
                 },
                 [&](const a::SelectSegment& s) {
                   if (!p_.result || s.index < 0 || size_t(s.index) >= p_.result->segments.size()) {
                     p_.selected_segment = -1;
                     return;
                   }
                   p_.selected_segment = s.index;
                   p_.segment_name_field = p_.result->segments[size_t(s.index)].name;
                 },
                 [&](const a::SelectStep& s) { select_step(s.step); },
                 [&](const a::SetSegmentOpacity& o) {
                   if (o.index >= 0 && size_t(o.index) < p_.segment_opacity.size())
                     p_.segment_opacity[size_t(o.index)] = std::clamp(o.opacity, 0.1f, 1.0f);
                 },
                 [&](const a::ColorSelected& k) { color_selected(k.rgb, c); },
                 [&](const a::NameSelected&) { name_selected(c); },
                 [&](const a::JoinSelected&) { join_selected(c); },
                 [&](const a::ImportSegment&) { import_segment(c); },
                 [&](const a::RemoveHolder&) {
                   if (holder_removed(p_)) {
                     p_.message = "The plan leaves the holder out already.";
                     return;
                   }
                   push({plan::OpHolderRemove{}}, c);
                 },
                 [&](const a::MoveSelected& m) { move_selected(m.translate, c); },
                 [&](const a::Nudge& n) { nudge(n.axis, n.step_mm, c); },
                 [&](const a::LoadTable&) { load_table(c); },
                 [&](const a::ToggleCollisionLines&) { p_.show_collision_lines = !p_.show_collision_lines; },
                 [&](const a::Undo&) {
                   if (p_.applied == 0) return;
                   --p_.applied;
                   replay(c);
                 },
                 [&](const a::Redo&) {
                   if (p_.applied >= p_.ops.size()) return;
                   ++p_.applied;
                   replay(c);
                 },
                 [&](const a::Save& s) { save(s.path.empty() ? p_.script_path : s.path, c); },
                 [&](const a::Load& l) { load(l.path.empty() ? p_.script_path : l.path, c); },
                 [&](const a::Recover&) { recover(c); },
                 [&](const a::DiscardAutosave&) { discard_autosave(); },
                 [&](const a::Focus&) { effect.focus_selected = true; },
             },
             action);
  return effect;
}

// ---- Operations and the replay ------------------------------------------------------------------

void PlanController::push(std::vector<plan::Op> ops, const PlanContext& c) {
  if (!c.volume) {
    p_.message = "Open a case first.";
    return;
  }
  if (ops.empty()) return;
  p_.ops.resize(p_.applied);
  // Cuts act on the bone label volume: the first one brings the threshold the surface was made at.
  const bool needs_labels = std::any_of(ops.begin(), ops.end(), [](const plan::Op& op) {
    return std::holds_alternative<plan::OpCutPlane>(op) || std::holds_alternative<plan::OpCutCurve>(op) ||
           std::holds_alternative<plan::OpSplit>(op) || std::holds_alternative<plan::OpTemplate>(op) ||
           std::holds_alternative<plan::OpHolderRemove>(op);
  });
  const bool has_threshold = std::any_of(p_.ops.begin(), p_.ops.end(), [](const plan::Operation& o) {
    return std::holds_alternative<plan::OpThreshold>(o.op);
  });
  if (needs_labels && !has_threshold) {
    plan::OpThreshold t;
    t.lo_hu = c.bone_iso_hu;
    t.resample_mm = std::max(0.0, double(p_.resample_mm));
    p_.ops.push_back({t, 0});
  }
  for (auto& op : ops) p_.ops.push_back({std::move(op), 0});
  p_.applied = p_.ops.size();
  replay(c);
}

void PlanController::replay(const PlanContext& c) {
  auto volume = c.volume;
  if (!volume) return;
  check_autosave(c);
  autosave();  // every change replays: the history is on its way to disk before the replay starts
  const size_t applied = p_.applied;
  std::vector<plan::Operation> ops(p_.ops.begin(), p_.ops.begin() + long(applied));
  const std::string path = c.case_path;
  std::shared_ptr<const plan::CaseResult> previous = p_.result;
  const std::string base_dir = p_.base_dir;
  const std::uint64_t gen = case_generation_;
  jobs_("Replaying the plan", [this, volume, ops, applied, path, previous, base_dir, gen, c](Progress& progress) -> std::function<void()> {
    plan::ReplayOptions opt;
    opt.volume = volume;
    opt.volume_path = path;
    opt.progress = &progress;
    opt.reuse = previous;  // moves and landmarks replay without redoing the cuts and surfaces
    opt.base_dir = base_dir;
    try {
      auto r = std::make_shared<const plan::CaseResult>(plan::replay(ops, opt));
      return [this, r, applied, gen, c] {
        if (gen != case_generation_) return;
        take_result(r, applied);
        if (name_after_split_ == applied && p_.applied == applied) name_segments(c);
      };
    } catch (const Cancelled&) {
      throw;
    } catch (const std::exception& e) {
      const std::string msg = e.what();
      return [this, msg, gen] {
        if (gen != case_generation_) return;
        const std::string note = std::exchange(replay_note_, std::string());
        p_.message = (note.empty() ? std::string() : note + "\n") + "Plan error: " + msg;
      };
    }
  });
}

void PlanController::take_result(std::shared_ptr<const plan::CaseResult> r, size_t applied) {
  if (applied != p_.applied) return;  // a newer replay is on its way
  // The same segments as before (a move, a landmark): keep their visibility and opacity.
  const bool same_segments = p_.result && p_.result->segments.size() == r->segments.size() &&
                             std::equal(r->segments.begin(), r->segments.end(), p_.result->segments.begin(),
                                        [](const plan::CaseSegment& a, const plan::CaseSegment& b) { return a.mesh == b.mesh && a.name == b.name; });
  // A first result (a case opened, a plan loaded): the landmark choice moves off a placed one.
  if (!p_.result && r->landmarks.find(plan::standard_landmarks()[size_t(p_.landmark_choice)].name))
    p_.landmark_choice = next_unplaced_landmark(p_.landmark_choice, r->landmarks);
  p_.result = r;
  if (!same_segments) {
    p_.segment_visible.assign(r->segments.size(), true);
    p_.segment_opacity.assign(r->segments.size(), 1.0f);
  }
  if (p_.selected_segment >= int(r->segments.size())) p_.selected_segment = -1;
  refresh_template_preview();  // from the landmarks as they are now
  p_.message = r->report.empty() ? "Plan replayed" : r->report.back();
  if (!replay_note_.empty()) p_.message = std::exchange(replay_note_, std::string()) + "\n" + p_.message;
}

// A split just made: the segments with U1, N or L1 on them take their anatomical names, as plan
// operations (planning/segment_names.h); the message says so.
void PlanController::name_segments(const PlanContext& c) {
  name_after_split_ = size_t(-1);
  if (!p_.result) return;
  const std::vector<plan::OpName> names = plan::anatomical_segment_names(*p_.result);
  if (names.empty()) return;
  std::string said;
  std::vector<plan::Op> ops;
  for (const plan::OpName& n : names) {
    said.append(said.empty() ? "" : ", ").append(n.segment).append(" (").append(n.landmark).append(")");
    ops.push_back(n);
  }
  replay_note_ = p_.message + "\nNamed after the landmarks on them: " + said + ".";
  push(std::move(ops), c);
}

// ---- The click tools ----------------------------------------------------------------------------

bool PlanController::click(const Eigen::Vector3f& p_mm, bool on_bone, const PlanContext& c) {
  switch (p_.tool) {
    case Tool::PlaceLandmark:
    case Tool::MoveLandmark: {
      plan::OpLandmark l;
      l.name = p_.tool == Tool::MoveLandmark ? p_.moving_landmark
                                             : std::string(plan::standard_landmarks()[size_t(p_.landmark_choice)].name);
      l.p_mm = p_mm.cast<double>();
      const bool moving = p_.tool == Tool::MoveLandmark;
      p_.tool = Tool::None;
      if (moving) push({l}, c);
      else place_landmark(std::move(l), c);
      return true;
    }
    case Tool::PlanePoints:
      if (!on_bone) return false;
      p_.plane_points.push_back(p_mm);
      if (p_.plane_points.size() == 3) {
        p_.tool = Tool::None;
        plane_from_points(p_);
      }
      return true;
    case Tool::Curve:
      if (!on_bone) return false;
      p_.curve_points.push_back(p_mm);
      return true;
    case Tool::None: break;
  }
  return false;
}

void PlanController::toggle_tool(PlanState::Tool tool) {
  if (p_.tool == tool) {
    p_.tool = Tool::None;
    return;
  }
  p_.tool = tool;
  if (tool == Tool::PlanePoints) p_.plane_points.clear();
}

void PlanController::move_landmark(const std::string& name) {
  if (p_.tool == Tool::MoveLandmark && p_.moving_landmark == name) {
    p_.tool = Tool::None;
    return;
  }
  if (!p_.result || !p_.result->landmarks.find(name)) {
    p_.message = name + " is not placed yet: Place [N] it first.";
    return;
  }
  p_.tool = Tool::MoveLandmark;
  p_.moving_landmark = name;
  p_.message = "Click the bone or a slice to move " + name + ".";
}

// ---- Landmarks ----------------------------------------------------------------------------------

void PlanController::rename_landmark(const std::string& name, const PlanContext& c) {
  if (!p_.result || !p_.result->landmarks.find(name)) {
    p_.message = std::string("No landmark '").append(name).append("' to rename.");
    return;
  }
  const auto field = p_.landmark_rename_fields.find(name);
  const std::string to = field == p_.landmark_rename_fields.end() ? "" : field->second;
  if (to == name) return;
  const std::string problem = to.empty() ? "type a name" : plan::landmark_name_problem(to);
  if (!problem.empty()) {
    p_.message = std::string("Rename ").append(name).append(": ").append(problem);
    return;
  }
  if (p_.result->landmarks.find(to)) {
    p_.message = std::string("Rename ").append(name).append(": a landmark is already named '").append(to).append("'.");
    return;
  }
  p_.landmark_rename_fields.erase(name);
  if (p_.moving_landmark == name) p_.moving_landmark = to;
  push({plan::OpLandmarkRename{name, to}}, c);
}

void PlanController::remove_landmark(const std::string& name, const PlanContext& c) {
  if (!p_.result || !p_.result->landmarks.find(name)) {
    p_.message = std::string("No landmark '").append(name).append("' to delete.");
    return;
  }
  if (p_.tool == Tool::MoveLandmark && p_.moving_landmark == name) p_.tool = Tool::None;
  p_.landmark_rename_fields.erase(name);
  push({plan::OpLandmarkRemove{name}}, c);
}

// ---- Cuts ---------------------------------------------------------------------------------------

void PlanController::nudge_plane(float offset_mm, float tilt_a_deg, float tilt_b_deg, bool move) {
  Eigen::Vector3f n(p_.cut_normal.data());
  if (n.norm() < 1e-6f) return;
  n.normalize();
  if (move) {
    const Eigen::Vector3f at = Eigen::Vector3f(p_.cut_point_mm.data()) + offset_mm * n;
    for (int i = 0; i < 3; ++i) p_.cut_point_mm[size_t(i)] = at[i];
  } else {
    const Eigen::Vector3f u = n.unitOrthogonal(), v = n.cross(u);
    n = (Eigen::AngleAxisf(float(deg_to_rad(tilt_a_deg)), u) * Eigen::AngleAxisf(float(deg_to_rad(tilt_b_deg)), v) * n).normalized();
    for (int i = 0; i < 3; ++i) p_.cut_normal[size_t(i)] = n[i];
  }
  p_.preview_cut = true;
}

void PlanController::cut_plane(const PlanContext& c) {
  plan::OpCutPlane cut;
  cut.name = "plane-" + std::to_string(p_.applied + 1);
  cut.point_mm = Eigen::Vector3f(p_.cut_point_mm.data()).cast<double>();
  cut.normal = Eigen::Vector3f(p_.cut_normal.data()).cast<double>();
  cut.radius_mm = p_.cut_radius_mm;
  cut.kerf_mm = p_.cut_kerf_mm;
  if (cut.normal.norm() < 1e-6 || !(cut.radius_mm > 0) || !(cut.kerf_mm > 0)) {
    p_.message = "The cut needs a non-zero normal, a positive radius and kerf.";
    return;
  }
  p_.preview_cut = false;
  p_.plane_points.clear();
  push({cut}, c);
}

void PlanController::cut_curve(const Eigen::Vector3f& direction, const PlanContext& c) {
  if (p_.curve_points.size() < (p_.curve_closed ? 3u : 2u)) {
    p_.message = p_.curve_closed ? "A closed curve needs three points on the bone." : "The curve needs two points on the bone.";
    return;
  }
  if (!(p_.curve_depth_mm > 0) || !(p_.curve_kerf_mm > 0)) {
    p_.message = "The curve cut needs a positive depth and kerf.";
    return;
  }
  if (!(direction.norm() > 1e-6f)) {
    p_.message = "The curve cut needs a view direction.";
    return;
  }
  plan::OpCutCurve cut;
  cut.name = "curve-" + std::to_string(p_.applied + 1);
  for (const auto& q : p_.curve_points) cut.points_mm.push_back(q.cast<double>());
  cut.direction = direction.cast<double>();
  cut.depth_mm = p_.curve_depth_mm;
  cut.closed = p_.curve_closed;
  cut.kerf_mm = p_.curve_kerf_mm;
  p_.curve_points.clear();
  if (p_.tool == Tool::Curve) p_.tool = Tool::None;
  push({cut}, c);
}

plan::OpTemplate PlanController::typed_template(plan::OpTemplate::Kind kind) const {
  plan::OpTemplate t;
  t.kind = kind;
  t.kerf_mm = double(p_.template_kerf_mm);
  if (kind == plan::OpTemplate::Kind::LeFort1) t.height_mm = double(p_.template_height_mm);
  if (kind == plan::OpTemplate::Kind::SagittalSplitL || kind == plan::OpTemplate::Kind::SagittalSplitR)
    t.depth_mm = double(p_.template_depth_mm);
  return t;
}

void PlanController::refresh_template_preview() {
  p_.template_cuts.clear();
  p_.template_problem.clear();
  if (!p_.template_preview) return;
  plan::LandmarkSet none;
  try {
    p_.template_cuts = plan::expand_template(typed_template(*p_.template_preview), p_.result ? p_.result->landmarks : none);
  } catch (const std::exception& e) {
    p_.template_problem = e.what();
  }
}

void PlanController::place_landmark(plan::OpLandmark l, const PlanContext& c) {
  if (!c.volume) {
    p_.message = "Open a case first.";
    return;
  }
  // The list goes on to the next landmark not placed yet (this one counts as placed).
  plan::LandmarkSet placed = p_.result ? p_.result->landmarks : plan::LandmarkSet{};
  if (!placed.find(l.name)) {
    try {
      placed.add(l.name, l.p_mm);
    } catch (const std::exception&) {
      // (a position another landmark holds: the replay says so)
    }
  }
  push({l}, c);
  p_.landmark_choice = next_unplaced_landmark(p_.landmark_choice, placed);
}

void PlanController::apply_template(plan::OpTemplate::Kind kind, const PlanContext& c) {
  // Expanded now, from the landmarks placed so far, into ordinary cuts: each one is then in the
  // history like any other, to undo, or to retype in the plane fields and cut again.
  const plan::OpTemplate t = typed_template(kind);
  plan::LandmarkSet none;
  const plan::LandmarkSet& lm = p_.result ? p_.result->landmarks : none;
  std::vector<plan::Op> cuts;
  try {
    cuts = plan::expand_template(t, lm);
  } catch (const std::exception& e) {
    p_.message = e.what();
    return;
  }
  std::string names;
  for (const auto& cut : cuts) {
    if (const auto* pl = std::get_if<plan::OpCutPlane>(&cut)) names += (names.empty() ? "" : ", ") + pl->name;
    if (const auto* cu = std::get_if<plan::OpCutCurve>(&cut)) names += (names.empty() ? "" : ", ") + cu->name;
  }
  push(std::move(cuts), c);
  if (!c.volume) return;
  p_.message = std::string(plan::template_word(t.kind)).append(": added ").append(names);
  p_.template_preview.reset();  // its cuts are the plan's now (the cut planes show them)
  refresh_template_preview();
}

}  // namespace og::app
