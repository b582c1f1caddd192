#pragma once
// The tracking transform chain of the thesis (eq. 12-15) and the discrepancy of the tracked bone
// segment (the maxilla) to the plan.
//
// Frames (every T_a_b maps points of frame b into frame a, millimetres):
//   CT       the CT frame (DICOM patient LPS). It is fixed to the skull: the head marker does not
//            move in it, and a bone segment that has not been moved is at its CT position.
//   Tracker  the tracking camera.
//   Head     the head reference marker, screwed to the skull.
//   Max_R    the maxilla marker on the registration splint / registration body, at registration.
//   Max_Pi   the maxilla marker on the intermediate splint, at the start of tracking (before the
//            osteotomy: the maxilla is still where the CT shows it).
//   Max_P    the same marker now (it moves with the maxilla segment).
//
// Calibration (once, before the osteotomy):
//   eq. 12  T_ct_maxR   = T_ct_tracker * T_tracker_maxR(reg)
//           T_maxR_head = T_tracker_maxR(reg)^-1 * T_tracker_head(reg)    (one instant: constant)
//           T_head_maxPi = T_tracker_head(init)^-1 * T_tracker_maxPi(init) (one instant)
//   eq. 13  T_maxR_maxPi = T_maxR_head * T_head_maxPi
//   eq. 14  T_ct_maxPi  = T_ct_maxR * T_maxR_head * T_head_maxPi
//   T_ct_head = T_ct_maxR * T_maxR_head is where the head marker is in the CT frame.
//
// Live (eq. 15), from the latest head and maxilla samples:
//   T_head_maxP  = T_tracker_head(now)^-1 * T_tracker_maxP(now)     (patient motion cancels here)
//   T_maxPi_maxP = T_head_maxPi^-1 * T_head_maxP                    the marker's move since init,
//                                                                   in the initial marker frame
//   eq. 15  T_ct_maxP = T_ct_maxPi * T_maxPi_maxP = T_ct_head * T_head_maxP
// The marker is rigid with the bone, so a bone point's marker coordinates are constant:
//   p_maxPi = T_ct_maxPi^-1 * p_ct(initial)  and  p_ct(now) = T_ct_maxP * p_maxPi, hence
//   T_now_init = T_ct_maxP * T_ct_maxPi^-1 = T_ct_maxPi * T_maxPi_maxP * T_ct_maxPi^-1,
// the segment's current displacement in the CT frame, the live counterpart of the plan's
// T_plan_init (a point at p in the initial position is now at T_now_init * p).
//
// Discrepancy = current - planned: per point of interest p_now - p_planned, in the anatomical frame
// (R_anat_ct * (p_now - p_planned): with the CT-derived frame +x right, +y anterior, +z superior),
// and its length; for the segment, the residual move T_now_plan = T_now_init * T_plan_init^-1
// (planned position -> current position, CT frame): its rotation angle, and its translation at
// the segment's reference point (see TransformChain), i.e. where that point is now minus where
// the plan puts it.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "navigation/tracker_sample.h"
#include "planning/navigation_plan.h"

namespace og::nav {

/// Eq. 12: the registration marker's pose in the CT frame, T_ct_maxR = T_ct_tracker * T_tracker_maxR.
Eigen::Isometry3d ct_from_registration_marker(const Eigen::Isometry3d& T_ct_tracker,
                                              const Eigen::Isometry3d& T_tracker_maxR);

/// The pose of marker b relative to marker a from one instant's samples: T_a_b = T_tracker_a^-1 * T_tracker_b.
Eigen::Isometry3d relative_pose(const Eigen::Isometry3d& T_tracker_a, const Eigen::Isometry3d& T_tracker_b);

/// The constant part of the chain, named by its frames (header comment).
struct ChainCalibration {
  Eigen::Isometry3d T_ct_maxR = Eigen::Isometry3d::Identity();    ///< eq. 12
  Eigen::Isometry3d T_maxR_head = Eigen::Isometry3d::Identity();  ///< head marker in the registration-marker frame
  Eigen::Isometry3d T_head_maxPi = Eigen::Isometry3d::Identity(); ///< intermediate-splint marker in the head frame, at init

  /// Eq. 13: T_maxR_maxPi = T_maxR_head * T_head_maxPi.
  Eigen::Isometry3d T_maxR_maxPi() const;
  /// Eq. 14: T_ct_maxPi = T_ct_maxR * T_maxR_head * T_head_maxPi (the marker at init, CT frame).
  Eigen::Isometry3d T_ct_maxPi() const;
  /// The head marker in the CT frame: T_ct_head = T_ct_maxR * T_maxR_head.
  Eigen::Isometry3d T_ct_head() const;
};

/// Builds the calibration step by step: eq. 12 from the registration and the registration-marker
/// sample, T_maxR_head from the head and registration-marker samples taken at registration (one
/// instant), T_head_maxPi from the head and intermediate-splint marker samples taken at the start
/// of tracking (one instant). Throws og::ArgumentError when a transform is not rigid and finite.
ChainCalibration calibrate_chain(const Eigen::Isometry3d& T_ct_tracker, const Eigen::Isometry3d& T_tracker_maxR_reg,
                                 const Eigen::Isometry3d& T_tracker_head_reg, const Eigen::Isometry3d& T_tracker_head_init,
                                 const Eigen::Isometry3d& T_tracker_maxPi_init);

/// Eq. 15: the maxilla marker now, in the CT frame: T_ct_maxP = T_ct_head * T_tracker_head^-1 * T_tracker_maxP.
Eigen::Isometry3d ct_from_current_marker(const ChainCalibration& c, const Eigen::Isometry3d& T_tracker_head,
                                         const Eigen::Isometry3d& T_tracker_maxP);

/// Eq. 15 as a bone move: T_now_init = T_ct_maxP * T_ct_maxPi^-1 (header comment), CT frame.
Eigen::Isometry3d segment_move_now(const ChainCalibration& c, const Eigen::Isometry3d& T_tracker_head,
                                   const Eigen::Isometry3d& T_tracker_maxP);

/// One tool's latest sample: its pose in the tracker frame, the host time it was received, its
/// status (Ok and PartiallyOutOfVolume poses are used; Missing, OutOfVolume, Disabled are not).
struct PoseSample {
  Eigen::Isometry3d T_tracker_tool = Eigen::Isometry3d::Identity();
  std::int64_t host_time_ns = 0;  ///< host clock (the clock `now_ns` is read from)
  ToolStatus status = ToolStatus::Ok;
};

/// The PoseSample of a tracker sample.
PoseSample pose_sample(const TrackerSample& sample);

/// True for the statuses whose pose may be used: Ok and PartiallyOutOfVolume.
bool status_gives_pose(ToolStatus status) noexcept;

/// The freshness rule, the one every caller uses (the chain, the guidance session, the tool table,
/// the 3D view): why `s` cannot be used as a current pose at host time now_ns, or "" when it can.
/// Problems: "no sample", "not visible", "out of the tracking volume", "not enabled on the
/// tracker", "pose not rigid or not finite", "sample 150.0 ms old (limit 100.0 ms)", "sample
/// 150.0 ms in the future (limit 100.0 ms)".
std::string pose_problem(const std::optional<PoseSample>& s, std::int64_t now_ns, std::int64_t max_age_ns);

/// Limits on the live samples.
struct ChainOptions {
  /// A sample older than this relative to now (or newer by more than this) makes the result invalid.
  std::int64_t max_age_ns = 100'000'000;
};

/// One point of interest of the tracked segment, now and in the plan.
struct PointDiscrepancy {
  std::string name;
  Eigen::Vector3d current_ct_mm = Eigen::Vector3d::Zero();  ///< T_now_init * initial_ct_mm
  Eigen::Vector3d planned_ct_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d delta_anat_mm = Eigen::Vector3d::Zero();  ///< R_anat_ct * (current - planned): dx, dy, dz
  double distance_mm = 0;                                   ///< |current - planned|
};

/// The 6-DOF residual of the segment, T_now_plan = T_now_init * T_plan_init^-1 (CT frame).
struct SegmentResidual {
  Eigen::Isometry3d T_now_plan = Eigen::Isometry3d::Identity();
  Eigen::Vector3d reference_planned_ct_mm = Eigen::Vector3d::Zero();  ///< the reference point where the plan puts it
  Eigen::Vector3d translation_anat_mm = Eigen::Vector3d::Zero();      ///< R_anat_ct * (reference now - reference planned)
  double translation_mm = 0;                                          ///< |reference now - reference planned|
  double rotation_deg = 0;                                            ///< angle of R_now_plan, in [0, 180]
};

/// A live reading with numbers that are current.
struct ChainReading {
  Eigen::Isometry3d T_ct_maxP = Eigen::Isometry3d::Identity();   ///< eq. 15, the marker now
  Eigen::Isometry3d T_now_init = Eigen::Isometry3d::Identity();  ///< the segment's move from its CT position
  std::vector<PointDiscrepancy> points;                          ///< the segment's points, in plan order
  SegmentResidual residual;
};

/// The result of one evaluation: a reading, or none and the reason why.
struct ChainResult {
  std::optional<ChainReading> reading;  ///< empty when invalid: no number that looks current
  std::string reason;                   ///< "" when valid, else e.g. "head marker: sample 150.0 ms old (limit 100.0 ms)"
  /// True when `reading` holds current numbers.
  bool valid() const { return reading.has_value(); }
};

/// The chain for one tracked segment of a plan.
class TransformChain {
 public:
  /// The chain for `segment` of `plan`. The residual's translation is taken at
  /// `reference_initial_ct_mm` (the segment's centroid in its initial position, say) when given,
  /// else at the centroid of the segment's points of interest (initial positions), else at the CT
  /// origin. Throws og::ArgumentError for a segment the plan does not have, a non-rigid
  /// calibration or a non-positive max_age_ns.
  TransformChain(const ChainCalibration& calibration, const plan::NavigationPlan& plan, const std::string& segment,
                 const ChainOptions& options = {}, const std::optional<Eigen::Vector3d>& reference_initial_ct_mm = {});

  /// Evaluates the latest samples at host time now_ns. Invalid (with every reason, "; "-separated)
  /// when a sample is absent, not ok, older or newer than max_age_ns, or not a rigid finite pose.
  ChainResult evaluate(const std::optional<PoseSample>& head, const std::optional<PoseSample>& maxilla,
                       std::int64_t now_ns) const;

  /// The reading for the maxilla marker at T_head_maxP in the head frame (one frame's relative pose
  /// or a hold-still mean), without any freshness check: evaluate() is this after its checks.
  /// Throws og::ArgumentError when T_head_maxP is not rigid and finite.
  ChainReading reading_of(const Eigen::Isometry3d& T_head_maxP) const;

  /// The calibration the chain was built with.
  const ChainCalibration& calibration() const { return calibration_; }
  /// The points of interest of the tracked segment, in plan order.
  const std::vector<plan::PointOfInterest>& points() const { return points_; }

  /// The reference point of the residual, initial position (CT frame).
  const Eigen::Vector3d& reference_initial_ct_mm() const { return reference_initial_ct_mm_; }

 private:
  ChainCalibration calibration_;
  ChainOptions options_;
  Eigen::Isometry3d T_plan_init_;
  Eigen::Matrix3d R_anat_ct_;
  std::vector<plan::PointOfInterest> points_;
  Eigen::Vector3d reference_initial_ct_mm_;
};

}  // namespace og::nav
