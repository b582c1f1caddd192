// The transform chain (eq. 12-15) against a simulated operating room: the ground truth is the
// poses of the skull (CT frame), the markers and the bone in the tracker frame, chosen at random;
// the samples the chain sees are computed from them, and its output is compared with the truth.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "engine/error.h"
#include "navigation/transform_chain.h"
#include "planning/relocation.h"

namespace og::nav {
namespace {

using Eigen::Isometry3d;
using Eigen::Vector3d;

constexpr std::int64_t kMs = 1'000'000;
constexpr double kPi = 3.14159265358979323846;

/// A random rigid transform: uniform rotation (normalised Gaussian quaternion), translation within +-t_mm.
Isometry3d random_rigid(std::mt19937& rng, double t_mm) {
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(-t_mm, t_mm);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  Isometry3d T = Isometry3d::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = Vector3d(u(rng), u(rng), u(rng));
  return T;
}

/// A rotation by angle_deg about axis through center, written out with Rodrigues' formula.
Isometry3d rotation_about_point(const Vector3d& center, Vector3d axis, double angle_deg) {
  axis.normalize();
  const double a = angle_deg * kPi / 180;
  Eigen::Matrix3d K;
  K << 0, -axis.z(), axis.y(), axis.z(), 0, -axis.x(), -axis.y(), axis.x(), 0;
  Isometry3d T = Isometry3d::Identity();
  T.linear() = Eigen::Matrix3d::Identity() + std::sin(a) * K + (1 - std::cos(a)) * K * K;
  T.translation() = center - T.linear() * center;
  return T;
}

Isometry3d translation(const Vector3d& t) {
  Isometry3d T = Isometry3d::Identity();
  T.translation() = t;
  return T;
}

/// The simulated case: the truth in the CT frame (skull-fixed) and the plan.
struct World {
  Isometry3d T_ct_head;       ///< head marker, screwed to the skull
  Isometry3d T_ct_maxR;       ///< registration-splint marker at registration
  Isometry3d T_ct_maxPi;      ///< intermediate-splint marker with the maxilla in its CT position
  plan::NavigationPlan plan;
  ChainCalibration calibration;

  /// The two samples the tracker gives with the skull at T_tracker_ct and the maxilla moved by
  /// D_ct (CT frame) from its CT position: the marker rides on the bone.
  std::pair<Isometry3d, Isometry3d> samples(const Isometry3d& T_tracker_ct, const Isometry3d& D_ct) const {
    return {T_tracker_ct * T_ct_head, T_tracker_ct * D_ct * T_ct_maxPi};
  }
};

World make_world(std::uint32_t seed, bool tilted_frame) {
  std::mt19937 rng(seed);
  World w;
  w.T_ct_head = random_rigid(rng, 150);
  w.T_ct_maxR = random_rigid(rng, 120);
  w.T_ct_maxPi = random_rigid(rng, 120);
  w.plan.frame = plan::ct_anatomical_frame();
  if (tilted_frame) {
    w.plan.frame.source = "nhp";
    w.plan.frame.T_anat_ct = rotation_about_point(Vector3d(3, -40, 20), Vector3d(1, 0.3, -0.2), 9) *
                             w.plan.frame.T_anat_ct;
  }
  plan::NavigationSegment maxilla;
  maxilla.name = "maxilla";
  maxilla.T_plan_init = translation(Vector3d(-1.5, -4, 2.5)) *
                        rotation_about_point(Vector3d(0, -60, -30), Vector3d(0.2, 1, 0.4), 4);
  plan::NavigationSegment mandible;
  mandible.name = "mandible";
  mandible.T_plan_init = translation(Vector3d(0, -6, 0));
  w.plan.segments = {mandible, maxilla};
  std::uniform_real_distribution<double> u(-40, 40);
  for (int i = 0; i < 6; ++i) {
    plan::PointOfInterest p;
    p.name = std::string("p").append(std::to_string(i));
    p.segment = "maxilla";
    p.initial_ct_mm = Vector3d(u(rng), u(rng) - 60, u(rng) - 30);
    p.planned_ct_mm = maxilla.T_plan_init * p.initial_ct_mm;
    w.plan.points.push_back(p);
    if (i == 2) {  // a point on another segment and one on none, which the maxilla chain ignores
      plan::PointOfInterest m{"menton", "mandible", Vector3d(0, -70, -80), Vector3d(0, -76, -80)};
      plan::PointOfInterest n{"nasion", "", Vector3d(0, -90, 40), Vector3d(0, -90, 40)};
      w.plan.points.push_back(m);
      w.plan.points.push_back(n);
    }
  }

  // Registration: the skull somewhere in the room; the registration found T_ct_tracker exactly.
  const Isometry3d T_tracker_ct_reg = random_rigid(rng, 800);
  const Isometry3d T_ct_tracker = T_tracker_ct_reg.inverse();
  // Start of tracking: the patient has moved, the intermediate splint and its marker are on.
  const Isometry3d T_tracker_ct_init = random_rigid(rng, 800);
  w.calibration = calibrate_chain(T_ct_tracker, T_tracker_ct_reg * w.T_ct_maxR, T_tracker_ct_reg * w.T_ct_head,
                                  T_tracker_ct_init * w.T_ct_head, T_tracker_ct_init * w.T_ct_maxPi);
  return w;
}

PoseSample sample(const Isometry3d& T, std::int64_t t_ns, ToolStatus status = ToolStatus::Ok) {
  return PoseSample{T, t_ns, status};
}

double max_abs(const Eigen::Matrix4d& m) { return m.cwiseAbs().maxCoeff(); }

TEST(TransformChain, CalibrationMatchesTheTruth) {
  const World w = make_world(1, false);
  EXPECT_LT(max_abs(w.calibration.T_ct_maxR.matrix() - w.T_ct_maxR.matrix()), 1e-9);     // eq. 12
  EXPECT_LT(max_abs(w.calibration.T_ct_head().matrix() - w.T_ct_head.matrix()), 1e-9);
  EXPECT_LT(max_abs(w.calibration.T_ct_maxPi().matrix() - w.T_ct_maxPi.matrix()), 1e-9);  // eq. 14
  EXPECT_LT(max_abs(w.calibration.T_maxR_maxPi().matrix() - (w.T_ct_maxR.inverse() * w.T_ct_maxPi).matrix()),
            1e-9);  // eq. 13
}

TEST(TransformChain, PlannedMoveGivesZeroDiscrepancy) {
  for (std::uint32_t seed = 1; seed <= 20; ++seed) {
    const World w = make_world(seed, seed % 2 == 0);
    const TransformChain chain(w.calibration, w.plan, "maxilla");
    std::mt19937 rng(seed + 1000);
    const auto [head, max] = w.samples(random_rigid(rng, 800), w.plan.segments[1].T_plan_init);
    const ChainResult r = chain.evaluate(sample(head, 5 * kMs), sample(max, 7 * kMs), 50 * kMs);
    ASSERT_TRUE(r.valid()) << r.reason;
    EXPECT_EQ(r.reason, "");
    // eq. 15 against the truth: the marker rides on the moved bone.
    EXPECT_LT(max_abs(r.reading->T_ct_maxP.matrix() - (w.plan.segments[1].T_plan_init * w.T_ct_maxPi).matrix()), 1e-9);
    EXPECT_LT(max_abs(r.reading->T_now_init.matrix() - w.plan.segments[1].T_plan_init.matrix()), 1e-9);
    ASSERT_EQ(r.reading->points.size(), 6u);  // only the maxilla's points, in plan order
    for (std::size_t i = 0; i < 6; ++i) {
      const PointDiscrepancy& d = r.reading->points[i];
      EXPECT_EQ(d.name, std::string("p").append(std::to_string(i)));
      EXPECT_LT(d.distance_mm, 1e-9);
      EXPECT_LT(d.delta_anat_mm.cwiseAbs().maxCoeff(), 1e-9);
    }
    EXPECT_LT(r.reading->residual.translation_mm, 1e-9);
    EXPECT_LT(r.reading->residual.rotation_deg, 1e-6);
  }
}

TEST(TransformChain, UnmovedBoneShowsThePlannedMoveStillToDo) {
  const World w = make_world(3, false);
  const TransformChain chain(w.calibration, w.plan, "maxilla");
  std::mt19937 rng(77);
  const auto [head, max] = w.samples(random_rigid(rng, 800), Isometry3d::Identity());
  const ChainResult r = chain.evaluate(sample(head, 0), sample(max, 0), 0);
  ASSERT_TRUE(r.valid()) << r.reason;
  for (std::size_t i = 0; i < 6; ++i) {
    const plan::PointOfInterest& p = w.plan.points[i < 3 ? i : i + 2];
    const PointDiscrepancy& d = r.reading->points[i];
    EXPECT_LT((d.current_ct_mm - p.initial_ct_mm).norm(), 1e-9);
    EXPECT_NEAR(d.distance_mm, (p.initial_ct_mm - p.planned_ct_mm).norm(), 1e-9);
    // ct_anatomical_frame: x_anat = -x_ct, y_anat = -y_ct, z_anat = z_ct.
    const Vector3d delta = p.initial_ct_mm - p.planned_ct_mm;
    EXPECT_LT((d.delta_anat_mm - Vector3d(-delta.x(), -delta.y(), delta.z())).norm(), 1e-9);
  }
  EXPECT_NEAR(r.reading->residual.rotation_deg, 4, 1e-9);
}

TEST(TransformChain, TwoMillimetresAnteriorOfThePlanReadsDyPlusTwo) {
  for (bool tilted : {false, true}) {
    const World w = make_world(tilted ? 11 : 12, tilted);
    const TransformChain chain(w.calibration, w.plan, "maxilla");
    // +2 mm along the anatomical y axis (anterior), written in CT: T_anat_ct^-1 * T(0, 2, 0) * T_anat_ct.
    const Isometry3d& A = w.plan.frame.T_anat_ct;
    const Isometry3d D = A.inverse() * translation(Vector3d(0, 2, 0)) * A * w.plan.segments[1].T_plan_init;
    std::mt19937 rng(5);
    const auto [head, max] = w.samples(random_rigid(rng, 800), D);
    const ChainResult r = chain.evaluate(sample(head, 100 * kMs), sample(max, 100 * kMs), 100 * kMs);
    ASSERT_TRUE(r.valid()) << r.reason;
    for (const PointDiscrepancy& d : r.reading->points) {
      EXPECT_NEAR(d.delta_anat_mm.x(), 0, 1e-9) << d.name;
      EXPECT_NEAR(d.delta_anat_mm.y(), 2, 1e-9) << d.name;
      EXPECT_NEAR(d.delta_anat_mm.z(), 0, 1e-9) << d.name;
      EXPECT_NEAR(d.distance_mm, 2, 1e-9) << d.name;
    }
    if (!tilted) {  // anterior is -y in LPS
      EXPECT_NEAR(r.reading->points[0].current_ct_mm.y() - r.reading->points[0].planned_ct_mm.y(), -2, 1e-9);
    }
    EXPECT_LT((r.reading->residual.translation_anat_mm - Vector3d(0, 2, 0)).norm(), 1e-9);
    EXPECT_NEAR(r.reading->residual.translation_mm, 2, 1e-9);
    EXPECT_LT(r.reading->residual.rotation_deg, 1e-6);
  }
}

TEST(TransformChain, ResidualRotationAndTranslationAtTheReferencePoint) {
  const World w = make_world(21, true);
  const Vector3d centroid_initial(4, -55, -25);
  const TransformChain chain(w.calibration, w.plan, "maxilla", {}, centroid_initial);
  const Isometry3d& P = w.plan.segments[1].T_plan_init;
  // 3 degrees about an axis through a point 30 mm from the planned reference: the reference
  // moves by 2 * 30 * sin(1.5 deg) on a chord perpendicular to the axis.
  const Vector3d ref_planned = P * centroid_initial;
  const Vector3d axis(0, 0, 1);
  const Vector3d center = ref_planned + Vector3d(30, 0, 0);
  const Isometry3d D = rotation_about_point(center, axis, 3) * P;
  std::mt19937 rng(9);
  const auto [head, max] = w.samples(random_rigid(rng, 800), D);
  const ChainResult r = chain.evaluate(sample(head, 0), sample(max, 0), 0);
  ASSERT_TRUE(r.valid()) << r.reason;
  EXPECT_NEAR(r.reading->residual.rotation_deg, 3, 1e-9);
  EXPECT_NEAR(r.reading->residual.translation_mm, 2 * 30 * std::sin(1.5 * kPi / 180), 1e-9);
  EXPECT_LT((r.reading->residual.reference_planned_ct_mm - ref_planned).norm(), 1e-9);
  EXPECT_EQ((chain.reference_initial_ct_mm() - centroid_initial).norm(), 0.0);  // exact copy
}

TEST(TransformChain, DefaultReferenceIsTheCentroidOfTheSegmentsPoints) {
  const World w = make_world(4, false);
  const TransformChain chain(w.calibration, w.plan, "maxilla");
  Vector3d sum = Vector3d::Zero();
  for (const plan::PointOfInterest& p : w.plan.points)
    if (p.segment == "maxilla") sum += p.initial_ct_mm;
  EXPECT_LT((chain.reference_initial_ct_mm() - sum / 6).norm(), 1e-12);
}

TEST(TransformChain, PatientMotionIsCancelledByTheHeadMarker) {
  const World w = make_world(8, true);
  const TransformChain chain(w.calibration, w.plan, "maxilla");
  const Isometry3d D = rotation_about_point(Vector3d(2, -50, -20), Vector3d(1, 0.5, 0), 2.5) *
                       translation(Vector3d(0.7, -1.2, 0.4));
  std::mt19937 rng(31);
  std::vector<ChainReading> readings;
  for (int k = 0; k < 5; ++k) {
    const auto [head, max] = w.samples(random_rigid(rng, 900), D);
    const ChainResult r = chain.evaluate(sample(head, 0), sample(max, 0), 0);
    ASSERT_TRUE(r.valid()) << r.reason;
    readings.push_back(*r.reading);
  }
  // Each reading against the truth (the bone moved by D) and against the first one.
  for (const ChainReading& r : readings) {
    EXPECT_LT(max_abs(r.T_now_init.matrix() - D.matrix()), 1e-9);
    for (std::size_t i = 0; i < r.points.size(); ++i) {
      EXPECT_LT((r.points[i].current_ct_mm - D * w.plan.points[i < 3 ? i : i + 2].initial_ct_mm).norm(), 1e-9);
      EXPECT_LT((r.points[i].delta_anat_mm - readings[0].points[i].delta_anat_mm).norm(), 1e-9);
    }
  }
}

TEST(TransformChain, StaleMissingAndBadSamplesAreInvalid) {
  const World w = make_world(2, false);
  const TransformChain chain(w.calibration, w.plan, "maxilla");
  const auto [head, max] = w.samples(Isometry3d::Identity(), w.plan.segments[1].T_plan_init);
  const std::int64_t now = 1000 * kMs;

  // At the limit: valid; one nanosecond past it: invalid.
  EXPECT_TRUE(chain.evaluate(sample(head, now - 100 * kMs), sample(max, now - 100 * kMs), now).valid());
  ChainResult r = chain.evaluate(sample(head, now - 100 * kMs - 1), sample(max, now), now);
  EXPECT_FALSE(r.valid());
  EXPECT_FALSE(r.reading.has_value());
  EXPECT_NE(r.reason.find("head marker: sample 100.0 ms old (limit 100.0 ms)"), std::string::npos) << r.reason;
  EXPECT_EQ(r.reason.find("maxilla"), std::string::npos) << r.reason;

  r = chain.evaluate(sample(head, now), sample(max, now - 150 * kMs), now);
  EXPECT_FALSE(r.valid());
  EXPECT_EQ(r.reason, "maxilla marker: sample 150.0 ms old (limit 100.0 ms)");

  r = chain.evaluate(sample(head, now), std::nullopt, now);
  EXPECT_FALSE(r.valid());
  EXPECT_EQ(r.reason, "maxilla marker: no sample");

  r = chain.evaluate(sample(head, now, ToolStatus::OutOfVolume), sample(max, now, ToolStatus::Missing), now);
  EXPECT_FALSE(r.valid());
  EXPECT_EQ(r.reason, "head marker: out of the tracking volume; maxilla marker: not visible");

  r = chain.evaluate(sample(head, now + 200 * kMs), sample(max, now), now);
  EXPECT_FALSE(r.valid());
  EXPECT_EQ(r.reason, "head marker: sample 200.0 ms in the future (limit 100.0 ms)");

  Isometry3d bad = head;
  bad.matrix()(0, 0) = std::numeric_limits<double>::quiet_NaN();
  r = chain.evaluate(sample(bad, now), sample(max, now), now);
  EXPECT_FALSE(r.valid());
  EXPECT_EQ(r.reason, "head marker: pose not rigid or not finite");

  // A tighter limit applies.
  ChainOptions tight;
  tight.max_age_ns = 20 * kMs;
  const TransformChain strict(w.calibration, w.plan, "maxilla", tight);
  r = strict.evaluate(sample(head, now - 30 * kMs), sample(max, now), now);
  EXPECT_FALSE(r.valid());
  EXPECT_EQ(r.reason, "head marker: sample 30.0 ms old (limit 20.0 ms)");
}

TEST(TransformChain, BadConfigurationThrows) {
  const World w = make_world(5, false);
  EXPECT_THROW(TransformChain(w.calibration, w.plan, "zygoma"), ArgumentError);
  ChainOptions zero;
  zero.max_age_ns = 0;
  EXPECT_THROW(TransformChain(w.calibration, w.plan, "maxilla", zero), ArgumentError);
  Isometry3d scaled = Isometry3d::Identity();
  scaled.linear() *= 1.1;
  EXPECT_THROW(calibrate_chain(scaled, Isometry3d::Identity(), Isometry3d::Identity(), Isometry3d::Identity(),
                               Isometry3d::Identity()),
               ArgumentError);
}

TEST(TransformChain, PoseSampleCarriesTheTrackerSample) {
  TrackerSample s;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(10, -20, -1500);
  s.set_T_tracker_tool(T.matrix());
  s.host_time_ns = 123456789;
  s.status = ToolStatus::PartiallyOutOfVolume;
  const PoseSample p = pose_sample(s);
  EXPECT_TRUE(p.T_tracker_tool.matrix().isApprox(T.matrix(), 1e-15));
  EXPECT_EQ(p.host_time_ns, 123456789);
  EXPECT_EQ(p.status, ToolStatus::PartiallyOutOfVolume);
}

}  // namespace
}  // namespace og::nav
