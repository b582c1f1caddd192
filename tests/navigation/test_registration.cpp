// Paired-point registration, TRE prediction and pivot calibration against closed forms, Horn's
// quaternion method, brute force and Monte-Carlo statistics.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "engine/error.h"
#include "navigation/registration.h"

namespace {

using og::nav::pivot_calibration;
using og::nav::predicted_tre_mm;
using og::nav::register_points;
using og::nav::register_points_excluding;
using Points = std::vector<Eigen::Vector3d>;

/// A uniformly random rotation (normalised Gaussian quaternion).
Eigen::Matrix3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  return q.normalized().toRotationMatrix();
}

/// A random rigid transform with translation up to 200 mm per axis.
Eigen::Isometry3d random_rigid(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-200.0, 200.0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = random_rotation(rng);
  T.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng));
  return T;
}

/// n points uniform in a cube of half-size h mm.
Points random_points(std::mt19937_64& rng, std::size_t n, double h) {
  std::uniform_real_distribution<double> u(-h, h);
  Points p(n);
  for (auto& x : p) x = Eigen::Vector3d(u(rng), u(rng), u(rng));
  return p;
}

/// Points mapped through T.
Points transformed(const Eigen::Isometry3d& T, const Points& p) {
  Points out;
  for (const auto& x : p) out.push_back(T * x);
  return out;
}

/// Horn (1987) closed-form optimal rotation fixed ≈ R moving via the unit quaternion: the
/// eigenvector of the largest eigenvalue of the 4x4 matrix N. Always a proper rotation.
Eigen::Matrix3d horn_rotation(const Points& fixed, const Points& moving) {
  Eigen::Vector3d cf = Eigen::Vector3d::Zero(), cm = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < fixed.size(); ++i) {
    cf += fixed[i];
    cm += moving[i];
  }
  cf /= static_cast<double>(fixed.size());
  cm /= static_cast<double>(fixed.size());
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();  // sum a b^T, a moving, b fixed
  for (std::size_t i = 0; i < fixed.size(); ++i) S += (moving[i] - cm) * (fixed[i] - cf).transpose();
  const double xx = S(0, 0), xy = S(0, 1), xz = S(0, 2), yx = S(1, 0), yy = S(1, 1), yz = S(1, 2), zx = S(2, 0),
               zy = S(2, 1), zz = S(2, 2);
  Eigen::Matrix4d N;
  N << xx + yy + zz, yz - zy, zx - xz, xy - yx,  //
      yz - zy, xx - yy - zz, xy + yx, zx + xz,   //
      zx - xz, xy + yx, -xx + yy - zz, yz + zy,  //
      xy - yx, zx + xz, yz + zy, -xx - yy + zz;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(N);
  const Eigen::Vector4d q = eig.eigenvectors().col(3);
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
}

/// Runs f, expects og::ArgumentError whose message contains `part`.
void expect_argument_error(const std::function<void()>& f, const std::string& part) {
  try {
    f();
    ADD_FAILURE() << "no og::ArgumentError (expected one mentioning '" << part << "')";
  } catch (const og::ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

TEST(Registration, ExactDataRecoversRandomRigidTransform) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Isometry3d T_true = random_rigid(rng);
    const std::size_t n = 3 + static_cast<std::size_t>(trial % 6);
    const Points moving = random_points(rng, n, 60.0);
    const Points fixed = transformed(T_true, moving);
    const auto reg = register_points(fixed, moving);
    EXPECT_LT((reg.T_ct_tracker.linear() - T_true.linear()).cwiseAbs().maxCoeff(), 1e-9) << trial;
    EXPECT_LT((reg.T_ct_tracker.translation() - T_true.translation()).cwiseAbs().maxCoeff(), 1e-9) << trial;
    EXPECT_LT(reg.fre_rms_mm, 1e-9);
    ASSERT_EQ(reg.residual_mm.size(), n);
    for (double r : reg.residual_mm) EXPECT_LT(r, 1e-9);
    EXPECT_EQ(reg.excluded_index, og::nav::Registration::npos);
    // The independent reference agrees on exact data too (validates it for the tests below).
    EXPECT_LT((horn_rotation(fixed, moving) - T_true.linear()).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(Registration, MirroredDataStaysRotationAndMatchesHorn) {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Points moving = random_points(rng, 6, 50.0);
    Eigen::Isometry3d mirror = random_rigid(rng);
    mirror.linear() = mirror.linear() * Eigen::Vector3d(-1.0, 1.0, 1.0).asDiagonal();
    const Points fixed = transformed(mirror, moving);
    // Precondition: the unconstrained orthogonal Procrustes answer is a reflection here.
    Eigen::Matrix3d cross = Eigen::Matrix3d::Zero();
    Eigen::Vector3d cf = Eigen::Vector3d::Zero(), cm = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < 6; ++i) {
      cf += fixed[i] / 6.0;
      cm += moving[i] / 6.0;
    }
    for (std::size_t i = 0; i < 6; ++i) cross += (fixed[i] - cf) * (moving[i] - cm).transpose();
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cross, Eigen::ComputeFullU | Eigen::ComputeFullV);
    ASSERT_LT((svd.matrixU() * svd.matrixV().transpose()).determinant(), 0.0);

    const auto reg = register_points(fixed, moving);
    const Eigen::Matrix3d R = reg.T_ct_tracker.linear();
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((R - horn_rotation(fixed, moving)).cwiseAbs().maxCoeff(), 1e-8) << trial;
    EXPECT_GT(reg.fre_rms_mm, 1.0);  // a mirror image cannot be matched by a rotation
    // FRE is the RMS of the residuals, each the distance under the returned transform.
    double sum_sq = 0.0;
    for (std::size_t i = 0; i < 6; ++i) {
      const double r = (reg.T_ct_tracker * moving[i] - fixed[i]).norm();
      EXPECT_NEAR(reg.residual_mm[i], r, 1e-12);
      sum_sq += r * r;
    }
    EXPECT_NEAR(reg.fre_rms_mm, std::sqrt(sum_sq / 6.0), 1e-12);
  }
}

TEST(Registration, NoisyCoplanarPointsMatchHorn) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 0.5);
  for (int trial = 0; trial < 20; ++trial) {
    Points moving = random_points(rng, 4, 50.0);
    for (auto& p : moving) p.z() = 0.0;
    const Eigen::Isometry3d T_true = random_rigid(rng);
    Points fixed = transformed(T_true, moving);
    for (auto& p : fixed) p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    const auto reg = register_points(fixed, moving);
    EXPECT_NEAR(reg.T_ct_tracker.linear().determinant(), 1.0, 1e-12);
    EXPECT_LT((reg.T_ct_tracker.linear() - horn_rotation(fixed, moving)).cwiseAbs().maxCoeff(), 1e-8) << trial;
  }
}

TEST(Registration, DegenerateInputsThrow) {
  const Points three = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}};
  const Points two = {{0, 0, 0}, {10, 0, 0}};
  expect_argument_error([&] { register_points(two, two); }, "at least 3");
  expect_argument_error([&] { register_points(three, two); }, "3 fixed points but 2 moving");
  Points bad = three;
  bad[1].y() = std::nan("");
  expect_argument_error([&] { register_points(three, bad); }, "moving_tracker_mm: point 1 is not finite");
  expect_argument_error([&] { register_points(bad, three); }, "fixed_ct_mm: point 1 is not finite");
  bad[1] = {std::numeric_limits<double>::infinity(), 0, 0};
  expect_argument_error([&] { register_points(three, bad); }, "not finite");
  const Points line = {{0, 0, 0}, {10, 10, 10}, {20, 20, 20}, {-5, -5, -5}};
  const Points four = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}, {0, 0, 10}};
  expect_argument_error([&] { register_points(line, four); }, "fixed_ct_mm: the points are collinear");
  expect_argument_error([&] { register_points(four, line); }, "moving_tracker_mm: the points are collinear");
  const Points same(4, Eigen::Vector3d(100, 200, 300));
  expect_argument_error([&] { register_points(four, same); }, "the points coincide");
  expect_argument_error([&] { register_points_excluding(four, four, 4); }, "out of range");
  expect_argument_error([&] { register_points_excluding(three, three, 0); }, "at least 3");
  // Collinear once the fourth point is dropped.
  const Points line_plus = {{0, 0, 0}, {10, 0, 0}, {20, 0, 0}, {0, 10, 0}};
  expect_argument_error([&] { register_points_excluding(line_plus, four, 3); }, "collinear");
  EXPECT_NO_THROW(register_points_excluding(line_plus, four, 0));
}

TEST(Registration, ExclusionPicksTheCorruptedFiducial) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 10; ++trial) {
    const Points moving = random_points(rng, 6, 50.0);
    const Eigen::Isometry3d T_true = random_rigid(rng);
    Points fixed = transformed(T_true, moving);
    const std::size_t bad = static_cast<std::size_t>(trial % 6);
    const Eigen::Vector3d corruption(3.0, -2.0, 4.0);
    fixed[bad] += corruption;
    const auto full = register_points(fixed, moving);
    EXPECT_EQ(full.worst_index, bad) << trial;
    EXPECT_GT(full.fre_rms_mm, 0.5);
    const auto loo = register_points_excluding(fixed, moving, full.worst_index);
    EXPECT_EQ(loo.excluded_index, bad);
    EXPECT_LT(loo.fre_rms_mm, 1e-9);
    EXPECT_LT((loo.T_ct_tracker.matrix() - T_true.matrix()).cwiseAbs().maxCoeff(), 1e-9);
    ASSERT_EQ(loo.residual_mm.size(), 6u);
    EXPECT_NEAR(loo.residual_mm[bad], corruption.norm(), 1e-9);  // measured with the clean fit
    EXPECT_NE(loo.worst_index, bad);                             // worst among the used pairs
    // Brute force: dropping any other fiducial leaves a worse fit.
    for (std::size_t k = 0; k < 6; ++k) {
      if (k != bad) {
        EXPECT_GT(register_points_excluding(fixed, moving, k).fre_rms_mm, 0.1);
      }
    }
  }
}

TEST(Registration, TreClosedForms) {
  const Points f = {{2, 3, 4}, {5, 0, 0}, {0, 5, 0}, {-3, -1, 7}};
  const Eigen::Vector3d c = (f[0] + f[1] + f[2] + f[3]) / 4.0;
  EXPECT_NEAR(predicted_tre_mm(f, 0.4, c), 0.4 / 2.0, 1e-12);  // at the centroid: FLE / sqrt(N)
  // Octahedron of radius a (isotropic scatter): f_k^2 = 2a^2/3 for any axis, sum d_k^2 = 2|r|^2,
  // so TRE^2 = FLE^2/N (1 + |r|^2/a^2).
  const double a = 50.0;
  const Eigen::Vector3d o(10, -20, 30);
  const Points oct = {o + Eigen::Vector3d(a, 0, 0), o - Eigen::Vector3d(a, 0, 0), o + Eigen::Vector3d(0, a, 0),
                      o - Eigen::Vector3d(0, a, 0), o + Eigen::Vector3d(0, 0, a), o - Eigen::Vector3d(0, 0, a)};
  const Eigen::Vector3d r(10, 20, 30);
  EXPECT_NEAR(predicted_tre_mm(oct, 0.3, o + r), 0.3 * std::sqrt((1.0 + r.squaredNorm() / (a * a)) / 6.0), 1e-12);
  expect_argument_error([&] { predicted_tre_mm({f[0], f[1]}, 0.3, c); }, "at least 3");
  expect_argument_error([&] { predicted_tre_mm(f, -1.0, c); }, "fle_rms_mm");
  expect_argument_error([&] { predicted_tre_mm(f, 0.3, Eigen::Vector3d(0, std::nan(""), 0)); }, "target");
  expect_argument_error([&] { predicted_tre_mm({{0, 0, 0}, {1, 1, 1}, {2, 2, 2}}, 0.3, c); }, "collinear");
}

TEST(Registration, MonteCarloMatchesTreAndFrePredictions) {
  // Six fiducials on a jaw-like arch (not symmetric), FLE 0.25 mm 3D RMS, isotropic Gaussian.
  const Points fid_ct = {{-45, 10, 0}, {-30, -25, 8}, {0, -40, 12}, {32, -22, 5}, {46, 12, -3}, {5, -10, 35}};
  const std::size_t n = fid_ct.size();
  const double fle = 0.25;
  const std::vector<Eigen::Vector3d> targets = {{0, -15, 10}, {0, -60, -30}, {70, 20, 40}, {-20, 40, -50}};
  std::mt19937_64 rng(2024);
  const Eigen::Isometry3d T_tracker_ct = random_rigid(rng);
  const Points fid_tracker = transformed(T_tracker_ct, fid_ct);
  std::normal_distribution<double> noise(0.0, fle / std::sqrt(3.0));
  std::vector<double> tre_sq(targets.size(), 0.0);
  double fre_sq = 0.0;
  const int trials = 2000;
  for (int t = 0; t < trials; ++t) {
    Points measured = fid_tracker;
    for (auto& p : measured) p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    const auto reg = register_points(fid_ct, measured);
    fre_sq += reg.fre_rms_mm * reg.fre_rms_mm;
    for (std::size_t k = 0; k < targets.size(); ++k)
      tre_sq[k] += (reg.T_ct_tracker * (T_tracker_ct * targets[k]) - targets[k]).squaredNorm();
  }
  for (std::size_t k = 0; k < targets.size(); ++k) {
    const double predicted = std::pow(predicted_tre_mm(fid_ct, fle, targets[k]), 2);
    const double measured = tre_sq[k] / trials;
    EXPECT_NEAR(measured / predicted, 1.0, 0.10) << "target " << k << ": " << measured << " vs " << predicted;
    RecordProperty("tre_ratio_" + std::to_string(k), std::to_string(measured / predicted));
  }
  const double expected_fre_sq = (1.0 - 2.0 / static_cast<double>(n)) * fle * fle;
  EXPECT_NEAR(fre_sq / trials / expected_fre_sq, 1.0, 0.10) << fre_sq / trials << " vs " << expected_fre_sq;
  RecordProperty("fre_ratio", std::to_string(fre_sq / trials / expected_fre_sq));
}

/// Poses of a probe pivoting about pivot_tracker with tip tip_probe, rotations up to max_deg about
/// random axes around a base orientation.
std::vector<Eigen::Isometry3d> pivot_poses(std::mt19937_64& rng, std::size_t n, double max_deg,
                                           const Eigen::Vector3d& tip_probe, const Eigen::Vector3d& pivot_tracker) {
  const Eigen::Matrix3d base = random_rotation(rng);
  std::uniform_real_distribution<double> angle(-max_deg * std::numbers::pi / 180.0, max_deg * std::numbers::pi / 180.0);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Eigen::Isometry3d> poses;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(angle(rng), axis).toRotationMatrix() * base;
    T.translation() = pivot_tracker - T.linear() * tip_probe;
    poses.push_back(T);
  }
  return poses;
}

TEST(PivotCalibration, ExactPosesRecoverTipAndPivot) {
  std::mt19937_64 rng(17);
  const Eigen::Vector3d tip(3.5, -2.0, 152.0), pivot(120.0, -40.0, -1350.0);
  const auto poses = pivot_poses(rng, 20, 30.0, tip, pivot);
  const auto res = pivot_calibration(poses);
  EXPECT_LT((res.tip_probe_mm - tip).norm(), 1e-9);
  EXPECT_LT((res.pivot_tracker_mm - pivot).norm(), 1e-9);
  EXPECT_LT(res.rms_mm, 1e-9);
  ASSERT_EQ(res.residual_mm.size(), poses.size());
}

TEST(PivotCalibration, NoisyPosesRecoverTipToTenthMillimetre) {
  std::mt19937_64 rng(19);
  const Eigen::Vector3d tip(-1.0, 4.0, 140.0), pivot(-60.0, 15.0, -1100.0);
  auto poses = pivot_poses(rng, 200, 30.0, tip, pivot);
  const double sigma = 0.1;  // per axis, on the probe position
  std::normal_distribution<double> noise(0.0, sigma);
  for (auto& T : poses) T.translation() += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  const auto res = pivot_calibration(poses);
  // Closed-form covariance of the least-squares estimate, sigma^2 (A^T A)^-1, with
  // A^T A = [[N I, -sum R_i^T], [-sum R_i, N I]]: the error should be within 4 of its RMS.
  Eigen::Matrix<double, 6, 6> normal = Eigen::Matrix<double, 6, 6>::Zero();
  for (const auto& T : poses) {
    normal.block<3, 3>(0, 0) += Eigen::Matrix3d::Identity();
    normal.block<3, 3>(3, 3) += Eigen::Matrix3d::Identity();
    normal.block<3, 3>(0, 3) -= T.linear().transpose();
    normal.block<3, 3>(3, 0) -= T.linear();
  }
  const Eigen::Matrix<double, 6, 6> cov = sigma * sigma * normal.inverse();
  const double tip_rms = std::sqrt(cov.block<3, 3>(0, 0).trace());
  EXPECT_LT(tip_rms, 0.1);
  EXPECT_LT((res.tip_probe_mm - tip).norm(), 4.0 * tip_rms);
  EXPECT_LT((res.tip_probe_mm - tip).norm(), 0.15);
  EXPECT_LT((res.pivot_tracker_mm - pivot).norm(), 0.15);
  RecordProperty("tip_rms_predicted_mm", std::to_string(tip_rms));
  RecordProperty("tip_error_mm", std::to_string((res.tip_probe_mm - tip).norm()));
  // Least-squares residual: E[rms^2] = sigma^2 (3N - 6) / N.
  const double n = static_cast<double>(poses.size());
  EXPECT_NEAR(res.rms_mm / (sigma * std::sqrt((3.0 * n - 6.0) / n)), 1.0, 0.15);
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const double e = (poses[i] * res.tip_probe_mm - res.pivot_tracker_mm).norm();
    EXPECT_NEAR(res.residual_mm[i], e, 1e-9);
    sum_sq += e * e;
  }
  EXPECT_NEAR(res.rms_mm, std::sqrt(sum_sq / n), 1e-12);
}

TEST(PivotCalibration, InsufficientRotationThrows) {
  std::mt19937_64 rng(23);
  const Eigen::Vector3d tip(0, 0, 150), pivot(10, 20, -1000);
  // One orientation only.
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = pivot - tip;
  expect_argument_error([&] { pivot_calibration({T, T, T, T}); }, "do not span");
  // Rotations about a single axis leave the tip along that axis undetermined.
  std::vector<Eigen::Isometry3d> one_axis;
  for (int i = 0; i < 10; ++i) {
    Eigen::Isometry3d P = Eigen::Isometry3d::Identity();
    P.linear() = Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    P.translation() = pivot - P.linear() * tip;
    one_axis.push_back(P);
  }
  expect_argument_error([&] { pivot_calibration(one_axis); }, "do not span");
  expect_argument_error([&] { pivot_calibration(pivot_poses(rng, 30, 0.05, tip, pivot)); }, "do not span");
  EXPECT_NO_THROW(pivot_calibration(pivot_poses(rng, 30, 10.0, tip, pivot)));
  expect_argument_error([&] { pivot_calibration({T, T}); }, "at least 3 poses");
  auto bad = pivot_poses(rng, 10, 30.0, tip, pivot);
  bad[4].translation().x() = std::nan("");
  expect_argument_error([&] { pivot_calibration(bad); }, "pose 4 is not finite");
}

}  // namespace
