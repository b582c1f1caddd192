// POSIT (DeMenthon & Davis 1995), the IPPE fallback for coplanar objects, and the LM refinement.
#include "nhp/posit.h"

#include <optional>

#include "nhp/nhp_frame.h"

#include "engine/frames.h"
#include "engine/error.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

namespace og::nhp {
namespace {


bool has_distortion(const CameraModel& camera) {
  return std::any_of(camera.distortion.begin(), camera.distortion.end(), [](double d) { return d != 0; });
}

/// Checks sizes and values; returns the singular values of the centred object points.
Eigen::Vector3d check_inputs(const std::vector<Eigen::Vector3d>& object_points_mm,
                             const std::vector<Eigen::Vector2d>& image_points_px, const CameraModel& camera,
                             const char* who) {
  camera.validate();
  if (object_points_mm.size() != image_points_px.size())
    throw ArgumentError(std::string(who).append(": ").append(std::to_string(object_points_mm.size()))
                            .append(" object points but ").append(std::to_string(image_points_px.size())).append(" image points"));
  if (object_points_mm.size() < 4)
    throw ArgumentError(std::string(who).append(": at least 4 points are needed (got ")
                            .append(std::to_string(object_points_mm.size())).append(")"));
  for (std::size_t i = 0; i < object_points_mm.size(); ++i)
    if (!object_points_mm[i].allFinite() || !image_points_px[i].allFinite())
      throw ArgumentError(std::string(who).append(": point ").append(std::to_string(i)).append(" is not finite"));
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : object_points_mm) mean += p;
  mean /= double(object_points_mm.size());
  Eigen::MatrixXd centred(object_points_mm.size(), 3);
  for (std::size_t i = 0; i < object_points_mm.size(); ++i) centred.row(Eigen::Index(i)) = (object_points_mm[i] - mean).transpose();
  return Eigen::JacobiSVD<Eigen::MatrixXd>(centred).singularValues();
}

Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& m) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) d(2, 2) = -1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

cv::Mat camera_matrix(const CameraModel& camera) {
  return (cv::Mat_<double>(3, 3) << camera.f_px, 0, camera.cx_px, 0, camera.f_px, camera.cy_px, 0, 0, 1);
}

cv::Mat distortion_vector(const CameraModel& camera) {
  cv::Mat d(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) d.at<double>(0, i) = camera.distortion[std::size_t(i)];
  return d;
}

PositResult solve_coplanar(const std::vector<Eigen::Vector3d>& object_points_mm,
                           const std::vector<Eigen::Vector2d>& image_points_px, const CameraModel& camera) {
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (const auto& p : object_points_mm) object.emplace_back(p.x(), p.y(), p.z());
  for (const auto& p : image_points_px) image.emplace_back(p.x(), p.y());
  cv::Mat rvec, tvec;
  if (!cv::solvePnP(object, image, camera_matrix(camera), distortion_vector(camera), rvec, tvec, false, cv::SOLVEPNP_IPPE))
    throw ArgumentError("posit: the object is coplanar and IPPE found no pose");
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  PositResult result;
  cv::cv2eigen(R, result.pose.R_cam_obj);
  cv::cv2eigen(tvec, result.pose.t_cam_obj_mm);
  result.method = PositMethod::ippe_coplanar;
  result.converged = true;
  result.message = "coplanar object points: POSIT is undefined, pose from OpenCV solvePnP (SOLVEPNP_IPPE)";
  return result;
}

Eigen::Matrix3d skew_exp(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle == 0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

/// Stacked reprojection residuals (projected - observed), 2n.
Eigen::VectorXd residuals(const std::vector<Eigen::Vector3d>& object_points_mm,
                          const std::vector<Eigen::Vector2d>& image_points_px, const CameraModel& camera,
                          const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::VectorXd r(2 * Eigen::Index(object_points_mm.size()));
  for (std::size_t i = 0; i < object_points_mm.size(); ++i) {
    const Eigen::Vector3d p = R * object_points_mm[i] + t;
    const Eigen::Vector2d uv = p.z() > 0 ? project_distorted(camera, p) : Eigen::Vector2d(1e12, 1e12);
    r.segment<2>(2 * Eigen::Index(i)) = uv - image_points_px[i];
  }
  return r;
}

/// Central-difference Jacobian of the residuals w.r.t. (w, t) at w = 0.
Eigen::MatrixXd jacobian(const std::vector<Eigen::Vector3d>& object_points_mm,
                         const std::vector<Eigen::Vector2d>& image_points_px, const CameraModel& camera,
                         const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Eigen::MatrixXd J(2 * Eigen::Index(object_points_mm.size()), 6);
  const double scale_mm = std::max(1.0, t.norm());
  for (int k = 0; k < 6; ++k) {
    const double h = k < 3 ? 1e-6 : 1e-6 * scale_mm;
    Eigen::Matrix<double, 6, 1> d = Eigen::Matrix<double, 6, 1>::Zero();
    d[k] = h;
    const auto apply = [&](double sign) {
      return residuals(object_points_mm, image_points_px, camera, skew_exp(sign * d.head<3>()) * R, t + sign * d.tail<3>());
    };
    J.col(k) = (apply(1) - apply(-1)) / (2 * h);
  }
  return J;
}

}  // namespace

Eigen::Vector2d project_distorted(const CameraModel& camera, const Eigen::Vector3d& p_cam_mm) {
  const double x = p_cam_mm.x() / p_cam_mm.z(), y = p_cam_mm.y() / p_cam_mm.z();
  const auto& d = camera.distortion;
  const double r2 = x * x + y * y;
  const double radial = 1 + d[0] * r2 + d[1] * r2 * r2 + d[4] * r2 * r2 * r2;
  const double xd = x * radial + 2 * d[2] * x * y + d[3] * (r2 + 2 * x * x);
  const double yd = y * radial + d[2] * (r2 + 2 * y * y) + 2 * d[3] * x * y;
  return {camera.cx_px + camera.f_px * xd, camera.cy_px + camera.f_px * yd};
}

PositResult posit(const std::vector<Eigen::Vector3d>& object_points_mm,
                  const std::vector<Eigen::Vector2d>& image_points_px, const CameraModel& camera,
                  const PositOptions& options) {
  const Eigen::Vector3d sv = check_inputs(object_points_mm, image_points_px, camera, "posit");
  if (options.max_iterations < 1) throw ArgumentError("posit: max_iterations must be at least 1");
  if (!(sv[0] > 0) || sv[1] < options.degeneracy_ratio * sv[0])
    throw ArgumentError("posit: the object points are collinear (or coincide)");
  if (sv[2] < options.degeneracy_ratio * sv[0]) {
    if (!options.coplanar_fallback) throw ArgumentError("posit: the object points are coplanar");
    return solve_coplanar(object_points_mm, image_points_px, camera);
  }

  // Image points relative to the principal point (undistorted first if needed).
  std::vector<Eigen::Vector2d> image = image_points_px;
  if (has_distortion(camera)) {
    std::vector<cv::Point2d> src, dst;
    for (const auto& p : image_points_px) src.emplace_back(p.x(), p.y());
    const cv::Mat K = camera_matrix(camera);
    cv::undistortPoints(src, dst, K, distortion_vector(camera), cv::noArray(), K);
    for (std::size_t i = 0; i < dst.size(); ++i) image[i] = {dst[i].x, dst[i].y};
  }
  const Eigen::Index n = Eigen::Index(object_points_mm.size());
  Eigen::VectorXd x(n), y(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    x[i] = image[std::size_t(i)].x() - camera.cx_px;
    y[i] = image[std::size_t(i)].y() - camera.cy_px;
  }

  // Object matrix B = pinv(A), A = rows P0Pi.
  Eigen::MatrixXd A(n - 1, 3);
  for (Eigen::Index i = 1; i < n; ++i) A.row(i - 1) = (object_points_mm[std::size_t(i)] - object_points_mm[0]).transpose();
  const Eigen::MatrixXd B = A.completeOrthogonalDecomposition().pseudoInverse();

  PositResult result;
  Eigen::VectorXd eps = Eigen::VectorXd::Zero(n - 1);
  Eigen::Vector3d i_row = Eigen::Vector3d::UnitX(), j_row = Eigen::Vector3d::UnitY(), k_row = Eigen::Vector3d::UnitZ();
  double Z0 = 0;
  for (int iteration = 1; iteration <= options.max_iterations; ++iteration) {
    const Eigen::VectorXd xp = x.tail(n - 1).cwiseProduct(Eigen::VectorXd::Ones(n - 1) + eps).array() - x[0];
    const Eigen::VectorXd yp = y.tail(n - 1).cwiseProduct(Eigen::VectorXd::Ones(n - 1) + eps).array() - y[0];
    const Eigen::Vector3d I = B * xp, J = B * yp;
    const double nI = I.norm(), nJ = J.norm();
    if (!(nI > 0) || !(nJ > 0)) throw ArgumentError("posit: degenerate image points (I or J vanished)");
    const double s = std::sqrt(nI * nJ);
    i_row = I / nI;
    j_row = J / nJ;
    k_row = i_row.cross(j_row).normalized();
    Z0 = camera.f_px / s;
    const Eigen::VectorXd eps_new = A * k_row / Z0;
    // Change of the corrected image points x_i (1 + eps_i), y_i (1 + eps_i), in pixels.
    double change_px = 0;
    for (Eigen::Index m = 0; m < n - 1; ++m)
      change_px = std::max(change_px, std::abs(eps_new[m] - eps[m]) * std::hypot(x[m + 1], y[m + 1]));
    eps = eps_new;
    result.iterations = iteration;
    if (change_px < options.convergence_px) {
      result.converged = true;
      break;
    }
  }
  Eigen::Matrix3d R;
  R.row(0) = i_row.transpose();
  R.row(1) = j_row.transpose();
  R.row(2) = k_row.transpose();
  result.pose.R_cam_obj = nearest_rotation(R);
  const Eigen::Vector3d P0_cam(x[0] * Z0 / camera.f_px, y[0] * Z0 / camera.f_px, Z0);
  result.pose.t_cam_obj_mm = P0_cam - result.pose.R_cam_obj * object_points_mm[0];
  result.message = std::string("POSIT ").append(result.converged ? "converged" : "did not converge")
                       .append(" after ").append(std::to_string(result.iterations)).append(" iterations");
  return result;
}

RefinedPose refine_pose(const std::vector<Eigen::Vector3d>& object_points_mm,
                        const std::vector<Eigen::Vector2d>& image_points_px, const CameraModel& camera,
                        const Pose& initial, const RefineOptions& options) {
  check_inputs(object_points_mm, image_points_px, camera, "refine_pose");
  if (!initial.R_cam_obj.allFinite() || !initial.t_cam_obj_mm.allFinite())
    throw ArgumentError("refine_pose: the initial pose is not finite");
  Eigen::Matrix3d R = nearest_rotation(initial.R_cam_obj);
  Eigen::Vector3d t = initial.t_cam_obj_mm;
  Eigen::VectorXd r = residuals(object_points_mm, image_points_px, camera, R, t);
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  RefinedPose result;
  Eigen::MatrixXd J;
  for (int iteration = 1; iteration <= options.max_iterations; ++iteration) {
    result.iterations = iteration;
    J = jacobian(object_points_mm, image_points_px, camera, R, t);
    const Eigen::Matrix<double, 6, 6> H = J.transpose() * J;
    const Eigen::Matrix<double, 6, 1> g = J.transpose() * r;
    bool accepted = false;
    Eigen::Matrix<double, 6, 1> step = Eigen::Matrix<double, 6, 1>::Zero();
    for (int attempt = 0; attempt < 20 && !accepted; ++attempt) {
      Eigen::Matrix<double, 6, 6> A = H;
      A.diagonal() += lambda * H.diagonal().cwiseMax(1e-12);
      step = -A.ldlt().solve(g);
      const Eigen::Matrix3d R_new = skew_exp(step.head<3>()) * R;
      const Eigen::Vector3d t_new = t + step.tail<3>();
      const Eigen::VectorXd r_new = residuals(object_points_mm, image_points_px, camera, R_new, t_new);
      const double cost_new = r_new.squaredNorm();
      if (cost_new <= cost) {
        R = nearest_rotation(R_new);
        t = t_new;
        r = r_new;
        cost = cost_new;
        lambda = std::max(lambda / 10, 1e-12);
        accepted = true;
      } else {
        lambda *= 10;
      }
    }
    if (!accepted || step.head<3>().norm() + step.tail<3>().norm() / std::max(1.0, t.norm()) < options.step_tolerance) break;
  }
  result.pose.R_cam_obj = R;
  result.pose.t_cam_obj_mm = t;
  const std::size_t n = object_points_mm.size();
  result.rms_px = std::sqrt(cost / double(n));
  for (std::size_t i = 0; i < n; ++i) result.residuals_px.push_back(r.segment<2>(2 * Eigen::Index(i)).norm());

  J = jacobian(object_points_mm, image_points_px, camera, R, t);
  const double sigma2 = cost / double(2 * n - 6);
  const Eigen::Matrix<double, 6, 6> H = J.transpose() * J;
  result.covariance = sigma2 * H.completeOrthogonalDecomposition().pseudoInverse();
  result.image_sd_px = std::sqrt(sigma2);
  // Object noise: S_i = s^2 I + sd_i^2 P_i P_i^T, P_i = d(projection)/d(object point) = the
  // translation columns of J (d residual / d t) times R.
  std::optional<Eigen::Matrix<double, 6, 6>> cov_object, cov_image;
  if (!options.object_sd_mm.empty()) {
    std::vector<Eigen::Matrix2d> obj_cov;
    if (options.object_sd_mm.size() != n) throw ArgumentError("refine_pose: one object SD per point is needed");
    for (std::size_t i = 0; i < n; ++i) {
      const double sd = options.object_sd_mm[i];
      if (!(std::isfinite(sd) && sd >= 0)) throw ArgumentError("refine_pose: object SDs must be finite and >= 0");
      const Eigen::Matrix<double, 2, 3> P = J.block<2, 3>(2 * Eigen::Index(i), 3) * R;
      obj_cov.push_back(sd * sd * P * P.transpose());
    }
    const auto chi2 = [&](double s2) {
      double c = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector2d ri = r.segment<2>(2 * Eigen::Index(i));
        c += ri.dot((s2 * Eigen::Matrix2d::Identity() + obj_cov[i] + 1e-18 * Eigen::Matrix2d::Identity()).ldlt().solve(ri));
      }
      return c;
    };
    const double target = double(2 * n - 6);
    double lo = 0, hi = std::max(sigma2, 1e-12);
    while (chi2(hi) > target) hi *= 2;
    double s2 = 0;
    if (chi2(1e-18) > target) {
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        (chi2(mid) > target ? lo : hi) = mid;
      }
      s2 = hi;
    }
    result.image_sd_px = std::sqrt(s2);
    Eigen::Matrix<double, 6, 6> N = Eigen::Matrix<double, 6, 6>::Zero(), N_obj = N, N_img = N;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Matrix2d W = (s2 * Eigen::Matrix2d::Identity() + obj_cov[i]).completeOrthogonalDecomposition().pseudoInverse();
      const Eigen::Matrix<double, 2, 6> Ji = J.block<2, 6>(2 * Eigen::Index(i), 0);
      N += Ji.transpose() * W * Ji;
      N_obj += Ji.transpose() * W * obj_cov[i] * W * Ji;
      N_img += s2 * Ji.transpose() * W * W * Ji;
    }
    result.covariance = N.completeOrthogonalDecomposition().pseudoInverse();
    const Eigen::Matrix<double, 6, 6> C = result.covariance;
    cov_object = C * N_obj * C;
    cov_image = C * N_img * C;
  }

  // Propagate through the angle decomposition (numeric Jacobian w.r.t. w; t does not enter).
  Eigen::Matrix<double, 3, 3> G;
  const auto angles = [&](const Eigen::Vector3d& w) {
    const HeadAngles a = nhp_angles(skew_exp(w) * R);
    return Eigen::Vector3d(a.roll_deg, a.pitch_deg, a.yaw_deg);
  };
  for (int k = 0; k < 3; ++k) {
    const double h = 1e-6;
    const Eigen::Vector3d d = Eigen::Vector3d::Unit(k) * h;
    const Eigen::Vector3d diff = angles(d) - angles(-d);
    for (int m = 0; m < 3; ++m) G(m, k) = std::remainder(diff[m], 360.0) / (2 * h);
  }
  const auto sd_of = [&](const Eigen::Matrix<double, 6, 6>& cov) -> Eigen::Vector3d {
    const Eigen::Matrix3d cov_angles = G * cov.topLeftCorner<3, 3>() * G.transpose();
    return cov_angles.diagonal().cwiseMax(0).cwiseSqrt();
  };
  result.sd_roll_pitch_yaw_deg = sd_of(result.covariance);
  if (cov_object) {
    result.sd_object_part_deg = sd_of(*cov_object);
    result.sd_image_part_deg = sd_of(*cov_image);
  }
  return result;
}

}  // namespace og::nhp
