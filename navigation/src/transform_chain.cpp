// The tracking transform chain (thesis eq. 12-15) and the discrepancy to the plan; the derivation
// is in navigation/transform_chain.h.
#include "navigation/transform_chain.h"

#include <cmath>
#include <cstdio>
#include <limits>

#include "engine/frames.h"
#include "engine/error.h"

namespace og::nav {
namespace {

/// True when T is finite with a proper rotation (|R^T R - I| <= 1e-6, det R > 0) and last row 0 0 0 1.
bool is_rigid(const Eigen::Isometry3d& T) {
  const Eigen::Matrix4d& m = T.matrix();
  if (!m.allFinite()) return false;
  if (m(3, 0) != 0 || m(3, 1) != 0 || m(3, 2) != 0 || m(3, 3) != 1) return false;
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() <= 1e-6 && R.determinant() > 0;
}

void require_rigid(const Eigen::Isometry3d& T, const char* name) {
  if (!is_rigid(T)) throw ArgumentError(std::string(name).append(": not a rigid, finite transform"));
}

/// Milliseconds with one decimal.
std::string ms_text(std::int64_t ns) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.1f ms", static_cast<double>(ns) * 1e-6);
  return buf;
}

/// Appends "<tool>: <problem>" to `reason` when `s` cannot be used at now_ns.
void check_sample(const std::optional<PoseSample>& s, const char* tool, std::int64_t now_ns, std::int64_t max_age_ns,
                  std::string& reason) {
  const std::string problem = pose_problem(s, now_ns, max_age_ns);
  if (problem.empty()) return;
  if (!reason.empty()) reason.append("; ");
  reason.append(tool).append(": ").append(problem);
}

/// Angle of a rotation matrix in degrees, in [0, 180], robust near 0 and 180.
double rotation_angle_deg(const Eigen::Matrix3d& R) {
  const Eigen::Vector3d axis_sin(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));  // 2 sin(a) u
  const double cos_a = (R.trace() - 1) * 0.5;
  return rad_to_deg(std::atan2(0.5 * axis_sin.norm(), cos_a));
}

}  // namespace

Eigen::Isometry3d ct_from_registration_marker(const Eigen::Isometry3d& T_ct_tracker,
                                              const Eigen::Isometry3d& T_tracker_maxR) {
  return T_ct_tracker * T_tracker_maxR;
}

PoseSample pose_sample(const TrackerSample& sample) {
  PoseSample p;
  p.T_tracker_tool.matrix() = sample.T_tracker_tool_matrix();
  p.host_time_ns = sample.host_time_ns;
  p.status = sample.status;
  return p;
}

bool status_gives_pose(ToolStatus status) noexcept {
  return status == ToolStatus::Ok || status == ToolStatus::PartiallyOutOfVolume;
}

std::string pose_problem(const std::optional<PoseSample>& s, std::int64_t now_ns, std::int64_t max_age_ns) {
  if (!s) return "no sample";
  if (s->status == ToolStatus::Missing) return "not visible";
  if (s->status == ToolStatus::OutOfVolume) return "out of the tracking volume";
  if (s->status == ToolStatus::Disabled) return "not enabled on the tracker";
  if (!is_rigid(s->T_tracker_tool)) return "pose not rigid or not finite";
  const std::int64_t age_ns = now_ns - s->host_time_ns;
  if (age_ns > max_age_ns)
    return std::string("sample ").append(ms_text(age_ns)).append(" old (limit ").append(ms_text(max_age_ns)).append(")");
  if (-age_ns > max_age_ns)
    return std::string("sample ").append(ms_text(-age_ns)).append(" in the future (limit ").append(ms_text(max_age_ns)).append(")");
  return "";
}

Eigen::Isometry3d relative_pose(const Eigen::Isometry3d& T_tracker_a, const Eigen::Isometry3d& T_tracker_b) {
  return T_tracker_a.inverse(Eigen::Isometry) * T_tracker_b;
}

Eigen::Isometry3d ChainCalibration::T_maxR_maxPi() const { return T_maxR_head * T_head_maxPi; }
Eigen::Isometry3d ChainCalibration::T_ct_maxPi() const { return T_ct_maxR * T_maxR_head * T_head_maxPi; }
Eigen::Isometry3d ChainCalibration::T_ct_head() const { return T_ct_maxR * T_maxR_head; }

ChainCalibration calibrate_chain(const Eigen::Isometry3d& T_ct_tracker, const Eigen::Isometry3d& T_tracker_maxR_reg,
                                 const Eigen::Isometry3d& T_tracker_head_reg, const Eigen::Isometry3d& T_tracker_head_init,
                                 const Eigen::Isometry3d& T_tracker_maxPi_init) {
  require_rigid(T_ct_tracker, "T_ct_tracker");
  require_rigid(T_tracker_maxR_reg, "T_tracker_maxR (registration)");
  require_rigid(T_tracker_head_reg, "T_tracker_head (registration)");
  require_rigid(T_tracker_head_init, "T_tracker_head (init)");
  require_rigid(T_tracker_maxPi_init, "T_tracker_maxPi (init)");
  ChainCalibration c;
  c.T_ct_maxR = ct_from_registration_marker(T_ct_tracker, T_tracker_maxR_reg);  // eq. 12
  c.T_maxR_head = relative_pose(T_tracker_maxR_reg, T_tracker_head_reg);
  c.T_head_maxPi = relative_pose(T_tracker_head_init, T_tracker_maxPi_init);
  return c;
}

Eigen::Isometry3d ct_from_current_marker(const ChainCalibration& c, const Eigen::Isometry3d& T_tracker_head,
                                         const Eigen::Isometry3d& T_tracker_maxP) {
  return c.T_ct_head() * relative_pose(T_tracker_head, T_tracker_maxP);
}

Eigen::Isometry3d segment_move_now(const ChainCalibration& c, const Eigen::Isometry3d& T_tracker_head,
                                   const Eigen::Isometry3d& T_tracker_maxP) {
  return ct_from_current_marker(c, T_tracker_head, T_tracker_maxP) * c.T_ct_maxPi().inverse(Eigen::Isometry);
}

TransformChain::TransformChain(const ChainCalibration& calibration, const plan::NavigationPlan& plan,
                               const std::string& segment, const ChainOptions& options,
                               const std::optional<Eigen::Vector3d>& reference_initial_ct_mm)
    : calibration_(calibration), options_(options) {
  require_rigid(calibration.T_ct_maxR, "T_ct_maxR");
  require_rigid(calibration.T_maxR_head, "T_maxR_head");
  require_rigid(calibration.T_head_maxPi, "T_head_maxPi");
  if (options.max_age_ns <= 0) throw ArgumentError("max_age_ns: must be positive");
  const plan::NavigationSegment* s = plan.find_segment(segment);
  if (!s) throw ArgumentError(std::string("segment \"").append(segment).append("\": not in the plan"));
  require_rigid(s->T_plan_init, "T_plan_init");
  require_rigid(plan.frame.T_anat_ct, "T_anat_ct");
  T_plan_init_ = s->T_plan_init;
  R_anat_ct_ = plan.frame.T_anat_ct.linear();
  for (const plan::PointOfInterest& p : plan.points)
    if (p.segment == segment) points_.push_back(p);
  if (reference_initial_ct_mm) {
    if (!reference_initial_ct_mm->allFinite()) throw ArgumentError("reference point: not finite");
    reference_initial_ct_mm_ = *reference_initial_ct_mm;
  } else {
    reference_initial_ct_mm_ = Eigen::Vector3d::Zero();
    for (const plan::PointOfInterest& p : points_) reference_initial_ct_mm_ += p.initial_ct_mm;
    if (!points_.empty()) reference_initial_ct_mm_ /= static_cast<double>(points_.size());
  }
}

ChainResult TransformChain::evaluate(const std::optional<PoseSample>& head, const std::optional<PoseSample>& maxilla,
                                     std::int64_t now_ns) const {
  ChainResult result;
  check_sample(head, "head marker", now_ns, options_.max_age_ns, result.reason);
  check_sample(maxilla, "maxilla marker", now_ns, options_.max_age_ns, result.reason);
  if (!result.reason.empty()) return result;

  ChainReading r = reading_of(relative_pose(head->T_tracker_tool, maxilla->T_tracker_tool));
  if (!r.T_now_init.matrix().allFinite()) {
    result.reason = "chain: non-finite result";
    return result;
  }
  result.reading = std::move(r);
  return result;
}

ChainReading TransformChain::reading_of(const Eigen::Isometry3d& T_head_maxP) const {
  require_rigid(T_head_maxP, "T_head_maxP");
  ChainReading r;
  r.T_ct_maxP = calibration_.T_ct_head() * T_head_maxP;  // eq. 15
  r.T_now_init = r.T_ct_maxP * calibration_.T_ct_maxPi().inverse(Eigen::Isometry);
  r.points.reserve(points_.size());
  for (const plan::PointOfInterest& p : points_) {
    PointDiscrepancy d;
    d.name = p.name;
    d.current_ct_mm = r.T_now_init * p.initial_ct_mm;
    d.planned_ct_mm = p.planned_ct_mm;
    const Eigen::Vector3d delta_ct = d.current_ct_mm - d.planned_ct_mm;
    d.delta_anat_mm = R_anat_ct_ * delta_ct;
    d.distance_mm = delta_ct.norm();
    r.points.push_back(std::move(d));
  }
  SegmentResidual& res = r.residual;
  res.T_now_plan = r.T_now_init * T_plan_init_.inverse(Eigen::Isometry);
  res.reference_planned_ct_mm = T_plan_init_ * reference_initial_ct_mm_;
  const Eigen::Vector3d delta_ct = r.T_now_init * reference_initial_ct_mm_ - res.reference_planned_ct_mm;
  res.translation_anat_mm = R_anat_ct_ * delta_ct;
  res.translation_mm = delta_ct.norm();
  res.rotation_deg = rotation_angle_deg(res.T_now_plan.linear());
  return r;
}

}  // namespace og::nav
