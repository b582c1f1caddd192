// Rigid transforms in JSON (engine/transform_json.h): the check shared by every reader.
#include "engine/transform_json.h"

#include <cstdio>

namespace og {

std::string rigid_problem(const Eigen::Matrix4d& T) {
  if (!T.allFinite()) return "has a number that is not finite";
  if (T(3, 0) != 0 || T(3, 1) != 0 || T(3, 2) != 0 || T(3, 3) != 1) return "last row is not 0 0 0 1";
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (err > kRigidTolerance) {
    char b[96];
    std::snprintf(b, sizeof b, "not a rotation (|R^T R - I| = %.3g)", err);
    return b;
  }
  if (R.determinant() < 0) return "a reflection (det R < 0), not a rotation";
  return "";
}

}  // namespace og
