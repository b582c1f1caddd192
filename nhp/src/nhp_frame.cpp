// The NHP frame and the head angles (see nhp_frame.h for the conventions).
#include "nhp/nhp_frame.h"

#include <Eigen/Geometry>
#include <cmath>

namespace og::nhp {

Eigen::Matrix3d R_nhp_cam() {
  Eigen::Matrix3d m;
  m << -1, 0, 0,  //
      0, 0, -1,   //
      0, -1, 0;
  return m;
}

Eigen::Matrix3d R_nhp_ct(const Eigen::Matrix3d& R_cam_ct) { return R_nhp_cam() * R_cam_ct; }

HeadAngles nhp_angles(const Eigen::Matrix3d& R_cam_ct) {
  return decompose_head_angles(R_nhp_ct(R_cam_ct) * R_anat_lps().transpose());
}

}  // namespace og::nhp
