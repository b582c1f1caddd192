// Hold-still averaging (navigation/pose_average.h) against closed forms: the chordal mean of
// rotations about one axis is the circular mean of their angles, atan2(sum sin, sum cos); of a
// symmetric set R exp(+-w) it is R; of two rotations, the slerp midpoint; the quaternions' signs do
// not matter. Spread and drift of a straight, even move: SD = d sqrt((n^2 - 1) / 12), drift = n d / 2.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "engine/error.h"
#include "navigation/pose_average.h"

namespace {

using Eigen::AngleAxisd;
using Eigen::Isometry3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;
using og::nav::mean_pose;
using og::nav::mean_rotation;
using og::nav::pose_spread;

double angle_between(const Quaterniond& a, const Quaterniond& b) { return a.angularDistance(b); }

TEST(PoseAverage, RotationsAboutOneAxisAverageToTheCircularMeanOfTheirAngles) {
  const Vector3d axis = Vector3d(0.3, -1, 0.5).normalized();
  const Quaterniond base(AngleAxisd(0.7, Vector3d(1, 2, 3).normalized()));
  for (const std::vector<double>& angles : {std::vector<double>{0.1, 0.25, -0.05, 0.4}, std::vector<double>{1.2, 2.9, -2.8, 0.3},
                                            std::vector<double>{3.0, -3.0}}) {
    std::vector<Quaterniond> q;
    double s = 0, c = 0;
    for (double a : angles) {
      q.push_back(Quaterniond(AngleAxisd(a, axis)) * base);
      s += std::sin(a);
      c += std::cos(a);
    }
    const Quaterniond want = Quaterniond(AngleAxisd(std::atan2(s, c), axis)) * base;
    EXPECT_LT(angle_between(mean_rotation(q), want), 1e-12) << angles.front();
  }
}

TEST(PoseAverage, ASymmetricSetAveragesToItsCentreAndTwoToTheSlerpMidpoint) {
  const Quaterniond R(AngleAxisd(2.1, Vector3d(-1, 0.4, 0.2).normalized()));
  std::vector<Quaterniond> q;
  for (const Vector3d& w : {Vector3d(0.2, 0, 0), Vector3d(0, 0.3, 0.1), Vector3d(0.05, -0.02, 0.4)}) {
    q.push_back(R * Quaterniond(AngleAxisd(w.norm(), w.normalized())));
    q.push_back(R * Quaterniond(AngleAxisd(-w.norm(), w.normalized())));
  }
  EXPECT_LT(angle_between(mean_rotation(q), R), 1e-12);
  const Quaterniond a(AngleAxisd(0.3, Vector3d::UnitX())), b(AngleAxisd(1.7, Vector3d(0, 1, 1).normalized()));
  EXPECT_LT(angle_between(mean_rotation({a, b}), a.slerp(0.5, b)), 1e-12);
}

TEST(PoseAverage, TheSignOfEachQuaternionDoesNotMatter) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 1);
  std::vector<Quaterniond> q, flipped;
  for (int i = 0; i < 20; ++i) {
    const Vector3d w(0.1 * n(rng), 0.1 * n(rng), 0.1 * n(rng));
    q.push_back(Quaterniond(AngleAxisd(0.9, Vector3d::UnitY())) * Quaterniond(AngleAxisd(w.norm(), w.normalized())));
    flipped.push_back(i % 3 ? q.back() : Quaterniond(-q.back().coeffs()));
  }
  EXPECT_LT(angle_between(mean_rotation(q), mean_rotation(flipped)), 1e-12);
}

TEST(PoseAverage, MeanPoseTranslationIsTheArithmeticMean) {
  std::vector<Isometry3d> T;
  Vector3d sum = Vector3d::Zero();
  for (int i = 0; i < 5; ++i) {
    Isometry3d t = Isometry3d::Identity();
    t.linear() = AngleAxisd(0.01 * i, Vector3d::UnitZ()).toRotationMatrix();
    t.translation() = Vector3d(i, 2.0 * i * i, -3);
    sum += t.translation();
    T.push_back(t);
  }
  const Isometry3d m = mean_pose(T);
  EXPECT_LT((m.translation() - sum / 5.0).norm(), 1e-12);
  EXPECT_NEAR(AngleAxisd(m.linear()).angle(), 0.02, 1e-12);
  EXPECT_NEAR(m.linear().determinant(), 1.0, 1e-12);
}

TEST(PoseAverage, SpreadAndDriftOfAnEvenStraightMove) {
  const int n = 10;
  const double d = 1.0 / (n - 1);  // 1 mm in all over the window
  std::vector<Isometry3d> T;
  for (int i = 0; i < n; ++i) {
    Isometry3d t = Isometry3d::Identity();
    t.translation() = Vector3d(0, d * i, 0);
    T.push_back(t);
  }
  const auto s = pose_spread(T, {Vector3d(5, 0, 0), Vector3d(0, 0, 100)});
  EXPECT_NEAR(s.sd_mm, d * std::sqrt((n * n - 1) / 12.0), 1e-12);
  EXPECT_NEAR(s.drift_mm, n / 2.0 * d, 1e-12);  // 0.56 mm: refused by the default 0.25 mm limit
  // A still pose: nothing.
  const auto still = pose_spread(std::vector<Isometry3d>(4, T[3]), {Vector3d(1, 2, 3)});
  EXPECT_EQ(still.sd_mm, 0.0);
  EXPECT_EQ(still.drift_mm, 0.0);
  EXPECT_EQ(pose_spread({T[0]}, {Vector3d::Zero()}).drift_mm, 0.0);
}

TEST(PoseAverage, BadInputIsAnArgumentError) {
  EXPECT_THROW(mean_rotation({}), og::ArgumentError);
  EXPECT_THROW(mean_rotation({Quaterniond(0, 0, 0, 0)}), og::ArgumentError);
  EXPECT_THROW(mean_rotation({Quaterniond(NAN, 0, 0, 1)}), og::ArgumentError);
  EXPECT_THROW(mean_pose({}), og::ArgumentError);
  EXPECT_THROW(pose_spread({}, {Vector3d::Zero()}), og::ArgumentError);
  EXPECT_THROW(pose_spread({Isometry3d::Identity()}, {}), og::ArgumentError);
}

}  // namespace
