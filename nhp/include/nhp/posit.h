#pragma once
// Pose of a rigid marker set from one photograph: POSIT (DeMenthon & Davis 1995; thesis §2.1,
// equations (6)-(10)), the coplanar fallback (OpenCV IPPE), and a Levenberg-Marquardt refinement
// of the reprojection error with its covariance.
#include "nhp/camera.h"

#include <Eigen/Core>
#include <string>
#include <vector>

namespace og::nhp {

/// Rigid pose of the object in the camera frame: p_cam_mm = R_cam_obj * p_obj_mm + t_cam_obj_mm.
struct Pose {
  Eigen::Matrix3d R_cam_obj = Eigen::Matrix3d::Identity();  ///< rotation, object -> camera
  Eigen::Vector3d t_cam_obj_mm = Eigen::Vector3d::Zero();   ///< object origin in the camera frame
  /// Maps an object-frame point into the camera frame.
  Eigen::Vector3d apply(const Eigen::Vector3d& p_obj_mm) const { return R_cam_obj * p_obj_mm + t_cam_obj_mm; }
};

/// Settings of posit().
struct PositOptions {
  int max_iterations = 100;       ///< POS iterations at most
  double convergence_px = 1e-9;   ///< stop when the corrected image points move less than this
  /// The object counts as coplanar when the smallest singular value of the centred object points
  /// is below this fraction of the largest (collinear when the middle one is).
  double degeneracy_ratio = 1e-3;
  bool coplanar_fallback = true;  ///< coplanar object: solve with IPPE (true) or throw (false)
};

/// How posit() found the pose.
enum class PositMethod { posit, ippe_coplanar };

/// Result of posit().
struct PositResult {
  Pose pose;
  PositMethod method = PositMethod::posit;  ///< POSIT, or IPPE for a coplanar object
  int iterations = 0;                       ///< POS iterations run (0 for IPPE)
  bool converged = false;                   ///< the change fell below convergence_px
  std::string message;                      ///< one line on what was done
};

/// POSIT: reference point P0 = object_points_mm[0], object matrix = pseudo-inverse of the rows
/// P0Pi, image points relative to the principal point (undistorted first when the camera has
/// distortion), eps_i = 0 at the start; each POS step solves I, J, takes s = sqrt(|I||J|),
/// i = I/|I|, j = J/|J|, k = i x j, Z0 = f/s, eps_i = P0Pi.k / Z0. The final R (rows i, j, k) is
/// orthonormalised by SVD. Throws og::ArgumentError for fewer than 4 points, mismatched sizes,
/// non-finite values, a collinear object, or a coplanar one without coplanar_fallback.
PositResult posit(const std::vector<Eigen::Vector3d>& object_points_mm,
                  const std::vector<Eigen::Vector2d>& image_points_px, const CameraModel& camera,
                  const PositOptions& options = {});

/// Settings of refine_pose().
struct RefineOptions {
  int max_iterations = 100;      ///< LM iterations at most
  double step_tolerance = 1e-12; ///< stop when the parameter step (rad, mm) is below this
  /// Per object point: the SD (mm, per axis) of its position, e.g. a CT marker's sphere-fit SD;
  /// empty = exact object points. With it the covariance weighs each point by both its image
  /// noise and its position noise seen through the projection (RefinedPose::covariance).
  std::vector<double> object_sd_mm;
};

/// Result of refine_pose().
struct RefinedPose {
  Pose pose;
  int iterations = 0;
  double rms_px = 0;                  ///< sqrt(sum of squared residuals / n)
  std::vector<double> residuals_px;   ///< per marker: |projected - observed|
  /// Covariance of (w, t): w (rad) a small rotation in the camera frame, R = exp([w]x) *
  /// pose.R_cam_obj, t (mm) = t_cam_obj_mm. Without object SDs: sigma^2 (J^T J)^-1, sigma^2 =
  /// SSE / (2n - 6). With them: (sum J_i^T S_i^-1 J_i)^-1, S_i = s^2 I + sd_i^2 P_i P_i^T (P_i the
  /// projection's derivative by the object point), the image variance s^2 chosen so that the
  /// residuals' chi-square is 2n - 6 (0 when the object noise alone explains them).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  /// SD (deg) of roll, pitch, yaw of nhp_angles(pose.R_cam_obj) (the object frame taken as the CT
  /// frame, see nhp_frame.h), propagated from the covariance through the decomposition.
  Eigen::Vector3d sd_roll_pitch_yaw_deg = Eigen::Vector3d::Zero();
  /// The parts of that SD from the object points' noise alone (the same in every photograph of a
  /// case: a bias of the case) and from the image noise alone (zero without object SDs: all of it
  /// is then sd_roll_pitch_yaw_deg).
  Eigen::Vector3d sd_object_part_deg = Eigen::Vector3d::Zero();
  Eigen::Vector3d sd_image_part_deg = Eigen::Vector3d::Zero();
  double image_sd_px = 0;  ///< s: the image noise the residuals leave (with object SDs), per axis
};

/// Levenberg-Marquardt on the 6 pose parameters minimising the reprojection error in pixels
/// (the camera's distortion included), starting from `initial`. Throws og::ArgumentError like
/// posit() (n >= 4, so that 2n - 6 > 0).
RefinedPose refine_pose(const std::vector<Eigen::Vector3d>& object_points_mm,
                        const std::vector<Eigen::Vector2d>& image_points_px, const CameraModel& camera,
                        const Pose& initial, const RefineOptions& options = {});

/// Projects a camera-frame point to pixels with the camera's distortion (OpenCV model).
Eigen::Vector2d project_distorted(const CameraModel& camera, const Eigen::Vector3d& p_cam_mm);

}  // namespace og::nhp
