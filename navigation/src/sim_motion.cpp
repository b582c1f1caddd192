#include "navigation/sim_motion.h"

#include "engine/frames.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace og::nav {

Eigen::Vector3d tour_position(const SimTour& tour, const Eigen::Vector3d& before, std::uint64_t frame) {
  const std::size_t n = tour.stops_mm.size();
  if (n == 0 || frame < tour.start_frame) return before;
  const std::uint64_t travel = std::max<std::uint64_t>(tour.travel_frames, 1);
  const std::uint64_t leg = travel + std::max<std::uint64_t>(tour.rest_frames, 1);
  const std::uint64_t k = frame - tour.start_frame;
  std::uint64_t i = k / leg;
  if (!tour.loop && i >= n) return tour.stops_mm.back();
  const std::uint64_t round = i / n;
  i %= n;
  const Eigen::Vector3d& to = tour.stops_mm[i];
  const Eigen::Vector3d& from = i > 0 ? tour.stops_mm[i - 1] : round == 0 ? before : tour.stops_mm.back();
  const double u = std::min(1.0, static_cast<double>(k % leg) / static_cast<double>(travel));
  return from + u * (to - from);
}

Eigen::Isometry3d sim_pose(const SimTool& tool, std::uint64_t frame) {
  const double phase = 2.0 * std::numbers::pi * static_cast<double>(frame) / tool.period_frames;
  const double s = std::sin(phase);
  const Eigen::Vector3d axis = tool.axis.norm() > 0.0 ? tool.axis.normalized() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d rot_axis =
      tool.rotation_axis.norm() > 0.0 ? tool.rotation_axis.normalized() : Eigen::Vector3d::UnitZ();
  const double angle_rad = deg_to_rad(tool.rotation_amplitude_deg * s);
  Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(angle_rad, rot_axis)) * tool.q_tracker_tool.normalized();
  Eigen::Vector3d t = tour_position(tool.tour, tool.center_mm, frame) + tool.amplitude_mm * s * axis;
  if (tool.move && frame > tool.move_start_frame) {
    const double span = static_cast<double>(std::max<std::uint64_t>(tool.move_frames, 1));
    const double u = std::min(1.0, static_cast<double>(frame - tool.move_start_frame) / span);
    const Eigen::Quaterniond q_target(tool.T_tracker_target.rotation());
    q = q.slerp(u, q_target.normalized());
    t = (1.0 - u) * t + u * tool.T_tracker_target.translation();
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.normalized().toRotationMatrix();
  T.translation() = t;
  return T;
}

Eigen::Isometry3d sim_noisy_pose(const SimTool& tool, std::uint64_t frame, double noise_rms_mm, std::mt19937_64& rng) {
  Eigen::Isometry3d T = sim_pose(tool, frame);
  if (noise_rms_mm > 0.0) {
    std::normal_distribution<double> noise(0.0, noise_rms_mm / std::sqrt(3.0));
    const double nx = noise(rng);
    const double ny = noise(rng);
    const double nz = noise(rng);
    T.translation() += Eigen::Vector3d(nx, ny, nz);
  }
  return T;
}

}  // namespace og::nav
