// Hold-still averaging of rigid poses (navigation/pose_average.h).
#include "navigation/pose_average.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <string>

#include "engine/error.h"

namespace og::nav {

Eigen::Quaterniond mean_rotation(const std::vector<Eigen::Quaterniond>& q) {
  if (q.empty()) throw ArgumentError("mean_rotation: no rotations");
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  for (std::size_t i = 0; i < q.size(); ++i) {
    const Eigen::Vector4d v = q[i].coeffs();
    const double n = v.norm();
    if (!v.allFinite() || !(n > 0))
      throw ArgumentError(std::string("mean_rotation: rotation ").append(std::to_string(i)).append(" is not a finite, non-zero quaternion"));
    M += (v / n) * (v / n).transpose();
  }
  // Eigen sorts the eigenvalues of a self-adjoint matrix in increasing order: the last is largest.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(M);
  Eigen::Vector4d best = eig.eigenvectors().col(3);
  // The sign is free; take the one nearest the first rotation (a stable, readable choice).
  if (best.dot(q.front().coeffs()) < 0) best = -best;
  Eigen::Quaterniond out;
  out.coeffs() = best.normalized();
  return out;
}

Eigen::Isometry3d mean_pose(const std::vector<Eigen::Isometry3d>& T) {
  if (T.empty()) throw ArgumentError("mean_pose: no poses");
  std::vector<Eigen::Quaterniond> q;
  q.reserve(T.size());
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < T.size(); ++i) {
    if (!T[i].matrix().allFinite())
      throw ArgumentError(std::string("mean_pose: pose ").append(std::to_string(i)).append(" is not finite"));
    q.emplace_back(T[i].linear());
    t += T[i].translation();
  }
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = mean_rotation(q).toRotationMatrix();
  out.translation() = t / static_cast<double>(T.size());
  return out;
}

PoseSpread pose_spread(const std::vector<Eigen::Isometry3d>& T, const std::vector<Eigen::Vector3d>& points_mm) {
  if (T.empty()) throw ArgumentError("pose_spread: no poses");
  if (points_mm.empty()) throw ArgumentError("pose_spread: no points");
  PoseSpread s;
  const std::size_t n = T.size(), half = n / 2;
  for (const Eigen::Vector3d& x : points_mm) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero(), first = Eigen::Vector3d::Zero(), second = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = T[i] * x;
      mean += p;
      (i < half ? first : second) += p;
    }
    mean /= static_cast<double>(n);
    double sq = 0;
    for (const Eigen::Isometry3d& Ti : T) sq += (Ti * x - mean).squaredNorm();
    s.sd_mm = std::max(s.sd_mm, std::sqrt(sq / static_cast<double>(n)));
    if (half > 0) s.drift_mm = std::max(s.drift_mm, (second / static_cast<double>(n - half) - first / static_cast<double>(half)).norm());
  }
  return s;
}

}  // namespace og::nav
