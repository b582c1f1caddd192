#include "planning/plane_fit.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace og::plan {

std::optional<PlaneThroughPoints> plane_through_points(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                                       const Eigen::Vector3d& c) {
  Eigen::Vector3d n = (b - a).cross(c - a);
  if (n.norm() <= 1e-3 * (b - a).norm() * (c - a).norm() || n.norm() < 1e-9) return std::nullopt;
  n.normalize();
  for (int axis : {2, 1, 0}) {  // superior; a vertical plane posterior, then left
    if (std::abs(n[axis]) <= 1e-4) continue;
    if (n[axis] < 0) n = -n;
    break;
  }
  PlaneThroughPoints out;
  out.point_mm = (a + b + c) / 3.0;
  out.normal = n;
  double far = 0;
  for (const auto& q : {a, b, c}) far = std::max(far, (q - out.point_mm).norm());
  out.radius_mm = 1.5 * far;
  return out;
}

}  // namespace og::plan
