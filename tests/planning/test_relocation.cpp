// Bone relocation math: the anatomical frame, plain rotations (against Eigen::AngleAxisd), the
// landmark-driven rotation of thesis eq. (1)-(5) generalised to 3D (against a brute-force root
// search for the angle, an atan2 closed form, and the thesis's own 2D equations for Figure 1), its
// errors, the plan table and the comparison with it.
#include <gtest/gtest.h>

#include "../engine/test_support.h"
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "engine/error.h"
#include "planning/relocation.h"

namespace fs = std::filesystem;
using Eigen::Vector3d;
using og::plan::Axis;
using og::plan::RotationKind;

using og::test::argument_error_of;
using og::test::io_error_of;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = 180.0 / kPi;

Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  for (;;) {
    const Vector3d v(n(rng), n(rng), n(rng));
    if (v.norm() > 1e-3) return v.normalized();
  }
}

/// Angle (rad) of the smallest turn about unit `a` that brings the d_unit-component of v to
/// `target`, found by scanning (-pi, pi] for sign changes and bisecting each; NaN when none.
double smallest_turn_by_bisection(const Vector3d& v, const Vector3d& a, const Vector3d& d_unit, double target) {
  const auto f = [&](double th) { return (Eigen::AngleAxisd(th, a) * v).dot(d_unit) - target; };
  constexpr int kSteps = 7200;
  double best = std::numeric_limits<double>::quiet_NaN();
  const auto consider = [&](double th) {
    if (std::isnan(best) || std::abs(th) < std::abs(best)) best = th;
  };
  double th0 = -kPi, f0 = f(th0);
  for (int i = 1; i <= kSteps; ++i) {
    const double th1 = -kPi + 2 * kPi * i / kSteps, f1 = f(th1);
    if (f1 == 0) consider(th1);
    if (f0 != 0 && f1 != 0 && (f0 < 0) != (f1 < 0)) {
      double lo = th0, hi = th1, flo = f0;
      for (int it = 0; it < 200 && hi - lo > 1e-15; ++it) {
        const double mid = 0.5 * (lo + hi), fm = f(mid);
        if ((fm < 0) == (flo < 0)) {
          lo = mid;
          flo = fm;
        } else {
          hi = mid;
        }
      }
      consider(0.5 * (lo + hi));
    }
    th0 = th1;
    f0 = f1;
  }
  return best;
}
using Scratch = og::test::TempFolder;

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

og::plan::LandmarkMovement movement(const std::string& name, const Vector3d& delta) {
  og::plan::LandmarkMovement m;
  m.name = name;
  m.delta_anat_mm = delta;
  m.distance_mm = delta.norm();
  return m;
}

}  // namespace

// ---- axes and frames -------------------------------------------------------------------------------

TEST(Relocation, AxesAndWords) {
  EXPECT_EQ(og::plan::axis_vector(Axis::X), Vector3d(1, 0, 0));
  EXPECT_EQ(og::plan::axis_vector(Axis::Y), Vector3d(0, 1, 0));
  EXPECT_EQ(og::plan::axis_vector(Axis::Z), Vector3d(0, 0, 1));
  EXPECT_EQ(og::plan::rotation_axis(RotationKind::Roll), Axis::Y);
  EXPECT_EQ(og::plan::rotation_axis(RotationKind::Pitch), Axis::X);
  EXPECT_EQ(og::plan::rotation_axis(RotationKind::Yaw), Axis::Z);
  EXPECT_EQ(og::plan::default_displacement_axis(RotationKind::Roll), Axis::Z);
  EXPECT_EQ(og::plan::default_displacement_axis(RotationKind::Pitch), Axis::Z);
  EXPECT_EQ(og::plan::default_displacement_axis(RotationKind::Yaw), Axis::X);
  EXPECT_STREQ(og::plan::axis_word(Axis::X), "x");
  EXPECT_STREQ(og::plan::axis_word(Axis::Y), "y");
  EXPECT_STREQ(og::plan::axis_word(Axis::Z), "z");
  EXPECT_STREQ(og::plan::rotation_word(RotationKind::Roll), "roll");
  EXPECT_STREQ(og::plan::rotation_word(RotationKind::Pitch), "pitch");
  EXPECT_STREQ(og::plan::rotation_word(RotationKind::Yaw), "yaw");
}

TEST(Relocation, CtAnatomicalFrameRenamesLpsAxes) {
  const og::plan::AnatomicalFrame f = og::plan::ct_anatomical_frame();
  EXPECT_EQ(f.source, "ct");
  // A point 10 mm to the patient's left, 20 mm posterior, 30 mm superior of the CT origin (LPS).
  const Vector3d p_anat = f.T_anat_ct * Vector3d(10, 20, 30);
  EXPECT_NEAR((p_anat - Vector3d(-10, -20, 30)).norm(), 0, 1e-15);  // right -10, anterior -20, superior 30
  EXPECT_NEAR(f.T_anat_ct.linear().determinant(), 1.0, 1e-15);    // right-handed
  EXPECT_NEAR(f.T_anat_ct.translation().norm(), 0, 1e-15);        // same origin
}

TEST(Relocation, MoveInCtTranslations) {
  const og::plan::AnatomicalFrame f = og::plan::ct_anatomical_frame();
  const struct {
    Vector3d anat, ct;
  } cases[] = {
      {{2, 0, 0}, {-2, 0, 0}},   // 2 mm to the patient's right = 2 mm toward CT -x (left is +x)
      {{0, 3, 0}, {0, -3, 0}},   // 3 mm anterior = CT -y (posterior is +y)
      {{0, 0, -4}, {0, 0, -4}},  // 4 mm down: z is the same
      {{1, -2, 5}, {-1, 2, 5}},
  };
  for (const auto& c : cases) {
    Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
    m.translation() = c.anat;
    const Eigen::Isometry3d m_ct = og::plan::move_in_ct(f, m);
    EXPECT_NEAR((m_ct.linear() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-15);
    EXPECT_NEAR((m_ct.translation() - c.ct).norm(), 0, 1e-15) << c.anat.transpose();
  }
}

TEST(Relocation, MoveInCtRotations) {
  const og::plan::AnatomicalFrame f = og::plan::ct_anatomical_frame();
  // A roll about the anatomical y (anterior) axis through an anatomical centre is, in the CT,
  // the same angle about CT -y through the centre with x and y negated.
  const Vector3d c_anat(12, -30, 45), c_ct(-12, 30, 45);
  const double angle = 7.5;
  const Eigen::Isometry3d m_ct =
      og::plan::move_in_ct(f, og::plan::rotation_about(c_anat, Vector3d::UnitY(), angle));
  const Eigen::AngleAxisd ref(angle / kDeg, Vector3d(0, -1, 0));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-100, 100);
  for (int i = 0; i < 20; ++i) {
    const Vector3d p(u(rng), u(rng), u(rng));
    EXPECT_NEAR((m_ct * p - (c_ct + ref * (p - c_ct))).norm(), 0, 1e-12);
  }
  // Yaw (about superior z) is about CT +z; pitch (about patient-right x) about CT -x.
  const Eigen::Isometry3d yaw_ct = og::plan::move_in_ct(f, og::plan::rotation_about(Vector3d::Zero(), Vector3d::UnitZ(), 30));
  EXPECT_NEAR((yaw_ct.linear() - Eigen::AngleAxisd(30 / kDeg, Vector3d::UnitZ()).toRotationMatrix()).norm(), 0, 1e-15);
  const Eigen::Isometry3d pitch_ct = og::plan::move_in_ct(f, og::plan::rotation_about(Vector3d::Zero(), Vector3d::UnitX(), 30));
  EXPECT_NEAR((pitch_ct.linear() - Eigen::AngleAxisd(30 / kDeg, -Vector3d::UnitX()).toRotationMatrix()).norm(), 0, 1e-15);

  // Any (NHP-like) frame: the CT move carries a CT point to where the anatomical move puts it.
  og::plan::AnatomicalFrame nhp;
  nhp.source = "nhp";
  nhp.T_anat_ct = Eigen::Isometry3d::Identity();
  nhp.T_anat_ct.linear() = Eigen::AngleAxisd(0.4, random_unit(rng)).toRotationMatrix();
  nhp.T_anat_ct.translation() = Vector3d(3, -8, 11);
  Eigen::Isometry3d m_anat = og::plan::rotation_about(Vector3d(1, 2, 3), Vector3d(1, 1, 0), -12);
  m_anat.pretranslate(Vector3d(0.5, -1.5, 2));
  const Eigen::Isometry3d nhp_ct = og::plan::move_in_ct(nhp, m_anat);
  for (int i = 0; i < 20; ++i) {
    const Vector3d p_ct(u(rng), u(rng), u(rng));
    const Vector3d p_anat = nhp.T_anat_ct.linear() * p_ct + nhp.T_anat_ct.translation();
    const Vector3d moved_anat = m_anat * p_anat;
    const Vector3d moved_ct = nhp.T_anat_ct.linear().transpose() * (moved_anat - nhp.T_anat_ct.translation());
    EXPECT_NEAR((nhp_ct * p_ct - moved_ct).norm(), 0, 1e-11);
  }
}

TEST(Relocation, RotationAboutMatchesAngleAxis) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-100, 100), ang(-360, 360), len(0.01, 50);
  for (int i = 0; i < 200; ++i) {
    const Vector3d c(u(rng), u(rng), u(rng));
    const Vector3d axis_unit = random_unit(rng);
    const double angle_deg = ang(rng);
    const Eigen::Isometry3d m = og::plan::rotation_about(c, len(rng) * axis_unit, angle_deg);
    const Eigen::AngleAxisd ref(angle_deg * kPi / 180, axis_unit);
    for (int k = 0; k < 5; ++k) {
      const Vector3d p(u(rng), u(rng), u(rng));
      EXPECT_NEAR((m * p - (c + ref * (p - c))).norm(), 0, 1e-11);
    }
    EXPECT_NEAR((m * c - c).norm(), 0, 1e-12);  // the centre stays
  }
  // Right-handed: +90 deg about z takes x to y.
  EXPECT_NEAR((og::plan::rotation_about(Vector3d::Zero(), Vector3d::UnitZ(), 90) * Vector3d::UnitX() - Vector3d::UnitY()).norm(),
              0, 1e-15);
  EXPECT_NE(argument_error_of([] { og::plan::rotation_about(Vector3d::Zero(), Vector3d::Zero(), 10); }).find("axis"),
            std::string::npos);
  EXPECT_NE(argument_error_of([] {
              og::plan::rotation_about(Vector3d::Zero(), Vector3d::UnitX(), std::numeric_limits<double>::quiet_NaN());
            }).find("not finite"),
            std::string::npos);
}

// ---- landmark-driven rotation ----------------------------------------------------------------------

TEST(Relocation, LandmarkRotationRandomCases) {
  std::mt19937_64 rng(20240611);
  std::uniform_real_distribution<double> u(-80, 80), unit(0, 1);
  const Vector3d anatomical[] = {Vector3d::UnitX(), Vector3d::UnitY(), Vector3d::UnitZ()};
  int checked = 0;
  for (int i = 0; i < 1500; ++i) {
    const Vector3d R(u(rng), u(rng), u(rng));
    const Vector3d T = R + Vector3d(u(rng), u(rng), u(rng));
    // Rotation axis: random, or one of the anatomical axes (possibly reversed).
    Vector3d a = random_unit(rng);
    if (i % 4 == 0) a = anatomical[(i / 4) % 3] * ((i / 12) % 2 ? -1.0 : 1.0);
    // Displacement axis: an anatomical axis not parallel to a, perpendicular, or oblique.
    Vector3d d;
    const int kind = i % 3;
    if (kind == 0) {
      d = anatomical[(i / 3) % 3];
    } else if (kind == 1) {
      d = a.cross(random_unit(rng));
    } else {
      d = random_unit(rng);
    }
    if (d.norm() < 0.1 || std::abs(d.normalized().dot(a)) > 0.95) continue;
    d *= 0.5 + 3 * unit(rng);  // not unit: only the direction counts
    // The test's own geometry.
    const Vector3d d_unit = (d - d.dot(a) * a).normalized();
    const Vector3d r = T - R;
    const double l = r.cross(a).norm();  // distance from T to the axis
    if (l < 1.0) continue;
    const Vector3d v = r - r.dot(a) * a;
    const double h = v.dot(d_unit);
    // D anywhere in the reachable range [-l - h, l - h], kept off the tangent ends (double roots).
    const double D = (-l - h) + (0.01 + 0.98 * unit(rng)) * 2 * l;

    const og::plan::LandmarkRotation rot = og::plan::landmark_driven_rotation(R, T, a, d, D);
    SCOPED_TRACE("case " + std::to_string(i));
    const Vector3d G = T + D * d_unit;
    const Vector3d w_unit = d_unit.cross(a);
    const Vector3d moved = rot.T_move * T;
    EXPECT_NEAR((moved - T).dot(d_unit), D, 1e-9);
    EXPECT_NEAR((moved - T).dot(w_unit), 0, 1e-9);
    EXPECT_NEAR((moved - T).dot(a), 0, 1e-9);
    EXPECT_NEAR((moved - G).norm(), 0, 1e-9);
    EXPECT_NEAR(rot.radius_mm, l, 1e-9);
    EXPECT_NEAR((rot.displacement_unit - d_unit).norm(), 0, 1e-12);
    // C lies along w only.
    EXPECT_NEAR(rot.compensation_mm.dot(d_unit), 0, 1e-9);
    EXPECT_NEAR(rot.compensation_mm.dot(a), 0, 1e-9);
    // The rotation part: a proper rotation about a, by angle_deg.
    const Eigen::Matrix3d Q = rot.T_move.linear();
    EXPECT_NEAR((Q.transpose() * Q - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
    EXPECT_NEAR(Q.determinant(), 1, 1e-12);
    EXPECT_NEAR((Q * a - a).norm(), 0, 1e-12);
    EXPECT_NEAR((Q - Eigen::AngleAxisd(rot.angle_deg / kDeg, a).toRotationMatrix()).norm(), 0, 1e-12);
    // R goes to R + C (the turn keeps R; only the compensation moves it).
    EXPECT_NEAR((rot.T_move * R - (R + rot.compensation_mm)).norm(), 0, 1e-9);
    // The turn alone brings T's d-component to v.d + D.
    EXPECT_NEAR((Eigen::AngleAxisd(rot.angle_deg / kDeg, a) * v).dot(d_unit), h + D, 1e-9);
    // The angle: the smallest turn that does that, found by bisection.
    const double ref = smallest_turn_by_bisection(v, a, d_unit, h + D);
    ASSERT_FALSE(std::isnan(ref));
    EXPECT_NEAR(rot.angle_deg / kDeg, ref, 1e-9);
    // ... and the atan2 closed form: the turned offset has the goal height and keeps its w side.
    const double side = v.dot(w_unit) >= 0 ? 1 : -1;
    const Vector3d v2 = (h + D) * d_unit + side * std::sqrt(l * l - (h + D) * (h + D)) * w_unit;
    EXPECT_NEAR(rot.angle_deg / kDeg, std::atan2(a.dot(v.cross(v2)), v.dot(v2)), 1e-9);
    ++checked;
  }
  EXPECT_GT(checked, 800);
}

TEST(Relocation, ThesisFigure1RollReproduced) {
  // Figure 1: T and R in the frontal plane (x to the patient's right, z up), roll about y, D along z.
  // The thesis's equations, literally, with T's coordinates taken relative to R.
  const Vector3d R(10, 5, -20);
  for (const double Tx : {35.0, 22.0, 48.5}) {
    for (const double Tz : {8.0, -6.0, 0.0}) {
      for (const double D : {4.0, -3.0, 10.0, 0.5}) {
        const Vector3d T = R + Vector3d(Tx, 0, Tz);
        const double l = std::sqrt(std::pow(T.x() - R.x(), 2) + std::pow(T.y() - R.y(), 2) + std::pow(T.z() - R.z(), 2));  // (1)
        const double D_t = T.z() - R.z();
        const double theta1 = std::asin(D_t / l);      // (2)
        const double theta2 = std::asin((D_t + D) / l);  // (3)
        const double theta = theta2 - theta1;            // (4)
        const double C = (T.x() - R.x()) - l * std::cos(theta2);  // (5)

        const og::plan::LandmarkRotation rot =
            og::plan::landmark_driven_rotation(R, T, Vector3d::UnitY(), Vector3d::UnitZ(), D);
        SCOPED_TRACE("Tx " + std::to_string(Tx) + " Tz " + std::to_string(Tz) + " D " + std::to_string(D));
        EXPECT_NEAR(rot.radius_mm, l, 1e-12);
        EXPECT_NEAR(rot.theta1_deg, theta1 * kDeg, 1e-10);
        EXPECT_NEAR(rot.theta2_deg, theta2 * kDeg, 1e-10);
        // Figure 1 turns counter-clockwise in the x-z picture (x right, z up), which is a turn about
        // -y: right-handed about +y the angle is -theta.
        EXPECT_NEAR(rot.angle_deg, -theta * kDeg, 1e-10);
        EXPECT_NEAR((rot.compensation_mm - Vector3d(C, 0, 0)).norm(), 0, 1e-10);
        // The turn alone takes T to t = R + l (cos theta2, 0, sin theta2), as drawn.
        const Vector3d t = R + Eigen::AngleAxisd(rot.angle_deg / kDeg, Vector3d::UnitY()) * (T - R);
        EXPECT_NEAR((t - (R + l * Vector3d(std::cos(theta2), 0, std::sin(theta2)))).norm(), 0, 1e-10);
        EXPECT_NEAR((rot.T_move * T - (T + Vector3d(0, 0, D))).norm(), 0, 1e-10);
        // Mirrored (target to the patient's left of the centre): the same turn the other way, and C
        // mirrored, which eq. (5) as written does not cover.
        const Vector3d Tm = R + Vector3d(-Tx, 0, Tz);
        const og::plan::LandmarkRotation mir =
            og::plan::landmark_driven_rotation(R, Tm, Vector3d::UnitY(), Vector3d::UnitZ(), D);
        EXPECT_NEAR(mir.angle_deg, theta * kDeg, 1e-10);
        EXPECT_NEAR((mir.compensation_mm - Vector3d(-C, 0, 0)).norm(), 0, 1e-10);
      }
    }
  }
}

TEST(Relocation, LandmarkRotationClosedFormCases) {
  // Pitch about x through the origin; a target 40 mm anterior raised 10 mm: asin(10/40) about +x
  // (y toward z is positive about x).
  const og::plan::LandmarkRotation p =
      og::plan::landmark_driven_rotation(Vector3d::Zero(), Vector3d(0, 40, 0), Vector3d::UnitX(), Vector3d::UnitZ(), 10);
  EXPECT_NEAR(p.angle_deg, std::asin(0.25) * kDeg, 1e-12);
  EXPECT_NEAR((p.compensation_mm - Vector3d(0, 40 - std::sqrt(1500.0), 0)).norm(), 0, 1e-12);
  // The target off the rotation plane: the a-offset does not count in the radius (l = 30, not 50).
  const og::plan::LandmarkRotation off =
      og::plan::landmark_driven_rotation(Vector3d(1, 1, 1), Vector3d(1 + 40, 1 + 30, 1), Vector3d::UnitX(), Vector3d::UnitZ(), 15);
  EXPECT_NEAR(off.radius_mm, 30, 1e-12);
  EXPECT_NEAR(off.angle_deg, 30, 1e-12);  // asin(15/30)
  // Yaw about z, midline shift along x: target 50 mm anterior (y), moved 5 mm to the right (x).
  // Turning y toward +x is negative about z.
  const og::plan::LandmarkRotation y =
      og::plan::landmark_driven_rotation(Vector3d::Zero(), Vector3d(0, 50, 0), Vector3d::UnitZ(), Vector3d::UnitX(), 5);
  EXPECT_NEAR(y.angle_deg, -std::asin(0.1) * kDeg, 1e-12);
  EXPECT_NEAR((y.T_move * Vector3d(0, 50, 0) - Vector3d(5, 50, 0)).norm(), 0, 1e-12);
  // D = 0: no move at all.
  const og::plan::LandmarkRotation zero =
      og::plan::landmark_driven_rotation(Vector3d(3, 4, 5), Vector3d(20, 4, 9), Vector3d::UnitY(), Vector3d::UnitZ(), 0);
  EXPECT_NEAR((zero.T_move.matrix() - Eigen::Matrix4d::Identity()).norm(), 0, 1e-15);
  // The far end of the range: a quarter turn, target at the top of its circle.
  const og::plan::LandmarkRotation top =
      og::plan::landmark_driven_rotation(Vector3d::Zero(), Vector3d(4, 0, 0), Vector3d::UnitY(), Vector3d::UnitZ(), 4);
  EXPECT_NEAR(std::abs(top.angle_deg), 90, 1e-9);
  EXPECT_NEAR((top.compensation_mm - Vector3d(4, 0, 0)).norm(), 0, 1e-9);
}

TEST(Relocation, LandmarkRotationErrors) {
  const Vector3d y = Vector3d::UnitY(), z = Vector3d::UnitZ();
  // 4.1 mm from the axis, 5 mm asked: out of reach.
  const std::string far =
      argument_error_of([&] { og::plan::landmark_driven_rotation(Vector3d::Zero(), Vector3d(4.1, 7, 0), y, z, 5); });
  EXPECT_NE(far.find("4.1 mm from the rotation axis"), std::string::npos) << far;
  EXPECT_NE(far.find("cannot move it +5.0 mm along z"), std::string::npos) << far;
  EXPECT_NE(far.find("between -4.1 and +4.1 mm"), std::string::npos) << far;
  // Already 3 mm up on a 5 mm radius: at most 2 mm more.
  const std::string up =
      argument_error_of([&] { og::plan::landmark_driven_rotation(Vector3d::Zero(), Vector3d(4, 0, 3), y, z, 2.5); });
  EXPECT_NE(up.find("between -8.0 and +2.0 mm"), std::string::npos) << up;
  EXPECT_NE(argument_error_of([&] { og::plan::landmark_driven_rotation(Vector3d::Zero(), Vector3d(4, 0, 3), y, z, -8.01); })
                .find("cannot move it -8.01 mm"),
            std::string::npos);
  // Target on the axis (here: above the centre along y, the roll axis).
  const std::string on =
      argument_error_of([&] { og::plan::landmark_driven_rotation(Vector3d(1, 2, 3), Vector3d(1, 40, 3), y, z, 1); });
  EXPECT_NE(on.find("lies on the rotation axis"), std::string::npos) << on;
  // Displacement along the rotation axis.
  const std::string par =
      argument_error_of([&] { og::plan::landmark_driven_rotation(Vector3d::Zero(), Vector3d(5, 0, 0), y, -2 * y, 1); });
  EXPECT_NE(par.find("along -y, the rotation axis"), std::string::npos) << par;
  // Not finite, zero vectors.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(argument_error_of([&] { og::plan::landmark_driven_rotation(Vector3d(nan, 0, 0), Vector3d(5, 0, 0), y, z, 1); })
                .find("rotation centre"),
            std::string::npos);
  EXPECT_NE(argument_error_of([&] { og::plan::landmark_driven_rotation(Vector3d::Zero(), Vector3d(5, 0, 0), y, z, nan); })
                .find("not finite"),
            std::string::npos);
  EXPECT_FALSE(argument_error_of([&] { og::plan::landmark_driven_rotation(Vector3d::Zero(), Vector3d(5, 0, 0), Vector3d::Zero(), z, 1); })
                   .empty());
  EXPECT_FALSE(argument_error_of([&] { og::plan::landmark_driven_rotation(Vector3d::Zero(), Vector3d(5, 0, 0), y, Vector3d::Zero(), 1); })
                   .empty());
}

// ---- plan table ------------------------------------------------------------------------------------

TEST(Relocation, PlanTableGoodFile) {
  const std::string text =
      "\xEF\xBB\xBF# conventional plan, case 12\r\n"
      "\r\n"
      "landmark, dx, dy, dz, note\r\n"
      "U1, 0, 3.5, -2, incisor\r\n"
      "# molars\n"
      "U6-L,+1.25,3,-1e0, x\n"
      "  U6-R , -0.5 , 3 , 1.5 , \n";
  const auto rows = og::plan::parse_plan_table(text, "plan.csv");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].name, "U1");
  EXPECT_EQ(rows[0].delta_anat_mm, Vector3d(0, 3.5, -2));
  EXPECT_EQ(rows[1].name, "U6-L");
  EXPECT_EQ(rows[1].delta_anat_mm, Vector3d(1.25, 3, -1));
  EXPECT_EQ(rows[2].name, "U6-R");
  EXPECT_EQ(rows[2].delta_anat_mm, Vector3d(-0.5, 3, 1.5));
  EXPECT_TRUE(og::plan::parse_plan_table("landmark,dx,dy,dz\n", "empty.csv").empty());

  Scratch dir;
  write_text(dir.file("plan.csv"), text);
  const auto from_file = og::plan::read_plan_table(dir.file("plan.csv"));
  ASSERT_EQ(from_file.size(), 3u);
  EXPECT_EQ(from_file[2].delta_anat_mm, Vector3d(-0.5, 3, 1.5));
  const std::string missing = io_error_of([&] { og::plan::read_plan_table(dir.file("none.csv")); });
  EXPECT_NE(missing.find(dir.file("none.csv")), std::string::npos) << missing;
}

TEST(Relocation, PlanTableReorderedColumns) {
  const auto rows = og::plan::parse_plan_table("DZ,extra,Landmark,dy,dx\n-2,q,A,1,0.25\n3,,B,-1,4\n", "p.csv");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].name, "A");
  EXPECT_EQ(rows[0].delta_anat_mm, Vector3d(0.25, 1, -2));
  EXPECT_EQ(rows[1].name, "B");
  EXPECT_EQ(rows[1].delta_anat_mm, Vector3d(4, -1, 3));
}

TEST(Relocation, PlanTableErrors) {
  const auto err = [](const std::string& text) {
    return io_error_of([&] { og::plan::parse_plan_table(text, "case/plan.csv"); });
  };
  const std::string bad = err("landmark,dx,dy,dz\nA,1,2,3\n# c\nB,1,two,3\n");
  EXPECT_NE(bad.find("case/plan.csv: line 4, field dy: 'two' is not a finite number"), std::string::npos) << bad;
  const std::string inf = err("landmark,dx,dy,dz\nA,inf,2,3\n");
  EXPECT_NE(inf.find("line 2, field dx"), std::string::npos) << inf;
  const std::string missing = err("# plan\nlandmark,dx,dz\nA,1,3\n");
  EXPECT_NE(missing.find("case/plan.csv: line 2"), std::string::npos) << missing;
  EXPECT_NE(missing.find("lacks the column(s) dy"), std::string::npos) << missing;
  const std::string twice = err("landmark,dx,dy,dz,dx\n");
  EXPECT_NE(twice.find("'dx' twice"), std::string::npos) << twice;
  const std::string dup = err("landmark,dx,dy,dz\nA,1,2,3\nB,0,0,0\nA,1,2,3\n");
  EXPECT_NE(dup.find("line 4: landmark 'A' already has a row (line 2)"), std::string::npos) << dup;
  const std::string count = err("landmark,dx,dy,dz\nA,1,2\n");
  EXPECT_NE(count.find("line 2: expected 4 fields"), std::string::npos) << count;
  const std::string quoted = err("landmark,dx,dy,dz\n\"A\",1,2,3\n");
  EXPECT_NE(quoted.find("line 2, field landmark"), std::string::npos) << quoted;
  const std::string empty = err("# nothing here\n\n");
  EXPECT_NE(empty.find("no header line"), std::string::npos) << empty;
}

// ---- comparison ------------------------------------------------------------------------------------

TEST(Relocation, CompareMovementsPerComponentTolerance) {
  const std::vector<og::plan::LandmarkMovement> moves = {
      movement("A", {1.4, 0, 0}),       // 0.4 off in x: within 0.5
      movement("B", {1, 0.6, 0}),       // 0.6 off in y: over
      movement("C", {0.3, 0.3, 0.3}),   // 0.52 off in 3D, 0.3 per component: within
      movement("E", {2, 2, 2}),         // no row
      movement("F", {0, 0, -0.5}),      // exactly at the tolerance: within
  };
  const std::vector<og::plan::PlannedMovement> table = {
      {"D", {0, 1, 0}},  // no landmark
      {"C", {0, 0, 0}},
      {"B", {1, 0, 0}},
      {"A", {1, 0, 0}},
      {"F", {0, 0, 0}},
      {"G", {5, 0, 0}},  // no landmark
  };
  const auto dev = og::plan::compare_movements(moves, table, 0.5);
  ASSERT_EQ(dev.size(), 7u);
  const std::vector<std::string> names = {"A", "B", "C", "E", "F", "D", "G"};
  for (size_t i = 0; i < names.size(); ++i) EXPECT_EQ(dev[i].name, names[i]);
  EXPECT_TRUE(dev[0].planned && dev[0].present && !dev[0].over_tolerance);
  EXPECT_NEAR((dev[0].deviation_mm - Vector3d(0.4, 0, 0)).norm(), 0, 1e-15);
  EXPECT_TRUE(dev[1].over_tolerance);
  EXPECT_NEAR(dev[1].deviation_3d_mm, 0.6, 1e-15);
  EXPECT_FALSE(dev[2].over_tolerance);
  EXPECT_NEAR(dev[2].deviation_3d_mm, std::sqrt(0.27), 1e-15);
  EXPECT_GT(dev[2].deviation_3d_mm, 0.5);
  EXPECT_FALSE(dev[3].planned);
  EXPECT_TRUE(dev[3].present);
  EXPECT_FALSE(dev[3].over_tolerance);
  EXPECT_EQ(dev[3].actual_mm, Vector3d(2, 2, 2));
  EXPECT_FALSE(dev[4].over_tolerance);
  EXPECT_TRUE(dev[5].planned);
  EXPECT_FALSE(dev[5].present);
  EXPECT_EQ(dev[5].planned_mm, Vector3d(0, 1, 0));
  EXPECT_FALSE(dev[6].present);
  EXPECT_EQ(dev[6].planned_mm, Vector3d(5, 0, 0));
  // A tighter tolerance flags A too; a NaN movement is always flagged.
  EXPECT_TRUE(og::plan::compare_movements(moves, table, 0.3)[0].over_tolerance);
  const auto with_nan = og::plan::compare_movements({movement("A", {std::nan(""), 0, 0})}, table, 100);
  EXPECT_TRUE(with_nan[0].over_tolerance);
}

TEST(Relocation, CompareMovementsErrors) {
  const std::vector<og::plan::PlannedMovement> table = {{"A", {0, 0, 0}}};
  EXPECT_FALSE(argument_error_of([&] { og::plan::compare_movements({}, table, -0.1); }).empty());
  EXPECT_FALSE(argument_error_of([&] { og::plan::compare_movements({}, table, std::nan("")); }).empty());
  EXPECT_FALSE(argument_error_of([&] { og::plan::compare_movements({}, {{"A", Vector3d::Zero()}, {"A", Vector3d::Zero()}}, 0.5); }).empty());
  EXPECT_FALSE(
      argument_error_of([&] { og::plan::compare_movements({movement("A", Vector3d::Zero()), movement("A", Vector3d::Zero())}, table, 0.5); }).empty());
  EXPECT_TRUE(og::plan::compare_movements({}, {}, 0.5).empty());
}
