// Plan mode's controller, its segment actions: select, colour, name, join, move (typed, rotated
// by landmarks or an angle, nudged) and the plan table; each one a plan operation.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "plan_controller.h"
#include "planning/landmarks.h"

namespace og::app {
namespace {

const plan::CaseSegment* selected(const PlanState& p) {
  if (!p.result || p.selected_segment < 0 || size_t(p.selected_segment) >= p.result->segments.size()) return nullptr;
  return &p.result->segments[size_t(p.selected_segment)];
}

}  // namespace

bool PlanController::segment_name_ok(const std::string& name) {
  const std::string problem = name.empty() ? "type a name" : plan::landmark_name_problem(name);
  if (!problem.empty()) p_.message = "Segment name: " + problem;
  return problem.empty();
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

// ---- Segments -----------------------------------------------------------------------------------

void PlanController::select_step(int step) {
  const int n = p_.result ? int(p_.result->segments.size()) : 0;
  if (n == 0) return;
  p_.selected_segment = p_.selected_segment < 0 ? (step > 0 ? 0 : n - 1) : ((p_.selected_segment + step) % n + n) % n;
  p_.segment_name_field = p_.result->segments[size_t(p_.selected_segment)].name;
}

void PlanController::color_selected(const Eigen::Vector3f& rgb, const PlanContext& c) {
  const plan::CaseSegment* s = selected(p_);
  if (!s) {
    p_.message = "Select a segment first (click its row).";
    return;
  }
  plan::OpColor op;
  op.segment = s->name;
  // Three decimals: a readable script line, finer than a screen shows.
  for (int a = 0; a < 3; ++a) op.rgb[a] = std::round(std::clamp(double(rgb[a]), 0.0, 1.0) * 1000.0) / 1000.0;
  if ((op.rgb.cast<float>() - s->color).cwiseAbs().maxCoeff() < 5e-4f) return;
  push({op}, c);
}

void PlanController::name_selected(const PlanContext& c) {
  const plan::CaseSegment* s = selected(p_);
  if (!s) {
    p_.message = "Select a segment first (click its row).";
    return;
  }
  const std::string name = p_.segment_name_field;
  if (!segment_name_ok( name)) return;
  if (s->name == name) return;
  if (s->name != "segment-" + std::to_string(s->label)) {
    p_.message = "'" + s->name + "' is already named: undo its name operation to rename it.";
    return;
  }
  for (const auto& o : p_.result->segments)
    if (o.name == name) {
      p_.message = "A segment is already named '" + name + "'.";
      return;
    }
  const auto at = point_on_segment(*p_.result, size_t(p_.selected_segment));
  if (!at) {
    p_.message = "An imported segment keeps the name it was imported with.";
    return;
  }
  plan::OpName n;
  n.segment = name;
  n.by = plan::OpName::By::Point;
  n.p_mm = *at;
  push({n}, c);
}

void PlanController::join_selected(const PlanContext& c) {
  const plan::CaseSegment* s = selected(p_);
  if (!s) {
    p_.message = "Select the segment to join first (click its row).";
    return;
  }
  const std::string into = p_.join_into_field;
  const auto& segs = p_.result->segments;
  const bool found = std::any_of(segs.begin(), segs.end(), [&](const plan::CaseSegment& o) { return !o.imported && o.name == into; });
  if (!found || into == s->name) {
    p_.message = found ? "A segment cannot join itself." : "No bone segment is named '" + into + "' (name it first).";
    return;
  }
  const auto at = point_on_segment(*p_.result, size_t(p_.selected_segment));
  if (!at) {
    p_.message = "An imported segment cannot be joined.";
    return;
  }
  plan::OpJoin j;
  j.segment = into;
  j.by = plan::OpName::By::Point;
  j.p_mm = *at;
  push({j}, c);
}

// ---- Moves --------------------------------------------------------------------------------------

void PlanController::move_selected(bool translate, const PlanContext& c) {
  const plan::CaseSegment* s = selected(p_);
  if (!s) {
    p_.message = "Select the segment to move first (a row in Segments, or G).";
    return;
  }
  plan::OpMove m;
  m.segment = s->name;
  if (translate) {
    m.kind = plan::OpMove::Kind::Translate;
    m.translation_mm = Eigen::Vector3f(p_.move_mm.data()).cast<double>();
    if (m.translation_mm.isZero()) {
      p_.message = "Type the translation (mm) first.";
      return;
    }
  } else {
    m.rotation = plan::RotationKind(std::clamp(p_.rotation_kind, 0, 2));
    if (p_.rotate_by_landmarks) {
      m.kind = plan::OpMove::Kind::RotateLandmarks;
      m.center = p_.rotate_center;
      m.target = p_.rotate_target;
      m.displacement_mm = double(p_.rotate_displacement_mm);
      if (p_.rotate_along >= 0) m.along = plan::Axis(p_.rotate_along);
      if (m.center.empty() || m.target.empty() || m.center == m.target) {
        p_.message = "Choose the rotation centre R and a different target T.";
        return;
      }
      if (m.displacement_mm == 0) {
        p_.message = "Type the target's displacement D (mm) first.";
        return;
      }
      if (m.along && *m.along == plan::rotation_axis(m.rotation)) {
        p_.message = std::string("A ").append(plan::rotation_word(m.rotation)).append(" cannot displace along its own axis.");
        return;
      }
    } else {
      m.kind = plan::OpMove::Kind::RotateAngle;
      m.angle_deg = double(p_.rotate_angle_deg);
      m.center = p_.rotate_center;
      if (m.center.empty()) {
        p_.message = "Choose the rotation centre R first.";
        return;
      }
      if (m.angle_deg == 0 || std::abs(m.angle_deg) > 180) {
        p_.message = "Type an angle between -180 and 180 degrees first.";
        return;
      }
    }
  }
  p_.nudge_op = size_t(-1);
  push({m}, c);
}

void PlanController::nudge(int axis, float step_mm, const PlanContext& c) {
  const plan::CaseSegment* s = selected(p_);
  if (!s) {
    p_.message = "Select the segment to move first (a row in Segments, or G).";
    return;
  }
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  t[std::clamp(axis, 0, 2)] = double(step_mm);
  // The nudges of one segment in a row add up into the translate they started (one undo step).
  if (p_.nudge_op + 1 == p_.applied && p_.applied == p_.ops.size()) {
    if (auto* m = std::get_if<plan::OpMove>(&p_.ops[p_.nudge_op].op);
        m && m->kind == plan::OpMove::Kind::Translate && m->segment == s->name) {
      m->translation_mm += t;
      for (int a = 0; a < 3; ++a) m->translation_mm[a] = std::round(m->translation_mm[a] * 1e6) / 1e6;
      if (m->translation_mm.isZero()) {
        p_.ops.pop_back();
        p_.applied = p_.ops.size();
        p_.nudge_op = size_t(-1);
      }
      replay(c);
      return;
    }
  }
  plan::OpMove m;
  m.segment = s->name;
  m.translation_mm = t;
  push({m}, c);
  if (c.volume) p_.nudge_op = p_.applied - 1;
}

void PlanController::load_table(const PlanContext& c) {
  if (p_.plan_table_path.empty()) {
    p_.message = "Type the plan table's file (CSV: landmark,dx,dy,dz) first.";
    return;
  }
  plan::OpPlanTable t;
  t.path = std::filesystem::absolute(p_.plan_table_path).lexically_normal().string();
  t.tolerance_mm = std::clamp(double(p_.plan_tolerance_mm), 0.01, 10.0);
  push({t}, c);
}

}  // namespace og::app
