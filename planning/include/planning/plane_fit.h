#pragma once
// A bounded cutting plane through three points picked on the bone.
#include <Eigen/Core>
#include <optional>

namespace og::plan {

struct PlaneThroughPoints {
  Eigen::Vector3d point_mm;  ///< the centroid of the three points (CT frame, mm)
  Eigen::Vector3d normal;    ///< unit; pointing superior (+z), for a vertical plane posterior (+y), then left (+x)
  double radius_mm;          ///< 1.5 x the largest distance from the centroid: the disc covers the points
};

/// The plane through a, b and c, or nothing when they (nearly) lie on one line or coincide.
std::optional<PlaneThroughPoints> plane_through_points(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                                       const Eigen::Vector3d& c);

}  // namespace og::plan
