#pragma once
// Hold-still averaging: the mean of a still tool's rigid poses over a window, and how still it was.
// A tracked pose jitters frame to frame (about 0.1 mm per marker for an IR tracker); averaging N
// frames of a tool held still divides that jitter by sqrt(N). The mean must be a rigid pose, so
// rotations are averaged as rotations, not entry by entry:
//   mean rotation  the unit quaternion q maximising sum_i (q . q_i)^2: the eigenvector of the
//                  largest eigenvalue of M = sum_i q_i q_i^T (Markley, Cheng, Crassidis, Oshman,
//                  "Averaging Quaternions", J. Guidance, Control, and Dynamics 30(4), 2007). It
//                  minimises sum_i |R_i - R|_F^2 (the chordal L2 mean), is blind to the sign of
//                  each q_i, gives the slerp midpoint of two rotations and R for R exp(+-w).
//   mean translation  the arithmetic mean.
// Stillness is measured where it matters, at points given in the poses' source frame (landmarks,
// a probe tip, a lever): the spread (RMS distance of T_i x from the mean of T_i x, the worst point)
// and the drift (distance between the means of the first and second halves of the window, the
// worst point). Jitter barely moves the drift (it averages out in each half); a tool moving 1 mm
// at constant speed during the window drifts 0.5 mm. Units mm.
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

namespace og::nav {

/// The chordal L2 mean of rotations given as quaternions (any sign, normalised here). Throws
/// og::ArgumentError for an empty list or a non-finite or zero quaternion.
Eigen::Quaterniond mean_rotation(const std::vector<Eigen::Quaterniond>& q);

/// The mean of rigid poses: mean_rotation of the rotations, arithmetic mean of the translations.
/// Throws og::ArgumentError for an empty list or non-finite poses.
Eigen::Isometry3d mean_pose(const std::vector<Eigen::Isometry3d>& T);

/// How still a set of poses was, at given points (header comment).
struct PoseSpread {
  double sd_mm = 0;     ///< worst point: RMS distance of T_i x from the mean position of x
  double drift_mm = 0;  ///< worst point: |mean over the second half - mean over the first half| (0 for < 2 poses)
};

/// The spread and drift of `T` (in window order) at `points_mm` (the poses' source frame). Throws
/// og::ArgumentError for no poses or no points.
PoseSpread pose_spread(const std::vector<Eigen::Isometry3d>& T, const std::vector<Eigen::Vector3d>& points_mm);

/// The limits of one hold-still measurement.
struct HoldStillOptions {
  /// How long the tool is held still, host time from its first to its last frame; 0 = one frame.
  std::int64_t window_ns = 500'000'000;
  /// Largest drift accepted, mm (a 1 mm move during the window drifts 0.5 mm: refused).
  double max_drift_mm = 0.25;
  /// Largest spread (RMS) accepted, mm (tremor; jitter alone is about 0.1 mm).
  double max_sd_mm = 0.5;
  /// A hold that has not gathered its window by window_ns + this after it started is refused, ns.
  std::int64_t give_up_margin_ns = 1'000'000'000;
};

}  // namespace og::nav
