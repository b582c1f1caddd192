// The shared frame conventions (engine/frames.h) against closed forms: the CT's anatomical axes,
// head angles one at a time (the signs the header states), compose/decompose round trips over
// the whole range including pitch near +-90 deg, and the view frame of the CT's own axes.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "engine/frames.h"

namespace {

using Eigen::Vector3d;

TEST(Frames, TheCtsAnatomicalAxesAreLpsRenamed) {
  const Eigen::Matrix3d R = og::R_anat_lps();
  EXPECT_EQ(R * Vector3d(1, 0, 0), Vector3d(-1, 0, 0));  // patient left -> -right
  EXPECT_EQ(R * Vector3d(0, 1, 0), Vector3d(0, -1, 0));  // posterior -> -anterior
  EXPECT_EQ(R * Vector3d(0, 0, 1), Vector3d(0, 0, 1));   // superior stays
  EXPECT_DOUBLE_EQ(R.determinant(), 1.0);
  EXPECT_EQ(og::view_frame_of(R), Eigen::Matrix3d::Identity()) << "the CT's own axes: the world's standard views";
}

TEST(Frames, EachHeadAngleTurnsTheWayTheHeaderSays) {
  const double s = std::sin(og::deg_to_rad(10));
  // roll about y (anterior): the top of the head (+z) toward the patient's right (+x).
  EXPECT_NEAR((og::compose_head_angles({10, 0, 0}) * Vector3d::UnitZ()).x(), s, 1e-15);
  // pitch about x (right): anterior (+y) turns superior (+z), the chin rises.
  EXPECT_NEAR((og::compose_head_angles({0, 10, 0}) * Vector3d::UnitY()).z(), s, 1e-15);
  // yaw about z (superior): the face (+y) toward the patient's left (-x).
  EXPECT_NEAR((og::compose_head_angles({0, 0, 10}) * Vector3d::UnitY()).x(), -s, 1e-15);
}

TEST(Frames, ComposeAndDecomposeAreInverse) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> any(-179.9, 179.9), pitch(-89.999, 89.999);
  for (int i = 0; i < 2000; ++i) {
    const og::HeadAngles a{any(rng), pitch(rng), any(rng)};
    const og::HeadAngles b = og::decompose_head_angles(og::compose_head_angles(a));
    EXPECT_NEAR(b.roll_deg, a.roll_deg, 1e-9);
    EXPECT_NEAR(b.pitch_deg, a.pitch_deg, 1e-9);
    EXPECT_NEAR(b.yaw_deg, a.yaw_deg, 1e-9);
  }
  // Pitch at 89.999 deg keeps its digits (an asin of one entry would lose about half of them).
  const og::HeadAngles steep = og::decompose_head_angles(og::compose_head_angles({0, 89.99999, 0}));
  EXPECT_NEAR(steep.pitch_deg, 89.99999, 1e-9);
  EXPECT_DOUBLE_EQ(og::rad_to_deg(og::deg_to_rad(33.0)), 33.0);
}

}  // namespace
