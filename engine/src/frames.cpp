// The shared frame conventions (engine/frames.h).
#include "engine/frames.h"

#include <Eigen/Geometry>
#include <cmath>

namespace og {

Eigen::Matrix3d R_anat_lps() { return Eigen::Vector3d(-1, -1, 1).asDiagonal(); }

Eigen::Matrix3d view_frame_of(const Eigen::Matrix3d& R_anat_ct) { return R_anat_ct.transpose() * R_anat_lps(); }

HeadAngles decompose_head_angles(const Eigen::Matrix3d& R) {
  // Rz(y) Rx(p) Ry(r): row 2 = (-cos p sin r, sin p, cos p cos r); column 1 = (-sin y cos p, cos y cos p, sin p).
  HeadAngles a;
  a.pitch_deg = rad_to_deg(std::atan2(R(2, 1), std::hypot(R(2, 0), R(2, 2))));
  a.roll_deg = rad_to_deg(std::atan2(-R(2, 0), R(2, 2)));
  a.yaw_deg = rad_to_deg(std::atan2(-R(0, 1), R(1, 1)));
  return a;
}

Eigen::Matrix3d compose_head_angles(const HeadAngles& a) {
  const Eigen::AngleAxisd yaw(deg_to_rad(a.yaw_deg), Eigen::Vector3d::UnitZ());
  const Eigen::AngleAxisd pitch(deg_to_rad(a.pitch_deg), Eigen::Vector3d::UnitX());
  const Eigen::AngleAxisd roll(deg_to_rad(a.roll_deg), Eigen::Vector3d::UnitY());
  return (yaw * pitch * roll).toRotationMatrix();
}

}  // namespace og
