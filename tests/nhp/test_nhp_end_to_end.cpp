// End to end on the sample CT: simulated photographs (the thesis's camera, 10 ceramic markers of
// 4 mm, random head poses) -> markers detected in the photo and in the CT with the markers burnt
// in -> matched without any ordering -> POSIT -> refined -> the head angles against the truth.
// (The 20-pose run with its statistics is `orthoguide nhp evaluate`, docs/nhp.md.)
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <random>

#include "../engine/test_support.h"
#include "engine/volume.h"
#include "nhp/simulate.h"
#include "nhp/solve.h"

using namespace og::nhp;

TEST(NhpEndToEnd, SimulatedPhotographsOfTheSampleGiveTheHeadPose) {
  OG_REQUIRE_SAMPLE(path);
  og::Volume ct = og::read_volume(path);
  SimulationOptions o;
  o.markers.count = 10;
  o.markers.diameter_mm = 4.0;
  o.markers.seed = 7;
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> angle(-10.0, 10.0);
  // The markers sit at the same places for every pose (same seed): burn them in once.
  o.pose = {0, 0, 0};
  const SimulationResult first = simulate_photo(ct, o);
  og::Volume with_markers = ct;
  burn_markers(with_markers, first.markers_ct_mm, o.markers.diameter_mm);
  const auto ct_markers = detect_ct_markers(with_markers);
  ASSERT_GE(ct_markers.size(), 8u);
  for (int trial = 0; trial < 4; ++trial) {
    o.pose = {angle(rng), angle(rng), angle(rng)};
    o.noise_seed = uint32_t(100 + trial);
    const SimulationResult sim = simulate_photo(ct, o);
    ASSERT_EQ(sim.markers_ct_mm.size(), first.markers_ct_mm.size());
    for (size_t i = 0; i < sim.markers_ct_mm.size(); ++i) ASSERT_LT((sim.markers_ct_mm[i] - first.markers_ct_mm[i]).norm(), 1e-9);
    const NhpSolution s = solve_nhp(detect_photo_markers(sim.photo), ct_markers, o.camera);
    EXPECT_GE(s.correspondence.pairs.size(), 7u);
    EXPECT_FALSE(s.correspondence.ambiguous);
    EXPECT_LT(s.refined.rms_px, 2.0);
    // Each angle within 0.3 deg (the 20-pose run: |mean| <= 0.1, SD <= 0.06 deg).
    EXPECT_NEAR(s.angles.roll_deg, o.pose.roll_deg, 0.3) << "trial " << trial;
    EXPECT_NEAR(s.angles.pitch_deg, o.pose.pitch_deg, 0.3) << "trial " << trial;
    EXPECT_NEAR(s.angles.yaw_deg, o.pose.yaw_deg, 0.3) << "trial " << trial;
    // The frame applied to the case: CT -> NHP is a rotation, and its angles are the solution's.
    EXPECT_NEAR(s.R_nhp_ct.determinant(), 1.0, 1e-9);
    const HeadAngles back = decompose_head_angles(s.R_nhp_ct * og::R_anat_lps().transpose());
    EXPECT_NEAR(back.pitch_deg, s.angles.pitch_deg, 1e-9);
  }
}

TEST(NhpSolve, ThePhotographWithTheCtWithoutMarkersSaysTheCtMayBeTheWrongOne) {
  // The case: a photograph of the head with its markers, solved against the sample CT as
  // scanned (no markers): whatever the CT detection finds, the message says what to check.
  OG_REQUIRE_SAMPLE(path);
  const og::Volume ct = og::read_volume(path);
  SimulationOptions o;
  o.markers.count = 10;
  o.markers.diameter_mm = 4.0;
  o.markers.seed = 7;
  const SimulationResult sim = simulate_photo(ct, o);
  const auto ct_markers = detect_ct_markers(ct);  // the CT without the markers burnt in
  try {
    const NhpSolution s = solve_nhp(detect_photo_markers(sim.photo), ct_markers, o.camera);
    FAIL() << "solved against a CT without markers: " << s.correspondence.pairs.size() << " pairs, " << s.refined.rms_px << " px";
  } catch (const og::ArgumentError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("Is this the CT taken with the markers on?"), std::string::npos) << m;
  }
}
