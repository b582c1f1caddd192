// The NHP frame and the head angles (see nhp_frame.h for the conventions).
#include "nhp/nhp_frame.h"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

namespace og::nhp {
namespace {
constexpr double kDegPerRad = 180.0 / std::numbers::pi;
}

Eigen::Matrix3d R_nhp_cam() {
  Eigen::Matrix3d m;
  m << -1, 0, 0,  //
      0, 0, -1,   //
      0, -1, 0;
  return m;
}

Eigen::Matrix3d R_anat_ct() { return Eigen::Vector3d(-1, -1, 1).asDiagonal(); }

Eigen::Matrix3d R_nhp_ct(const Eigen::Matrix3d& R_cam_ct) { return R_nhp_cam() * R_cam_ct; }

HeadAngles decompose_head_angles(const Eigen::Matrix3d& R) {
  // Rz(y) Rx(p) Ry(r): row 2 = (-cos p sin r, sin p, cos p cos r); column 1 = (-sin y cos p, cos y cos p, sin p).
  HeadAngles a;
  a.pitch_deg = std::atan2(R(2, 1), std::hypot(R(2, 0), R(2, 2))) * kDegPerRad;
  a.roll_deg = std::atan2(-R(2, 0), R(2, 2)) * kDegPerRad;
  a.yaw_deg = std::atan2(-R(0, 1), R(1, 1)) * kDegPerRad;
  return a;
}

Eigen::Matrix3d compose_head_angles(const HeadAngles& a) {
  const Eigen::AngleAxisd yaw(a.yaw_deg / kDegPerRad, Eigen::Vector3d::UnitZ());
  const Eigen::AngleAxisd pitch(a.pitch_deg / kDegPerRad, Eigen::Vector3d::UnitX());
  const Eigen::AngleAxisd roll(a.roll_deg / kDegPerRad, Eigen::Vector3d::UnitY());
  return (yaw * pitch * roll).toRotationMatrix();
}

HeadAngles nhp_angles(const Eigen::Matrix3d& R_cam_ct) {
  return decompose_head_angles(R_nhp_ct(R_cam_ct) * R_anat_ct().transpose());
}

}  // namespace og::nhp
