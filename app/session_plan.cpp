// Plan editing in the window: the same operations the plan script has, replayed on the worker.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <ctime>
#include <filesystem>
#include <sys/stat.h>

#include "engine/frames.h"
#include "engine/error.h"
#include "engine/file_io.h"
#include "planning/plan_history.h"
#include "planning/plane_fit.h"
#include "planning/templates.h"
#include "session.h"

namespace og::app {
namespace {

using Tool = PlanState::Tool;

// Whether `name` can name a segment; otherwise says why in p.message.
bool segment_name_ok(PlanState& p, const std::string& name) {
  const std::string problem = name.empty() ? "type a name" : plan::landmark_name_problem(name);
  if (!problem.empty()) p.message = "Segment name: " + problem;
  return problem.empty();
}

const plan::CaseSegment* selected(const PlanState& p) {
  if (!p.result || p.selected_segment < 0 || size_t(p.selected_segment) >= p.result->segments.size()) return nullptr;
  return &p.result->segments[size_t(p.selected_segment)];
}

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

std::optional<Eigen::Vector3d> point_on_segment(const plan::CaseResult& r, size_t i) {
  if (i >= r.segments.size() || !r.labels) return std::nullopt;
  const plan::CaseSegment& s = r.segments[i];
  if (s.imported) return std::nullopt;
  if (plan::label_at(*r.labels, s.centroid_mm) == s.label) return s.centroid_mm;
  if (!s.mesh || s.mesh->positions_mm.empty()) return std::nullopt;
  // A surface vertex lies within label_at's search radius of its segment's voxels; near a cut it
  // may also be near another segment's, so try a few spread over the surface.
  const auto& v = s.mesh->positions_mm;
  const size_t step = std::max<size_t>(1, v.size() / 64);
  for (size_t k = 0; k < v.size(); k += step)
    if (plan::label_at(*r.labels, v[k].cast<double>()) == s.label) return v[k].cast<double>();
  return std::nullopt;
}

bool Session::plan_click(const Eigen::Vector3f& p_mm, bool on_bone) {
  PlanState& p = state_.plan;
  switch (p.tool) {
    case Tool::PlaceLandmark:
    case Tool::MoveLandmark: {
      plan::OpLandmark l;
      l.name = p.tool == Tool::MoveLandmark ? p.moving_landmark
                                            : std::string(plan::standard_landmarks()[size_t(p.landmark_choice)].name);
      l.p_mm = p_mm.cast<double>();
      p.tool = Tool::None;
      plan_push(l);
      return true;
    }
    case Tool::PlanePoints:
      if (!on_bone) return false;
      p.plane_points.push_back(p_mm);
      if (p.plane_points.size() == 3) {
        p.tool = Tool::None;
        plane_from_points(p);
      }
      return true;
    case Tool::Curve:
      if (!on_bone) return false;
      p.curve_points.push_back(p_mm);
      return true;
    case Tool::None: break;
  }
  return false;
}

void Session::plan_toggle_tool(PlanState::Tool tool) {
  PlanState& p = state_.plan;
  if (p.tool == tool) {
    p.tool = Tool::None;
    return;
  }
  p.tool = tool;
  if (tool == Tool::PlanePoints) p.plane_points.clear();
}

void Session::plan_move_landmark(const std::string& name) {
  PlanState& p = state_.plan;
  if (p.tool == Tool::MoveLandmark && p.moving_landmark == name) {
    p.tool = Tool::None;
    return;
  }
  p.tool = Tool::MoveLandmark;
  p.moving_landmark = name;
  p.message = "Click the bone or a slice to move " + name + ".";
}

void Session::plan_cut_curve() {
  PlanState& p = state_.plan;
  if (p.curve_points.size() < (p.curve_closed ? 3u : 2u)) {
    p.message = p.curve_closed ? "A closed curve needs three points on the bone." : "The curve needs two points on the bone.";
    return;
  }
  if (!(p.curve_depth_mm > 0) || !(p.curve_kerf_mm > 0)) {
    p.message = "The curve cut needs a positive depth and kerf.";
    return;
  }
  plan::OpCutCurve c;
  c.name = "curve-" + std::to_string(p.applied + 1);
  for (const auto& q : p.curve_points) c.points_mm.push_back(q.cast<double>());
  c.direction = state_.view.camera.forward().cast<double>();
  c.depth_mm = p.curve_depth_mm;
  c.closed = p.curve_closed;
  c.kerf_mm = p.curve_kerf_mm;
  p.curve_points.clear();
  if (p.tool == Tool::Curve) p.tool = Tool::None;
  plan_push(c);
}

void Session::plan_name_selected() {
  PlanState& p = state_.plan;
  const plan::CaseSegment* s = selected(p);
  if (!s) {
    p.message = "Select a segment first (click its row).";
    return;
  }
  const std::string& name = p.segment_name_field;
  if (!segment_name_ok(p, name)) return;
  if (s->name == name) return;
  if (s->name != "segment-" + std::to_string(s->label)) {
    p.message = "'" + s->name + "' is already named: undo its name operation to rename it.";
    return;
  }
  for (const auto& o : p.result->segments)
    if (o.name == name) {
      p.message = "A segment is already named '" + name + "'.";
      return;
    }
  const auto at = point_on_segment(*p.result, size_t(p.selected_segment));
  if (!at) {
    p.message = "An imported segment keeps the name it was imported with.";
    return;
  }
  plan::OpName n;
  n.segment = name;
  n.by = plan::OpName::By::Point;
  n.p_mm = *at;
  plan_push(n);
}

void Session::plan_join_selected() {
  PlanState& p = state_.plan;
  const plan::CaseSegment* s = selected(p);
  if (!s) {
    p.message = "Select the segment to join first (click its row).";
    return;
  }
  const std::string& into = p.join_into_field;
  const auto& segs = p.result->segments;
  const bool found = std::any_of(segs.begin(), segs.end(), [&](const plan::CaseSegment& o) { return !o.imported && o.name == into; });
  if (!found || into == s->name) {
    p.message = found ? "A segment cannot join itself." : "No bone segment is named '" + into + "' (name it first).";
    return;
  }
  const auto at = point_on_segment(*p.result, size_t(p.selected_segment));
  if (!at) {
    p.message = "An imported segment cannot be joined.";
    return;
  }
  plan::OpJoin j;
  j.segment = into;
  j.by = plan::OpName::By::Point;
  j.p_mm = *at;
  plan_push(j);
}

void Session::plan_import() {
  PlanState& p = state_.plan;
  if (!segment_name_ok(p, p.import_segment)) return;
  std::error_code ec;
  if (p.import_path.empty() || !std::filesystem::is_regular_file(p.import_path, ec)) {
    p.message = "No mesh file at '" + p.import_path + "'.";
    return;
  }
  if (p.result)
    for (const auto& o : p.result->segments)
      if (o.name == p.import_segment) {
        p.message = "A segment is already named '" + p.import_segment + "'.";
        return;
      }
  // Absolute, so that the saved plan finds the file from wherever it is replayed.
  plan_push(plan::OpImport{p.import_segment, std::filesystem::absolute(p.import_path, ec).lexically_normal().string()});
}

void Session::plan_cut_plane() {
  PlanState& p = state_.plan;
  plan::OpCutPlane c;
  c.name = "plane-" + std::to_string(p.applied + 1);
  c.point_mm = Eigen::Vector3f(p.cut_point_mm.data()).cast<double>();
  c.normal = Eigen::Vector3f(p.cut_normal.data()).cast<double>();
  c.radius_mm = p.cut_radius_mm;
  c.kerf_mm = p.cut_kerf_mm;
  if (c.normal.norm() < 1e-6 || !(c.radius_mm > 0) || !(c.kerf_mm > 0)) {
    p.message = "The cut needs a non-zero normal, a positive radius and kerf.";
    return;
  }
  p.preview_cut = false;
  p.plane_points.clear();
  plan_push(c);
}

void Session::plan_rename_landmark(const std::string& name) {
  PlanState& p = state_.plan;
  if (!p.result || !p.result->landmarks.find(name)) {
    p.message = std::string("No landmark '").append(name).append("' to rename.");
    return;
  }
  const std::string to = p.landmark_rename_fields[name];
  if (to == name) return;
  const std::string problem = to.empty() ? "type a name" : plan::landmark_name_problem(to);
  if (!problem.empty()) {
    p.message = std::string("Rename ").append(name).append(": ").append(problem);
    return;
  }
  if (p.result->landmarks.find(to)) {
    p.message = std::string("Rename ").append(name).append(": a landmark is already named '").append(to).append("'.");
    return;
  }
  p.landmark_rename_fields.erase(name);
  if (p.moving_landmark == name) p.moving_landmark = to;
  plan_push(plan::OpLandmarkRename{name, to});
}

void Session::plan_remove_landmark(const std::string& name) {
  PlanState& p = state_.plan;
  if (!p.result || !p.result->landmarks.find(name)) {
    p.message = std::string("No landmark '").append(name).append("' to delete.");
    return;
  }
  if (p.tool == Tool::MoveLandmark && p.moving_landmark == name) p.tool = Tool::None;
  p.landmark_rename_fields.erase(name);
  plan_push(plan::OpLandmarkRemove{name});
}

void Session::plan_import_landmarks() {
  PlanState& p = state_.plan;
  std::error_code ec;
  if (p.landmarks_path.empty() || !std::filesystem::is_regular_file(p.landmarks_path, ec)) {
    p.message = std::string("No landmark file at '").append(p.landmarks_path).append("'.");
    return;
  }
  // Absolute, so that the saved plan finds the file from wherever it is replayed.
  plan_push(plan::OpLandmarksImport{std::filesystem::absolute(p.landmarks_path, ec).lexically_normal().string()});
}

void Session::plan_export_landmarks() {
  PlanState& p = state_.plan;
  if (!p.result || p.result->landmarks.empty()) {
    p.message = "No landmarks to export.";
    return;
  }
  try {
    plan::write_landmarks(p.landmarks_path, p.result->landmarks);
    p.message = std::string("Exported ").append(std::to_string(p.result->landmarks.size())).append(" landmarks to ").append(
        p.landmarks_path);
  } catch (const std::exception& e) {
    p.message = std::string("Not exported: ").append(e.what());
  }
}

void Session::plan_color_selected(const Eigen::Vector3f& rgb) {
  PlanState& p = state_.plan;
  const plan::CaseSegment* s = selected(p);
  if (!s) {
    p.message = "Select a segment first (click its row).";
    return;
  }
  plan::OpColor c;
  c.segment = s->name;
  // Three decimals: a readable script line, finer than a screen shows.
  for (int a = 0; a < 3; ++a) c.rgb[a] = std::round(std::clamp(double(rgb[a]), 0.0, 1.0) * 1000.0) / 1000.0;
  if ((c.rgb.cast<float>() - s->color).cwiseAbs().maxCoeff() < 5e-4f) return;
  plan_push(c);
}

void Session::plan_select_segment(int step) {
  PlanState& p = state_.plan;
  const int n = p.result ? int(p.result->segments.size()) : 0;
  if (n == 0) return;
  p.selected_segment = p.selected_segment < 0 ? (step > 0 ? 0 : n - 1) : ((p.selected_segment + step) % n + n) % n;
  p.segment_name_field = p.result->segments[size_t(p.selected_segment)].name;
}

void Session::plan_move_selected(bool translate) {
  PlanState& p = state_.plan;
  const plan::CaseSegment* s = selected(p);
  if (!s) {
    p.message = "Select the segment to move first (a row in Segments, or G).";
    return;
  }
  plan::OpMove m;
  m.segment = s->name;
  if (translate) {
    m.kind = plan::OpMove::Kind::Translate;
    m.translation_mm = Eigen::Vector3f(p.move_mm.data()).cast<double>();
    if (m.translation_mm.isZero()) {
      p.message = "Type the translation (mm) first.";
      return;
    }
  } else {
    m.rotation = plan::RotationKind(std::clamp(p.rotation_kind, 0, 2));
    if (p.rotate_by_landmarks) {
      m.kind = plan::OpMove::Kind::RotateLandmarks;
      m.center = p.rotate_center;
      m.target = p.rotate_target;
      m.displacement_mm = double(p.rotate_displacement_mm);
      if (p.rotate_along >= 0) m.along = plan::Axis(p.rotate_along);
      if (m.center.empty() || m.target.empty() || m.center == m.target) {
        p.message = "Choose the rotation centre R and a different target T.";
        return;
      }
      if (m.displacement_mm == 0) {
        p.message = "Type the target's displacement D (mm) first.";
        return;
      }
      if (m.along && *m.along == plan::rotation_axis(m.rotation)) {
        p.message = std::string("A ").append(plan::rotation_word(m.rotation)).append(" cannot displace along its own axis.");
        return;
      }
    } else {
      m.kind = plan::OpMove::Kind::RotateAngle;
      m.angle_deg = double(p.rotate_angle_deg);
      m.center = p.rotate_center;
      if (m.center.empty()) {
        p.message = "Choose the rotation centre R first.";
        return;
      }
      if (m.angle_deg == 0 || std::abs(m.angle_deg) > 180) {
        p.message = "Type an angle between -180 and 180 degrees first.";
        return;
      }
    }
  }
  p.nudge_op = size_t(-1);
  plan_push(m);
}

void Session::plan_nudge(int axis, float step_mm) {
  PlanState& p = state_.plan;
  const plan::CaseSegment* s = selected(p);
  if (!s) {
    p.message = "Select the segment to move first (a row in Segments, or G).";
    return;
  }
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  t[std::clamp(axis, 0, 2)] = double(step_mm);
  // The nudges of one segment in a row add up into the translate they started (one undo step).
  if (p.nudge_op + 1 == p.applied && p.applied == p.ops.size()) {
    if (auto* m = std::get_if<plan::OpMove>(&p.ops[p.nudge_op].op);
        m && m->kind == plan::OpMove::Kind::Translate && m->segment == s->name) {
      m->translation_mm += t;
      for (int a = 0; a < 3; ++a) m->translation_mm[a] = std::round(m->translation_mm[a] * 1e6) / 1e6;
      if (m->translation_mm.isZero()) {
        p.ops.pop_back();
        p.applied = p.ops.size();
        p.nudge_op = size_t(-1);
      }
      replay_plan();
      return;
    }
  }
  plan::OpMove m;
  m.segment = s->name;
  m.translation_mm = t;
  plan_push(m);
  p.nudge_op = p.applied - 1;
}

void Session::plan_load_table() {
  PlanState& p = state_.plan;
  if (p.plan_table_path.empty()) {
    p.message = "Type the plan table's file (CSV: landmark,dx,dy,dz) first.";
    return;
  }
  plan::OpPlanTable t;
  t.path = std::filesystem::absolute(p.plan_table_path).lexically_normal().string();
  t.tolerance_mm = std::clamp(double(p.plan_tolerance_mm), 0.01, 10.0);
  plan_push(t);
}

void Session::plan_push(plan::Op op) { plan_push_all({std::move(op)}); }

void Session::plan_push_all(std::vector<plan::Op> ops) {
  PlanState& p = state_.plan;
  if (!state_.case_data.volume) {
    p.message = "Open a case first.";
    return;
  }
  if (ops.empty()) return;
  p.ops.resize(p.applied);
  // Cuts act on the bone label volume: the first one brings the threshold the surface was made at.
  const bool needs_labels = std::any_of(ops.begin(), ops.end(), [](const plan::Op& op) {
    return std::holds_alternative<plan::OpCutPlane>(op) || std::holds_alternative<plan::OpCutCurve>(op) ||
           std::holds_alternative<plan::OpSplit>(op) || std::holds_alternative<plan::OpTemplate>(op);
  });
  const bool has_threshold = std::any_of(p.ops.begin(), p.ops.end(), [](const plan::Operation& o) {
    return std::holds_alternative<plan::OpThreshold>(o.op);
  });
  if (needs_labels && !has_threshold) {
    plan::OpThreshold t;
    t.lo_hu = state_.case_data.bone_iso_hu;
    t.resample_mm = std::max(0.0, double(p.resample_mm));
    p.ops.push_back({t, 0});
  }
  for (auto& op : ops) p.ops.push_back({std::move(op), 0});
  p.applied = p.ops.size();
  replay_plan();
}

void Session::plan_apply_template(const plan::OpTemplate& t) {
  PlanState& p = state_.plan;
  // Expanded now, from the landmarks placed so far, into ordinary cuts: each one is then in the
  // history like any other, to undo, or to retype in the plane fields and cut again.
  plan::LandmarkSet none;
  const plan::LandmarkSet& lm = p.result ? p.result->landmarks : none;
  std::vector<plan::Op> cuts;
  try {
    cuts = plan::expand_template(t, lm);
  } catch (const std::exception& e) {
    p.message = e.what();
    return;
  }
  std::string names;
  for (const auto& c : cuts) {
    if (const auto* pl = std::get_if<plan::OpCutPlane>(&c)) names += (names.empty() ? "" : ", ") + pl->name;
    if (const auto* cu = std::get_if<plan::OpCutCurve>(&c)) names += (names.empty() ? "" : ", ") + cu->name;
  }
  plan_push_all(std::move(cuts));
  p.message = std::string(plan::template_word(t.kind)).append(": added ").append(names);
}

void Session::plan_undo() {
  if (state_.plan.applied == 0) return;
  --state_.plan.applied;
  replay_plan();
}

void Session::plan_redo() {
  if (state_.plan.applied >= state_.plan.ops.size()) return;
  ++state_.plan.applied;
  replay_plan();
}

void Session::plan_load(const std::string& path) {
  try {
    auto ops = plan::parse_script(read_whole_file(path));
    state_.plan.ops = std::move(ops);
    state_.plan.applied = state_.plan.ops.size();
    // Relative files in the script (plan tables, meshes, landmark files) are the script's neighbours.
    state_.plan.base_dir = std::filesystem::absolute(path).parent_path().lexically_normal().string();
    state_.plan.message = "Loaded " + path;
    replay_plan();
  } catch (const std::exception& e) {
    state_.plan.message = std::string("Not loaded: ") + e.what();
  }
}

void Session::plan_save(const std::string& path) {
  try {
    std::vector<plan::Operation> applied(state_.plan.ops.begin(), state_.plan.ops.begin() + long(state_.plan.applied));
    write_file_atomic(path, plan::to_script(applied));
    state_.plan.script_path = path;  // the saved plan the autosave is compared with
    state_.plan.message = "Saved " + std::to_string(applied.size()) + " operations to " + path;
  } catch (const std::exception& e) {
    state_.plan.message = std::string("Not saved: ") + e.what();
  }
}

void Session::replay_plan() {
  auto volume = state_.case_data.volume;
  if (!volume) return;
  plan_autosave();  // every change replays: the history is on disk before the replay starts
  const size_t applied = state_.plan.applied;
  std::vector<plan::Operation> ops(state_.plan.ops.begin(), state_.plan.ops.begin() + long(applied));
  const std::string path = state_.case_data.path;
  std::shared_ptr<const plan::CaseResult> previous = state_.plan.result;
  const std::string base_dir = state_.plan.base_dir;
  start_job("Replaying the plan", [this, volume, ops, applied, path, previous, base_dir](Progress& progress) {
    plan::ReplayOptions opt;
    opt.volume = volume;
    opt.volume_path = path;
    opt.progress = &progress;
    opt.reuse = previous;  // moves and landmarks replay without redoing the cuts and surfaces
    opt.base_dir = base_dir;
    try {
      auto r = std::make_shared<const plan::CaseResult>(plan::replay(ops, opt));
      post([this, r, applied] { apply_plan_result(r, applied); });
    } catch (const plan::ScriptError& e) {
      const std::string msg = e.what();
      post([this, msg] { state_.plan.message = "Plan error: " + msg; });
    }
  });
}

void Session::apply_plan_result(std::shared_ptr<const plan::CaseResult> r, size_t applied) {
  if (applied != state_.plan.applied) return;  // a newer replay is on its way
  PlanState& p = state_.plan;
  // The same segments as before (a move, a landmark): keep their visibility, opacity and uploads.
  const bool same_segments = p.result && p.result->segments.size() == r->segments.size() &&
                             std::equal(r->segments.begin(), r->segments.end(), p.result->segments.begin(),
                                        [](const plan::CaseSegment& a, const plan::CaseSegment& b) { return a.mesh == b.mesh && a.name == b.name; });
  std::map<const Mesh*, gfx::MeshId> gpu;
  std::map<const Mesh*, int> pick;
  segment_gpu_.clear();
  segment_pick_.clear();
  for (const auto& s : r->segments) {
    const Mesh* m = s.mesh.get();
    gfx::MeshId id = -1;
    int pk = -1;
    if (m) {
      if (auto it = segment_gpu_cache_.find(m); it != segment_gpu_cache_.end()) id = it->second;
      else id = renderer_.upload(*m);
      if (auto it = segment_pick_cache_.find(m); it != segment_pick_cache_.end()) pk = it->second;
      else pk = picker_.add_mesh(*m);
      gpu[m] = id;
      pick[m] = pk;
      picker_.set_transform(pk, s.T_plan_init.matrix().cast<float>());
      picker_.set_visible(pk, true);
    }
    segment_gpu_.push_back(id);
    segment_pick_.push_back(pk);
  }
  for (const auto& [m, id] : segment_gpu_cache_)
    if (!gpu.count(m)) renderer_.release(id);
  for (const auto& [m, id] : segment_pick_cache_)
    if (!pick.count(m)) picker_.remove(id);
  segment_gpu_cache_ = std::move(gpu);
  segment_pick_cache_ = std::move(pick);
  p.result = r;
  // Standard views in the case's anatomical axes (the NHP's once it has one): the CT-axis
  // convention of Camera::set_view, x patient left, y posterior, z superior, in the world (CT) frame.
  const Eigen::Matrix3d view_frame = view_frame_of(r->frame.T_anat_ct.linear());
  state_.view.camera.view_frame = view_frame.cast<float>();
  for (auto& sl : state_.view.slices) sl.frame = view_frame.cast<float>();
  if (!same_segments) {
    p.segment_visible.assign(r->segments.size(), true);
    p.segment_opacity.assign(r->segments.size(), 1.0f);
  }
  // Picks go to the segments when there are any (the whole-bone surface is hidden then).
  if (bone_pick_ >= 0) picker_.set_visible(bone_pick_, segment_pick_.empty() || std::all_of(segment_pick_.begin(), segment_pick_.end(), [](int k) { return k < 0; }));
  if (p.selected_segment >= int(r->segments.size())) p.selected_segment = -1;
  p.message = r->report.empty() ? "Plan replayed" : r->report.back();
}

}  // namespace og::app

namespace og::app {

void Session::nudge_plane(float offset_mm, float tilt_a_deg, float tilt_b_deg, bool move) {
  PlanState& p = state_.plan;
  Eigen::Vector3f n(p.cut_normal.data());
  if (n.norm() < 1e-6f) return;
  n.normalize();
  if (move) {
    const Eigen::Vector3f c = Eigen::Vector3f(p.cut_point_mm.data()) + offset_mm * n;
    for (int i = 0; i < 3; ++i) p.cut_point_mm[size_t(i)] = c[i];
  } else {
    const Eigen::Vector3f u = n.unitOrthogonal(), v = n.cross(u);
    n = (Eigen::AngleAxisf(float(deg_to_rad(tilt_a_deg)), u) * Eigen::AngleAxisf(float(deg_to_rad(tilt_b_deg)), v) * n).normalized();
    for (int i = 0; i < 3; ++i) p.cut_normal[size_t(i)] = n[i];
  }
  p.preview_cut = true;
}

}  // namespace og::app

// ---- Autosave of the plan history and the case line ---------------------------------------------

namespace og::app {
namespace {

/// A file's modification time in ns since the epoch; nullopt when it does not exist.
std::optional<std::int64_t> mtime_ns(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return std::nullopt;
  return std::int64_t(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
}

}  // namespace

std::string case_summary_text(const CaseData& c, bool show_identifiers) {
  std::string s = std::filesystem::path(c.path).filename().string();
  if (show_identifiers && c.volume) {
    const Volume& v = *c.volume;
    if (!v.patient_name.empty()) s.append("\npatient ").append(v.patient_name);
    if (!v.patient_id.empty()) s.append("\npatient ID ").append(v.patient_id);
  }
  return s;
}

void Session::plan_check_autosave() {
  PlanState& p = state_.plan;
  if (p.autosave_checked || !state_.case_data.volume) return;
  p.autosave_checked = true;
  p.autosave_path = state_.autosave_dir.empty() ? "" : plan::autosave_file(state_.autosave_dir, state_.case_data.path);
  if (p.autosave_path.empty()) return;
  const auto autosaved = mtime_ns(p.autosave_path);
  if (!autosaved) return;
  const auto saved = mtime_ns(p.script_path);
  if (saved && *saved >= *autosaved) return;  // the saved plan is newer: nothing unsaved
  try {
    const plan::PlanHistory a = plan::read_plan_history(p.autosave_path);
    if (a.ops.empty()) return;
    p.recover_ops = a.ops.size();
    const std::time_t t = std::time_t(*autosaved / 1000000000);
    std::tm tm{};
    localtime_r(&t, &tm);
    char when[32];
    std::strftime(when, sizeof when, "%Y-%m-%d %H:%M:%S", &tm);
    p.recover_time = when;
  } catch (const std::exception& e) {
    p.autosave_error = std::string("Autosave not readable: ").append(e.what());
  }
}

void Session::plan_autosave() {
  plan_check_autosave();
  PlanState& p = state_.plan;
  // While the recovery is offered the old autosave is the only copy of that work: keep it.
  if (p.autosave_path.empty() || p.recover_ops) return;
  try {
    plan::write_plan_history(p.autosave_path, {p.ops, p.applied, p.base_dir});
    p.autosave_error.clear();
  } catch (const std::exception& e) {
    p.autosave_error = std::string("Autosave failed: ").append(e.what());
  }
}

void Session::plan_recover() {
  PlanState& p = state_.plan;
  if (!p.recover_ops) return;
  try {
    plan::PlanHistory a = plan::read_plan_history(p.autosave_path);
    p.recover_ops.reset();
    p.ops = std::move(a.ops);
    p.applied = a.applied;
    p.base_dir = a.base_dir;
    p.nudge_op = size_t(-1);
    p.message = std::string("Recovered ").append(std::to_string(p.ops.size())).append(" operations (")
                    .append(std::to_string(p.applied)).append(" applied) from the autosave of ").append(p.recover_time);
    replay_plan();
  } catch (const std::exception& e) {
    p.recover_ops.reset();
    p.message = std::string("Not recovered: ").append(e.what());
  }
}

void Session::plan_discard_autosave() {
  PlanState& p = state_.plan;
  if (!p.recover_ops) return;
  p.recover_ops.reset();
  std::error_code ec;
  std::filesystem::remove(p.autosave_path, ec);
  p.message = ec ? std::string("Autosave not removed: ").append(ec.message()) : "Discarded the unsaved plan";
}

}  // namespace og::app
