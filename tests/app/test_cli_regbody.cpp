// orthoguide pivot -> regbody -> register --body, run as a user would on recordings the test
// writes (RecordingWriter) from known poses plus noise: the tip, the body's fiducials in the
// marker frame and T_ct_maxR are recovered; bad arguments exit 2 and unreadable files exit 1,
// each naming what was wrong. Also `orthoguide devices` in whatever environment this is.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "../navigation/nav_test_support.h"
#include "cli_test_support.h"
#include "navigation/recording.h"

namespace {

using og::nav::ToolStatus;
using og::nav::TrackerSample;

std::string tmp(const std::string& name) { return og::test::cli_tmp("og_cli_regbody", name); }

using og::test::pose;
using og::test::sample;

const Eigen::Vector3d kTip(-1.25, 0.75, 158.5);               // probe tip, probe frame (truth)
const Eigen::Vector3d kPivot(35.0, -20.0, -1450.0);           // divot, tracker frame
constexpr double kSigma = 0.05;                               // per-axis noise on probe positions, mm

Eigen::Isometry3d known_T_ct_maxR() { return pose(0.9, {0.4, -0.2, 0.9}, {80.5, -120.25, 33.0}); }

const std::vector<std::pair<std::string, Eigen::Vector3d>> kCt = {
    {"S1", {10, -90, 20}}, {"S2", {-25, -85, 22}}, {"S3", {30, -70, -5}},
    {"S4", {-30, -72, -8}}, {"S5", {0, -95, -15}}, {"S6", {5, -60, 30}}};

// The probe pivoting about kPivot: 120 poses swinging +-35 deg about two axes, plus 10 missing.
void write_pivot_recording(const std::string& path) {
  og::nav::RecordingWriter w(path, "test");
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, kSigma);
  for (int i = 0; i < 130; ++i) {
    const double a = 0.6 * std::sin(0.17 * i), b = 0.6 * std::cos(0.11 * i);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(b, Eigen::Vector3d::UnitY())).toRotationMatrix();
    T.translation() = kPivot - T.linear() * kTip + Eigen::Vector3d(n(rng), n(rng), n(rng));
    w.write(sample("probe", T, static_cast<std::uint64_t>(i), i % 13 == 0 ? ToolStatus::Missing : ToolStatus::Ok));
    w.write(sample("other", pose(0.1 * i, {0, 0, 1}, {1, 2, 3}), static_cast<std::uint64_t>(i)));
  }
}

// The probe on fiducial `p_marker` of a body whose marker moves a little, `frames` frames.
void write_point_recording(const std::string& path, const Eigen::Vector3d& p_marker, int frames, double sigma, unsigned seed) {
  og::nav::RecordingWriter w(path, "test");
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, sigma);
  for (int i = 0; i < frames; ++i) {
    const auto f = static_cast<std::uint64_t>(1000 + i);
    const Eigen::Isometry3d T_tracker_marker = pose(0.4 + 0.003 * i, {0.1, 1, 0.3}, {-60.0 + 0.2 * i, 10.0, -1500.0 - 0.1 * i});
    Eigen::Isometry3d T_tracker_probe = pose(0.7 + 0.01 * i, {1, 0.2, -0.5}, Eigen::Vector3d::Zero());
    T_tracker_probe.translation() = T_tracker_marker * p_marker - T_tracker_probe.linear() * kTip + Eigen::Vector3d(n(rng), n(rng), n(rng));
    w.write(sample("body", T_tracker_marker, f));
    w.write(sample("probe", T_tracker_probe, f));
  }
}

Eigen::Matrix4d matrix_of(const nlohmann::json& j) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = j.at(static_cast<std::size_t>(r)).at(static_cast<std::size_t>(c)).get<double>();
  return m;
}

// Writes every input of the chain; returns the regbody argument list (without --out).
std::string prepare_chain() {
  write_pivot_recording(tmp("pivot.jsonl"));
  std::ofstream ct(tmp("ct.csv"));
  ct.precision(17);
  ct << "name,x,y,z\n";
  std::string points;
  unsigned seed = 1;
  for (const auto& [name, p_ct] : kCt) {
    ct << name << "," << p_ct.x() << "," << p_ct.y() << "," << p_ct.z() << "\n";
    const Eigen::Vector3d p_marker = known_T_ct_maxR().inverse() * p_ct;
    write_point_recording(tmp(name + ".jsonl"), p_marker, 40, kSigma, seed++);
    points += " --point " + name + "=" + tmp(name + ".jsonl");
  }
  return "regbody --marker body --probe probe --tip " + tmp("tip.json") + points;
}

TEST(CliRegbody, PivotRegbodyRegisterRecoversKnownTctMaxR) {
  const std::string regbody_args = prepare_chain();

  auto r = og::test::run_cli("pivot --recording " + tmp("pivot.jsonl") + " --tool probe --out " + tmp("tip.json") + " --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto pj = nlohmann::json::parse(r.out);
  EXPECT_EQ(pj["poses"], 120);  // 10 missing ones left out, the other tool ignored
  const Eigen::Vector3d tip(pj["tip_probe_mm"][0].get<double>(), pj["tip_probe_mm"][1].get<double>(), pj["tip_probe_mm"][2].get<double>());
  const Eigen::Vector3d piv(pj["pivot_tracker_mm"][0].get<double>(), pj["pivot_tracker_mm"][1].get<double>(), pj["pivot_tracker_mm"][2].get<double>());
  EXPECT_LT((tip - kTip).norm(), 0.1);
  EXPECT_LT((piv - kPivot).norm(), 0.1);
  EXPECT_NEAR(pj["rms_mm"].get<double>(), kSigma * std::sqrt(3.0), 0.03);
  // --out wrote what --json printed
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(tmp("tip.json"))), pj);

  r = og::test::run_cli(regbody_args + " --out " + tmp("body.json"));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("S6"), std::string::npos) << r.out;
  const auto bj = nlohmann::json::parse(std::ifstream(tmp("body.json")));
  EXPECT_EQ(bj["format"], "orthoguide-registration-body");
  EXPECT_EQ(bj["marker_tool"], "body");
  ASSERT_EQ(bj["fiducials"].size(), kCt.size());
  for (std::size_t i = 0; i < kCt.size(); ++i) {
    const auto& f = bj["fiducials"][i];
    EXPECT_EQ(f["name"], kCt[i].first);
    EXPECT_EQ(f["frames"], 40);
    const Eigen::Vector3d p(f["x"].get<double>(), f["y"].get<double>(), f["z"].get<double>());
    // the tip's own error (~0.03 mm) plus the mean's noise (sigma*sqrt(3)/sqrt(40))
    EXPECT_LT((p - known_T_ct_maxR().inverse() * kCt[i].second).norm(), 0.15) << kCt[i].first;
  }

  r = og::test::run_cli("register --ct " + tmp("ct.csv") + " --body " + tmp("body.json") + " --json --out " + tmp("reg.json"));
  ASSERT_EQ(r.code, 0) << r.out;
  const auto rj = nlohmann::json::parse(r.out);
  EXPECT_FALSE(rj.contains("T_ct_tracker"));
  EXPECT_EQ(rj["marker_tool"], "body");
  EXPECT_EQ(rj["body"], tmp("body.json"));
  EXPECT_EQ(rj["fiducials_used"], 6);
  const Eigen::Matrix4d T = matrix_of(rj["T_ct_maxR"]);
  const Eigen::Matrix4d truth = known_T_ct_maxR().matrix();
  const Eigen::AngleAxisd dR(Eigen::Matrix3d(T.topLeftCorner<3, 3>() * truth.topLeftCorner<3, 3>().transpose()));
  EXPECT_LT(std::abs(dR.angle()), 0.2 * M_PI / 180.0);
  for (const auto& [name, p_ct] : kCt) {  // every CT fiducial mapped back within 0.2 mm
    const Eigen::Vector3d p_marker = known_T_ct_maxR().inverse() * p_ct;
    EXPECT_LT(((T * p_marker.homogeneous()).head<3>() - p_ct).norm(), 0.2) << name;
  }
  EXPECT_LT(rj["fre_rms_mm"].get<double>(), 0.1);
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(tmp("reg.json"))), rj);

  r = og::test::run_cli("register --ct " + tmp("ct.csv") + " --body " + tmp("body.json"));
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("T_ct_maxR (CT from marker 'body'"), std::string::npos) << r.out;
}

struct Case {
  std::string args;
  int code;
  std::string expect;
};

TEST(CliRegbody, BadArgumentsExit2AndUnreadableFilesExit1NamingThem) {
  const std::string regbody_args = prepare_chain();
  ASSERT_EQ(og::test::run_cli("pivot --recording " + tmp("pivot.jsonl") + " --tool probe --out " + tmp("tip.json")).code, 0);
  ASSERT_EQ(og::test::run_cli(regbody_args + " --out " + tmp("body.json")).code, 0);
  write_point_recording(tmp("slip.jsonl"), Eigen::Vector3d(1, 2, 3), 40, 1.0, 99);   // ~1.7 mm spread
  write_point_recording(tmp("short.jsonl"), Eigen::Vector3d(1, 2, 3), 6, 0.0, 98);   // 6 frames
  std::ofstream(tmp("garbage.json")) << "{\"format\":\"orthoguide-pivot\"";
  const std::string tip = " --tip " + tmp("tip.json");
  const std::vector<Case> cases = {
      {"pivot --tool probe", 2, "--recording"},
      {"pivot --recording " + tmp("pivot.jsonl"), 2, "--tool"},
      {"pivot --recording " + tmp("pivot.jsonl") + " --tool probe --out", 2, "--out"},
      {"pivot --recording " + tmp("pivot.jsonl") + " --tool probe --bogus", 2, "--bogus"},
      {"pivot --recording " + tmp("nope.jsonl") + " --tool probe", 1, tmp("nope.jsonl")},
      {"pivot --recording " + tmp("pivot.jsonl") + " --tool wand", 1, "no ok samples of tool 'wand'"},
      {"regbody --probe probe" + tip + " --point A=x --out " + tmp("b.json"), 2, "--marker"},
      {"regbody --marker body --probe probe" + tip + " --point A=x", 2, "--out"},
      {"regbody --marker body --probe probe" + tip + " --out " + tmp("b.json"), 2, "--point"},
      {"regbody --marker body --probe probe" + tip + " --point A --out " + tmp("b.json"), 2, "--point needs NAME=REC.jsonl"},
      {"regbody --marker body --probe probe" + tip + " --point A=" + tmp("S1.jsonl") + " --point A=" + tmp("S2.jsonl") + " --out " + tmp("b.json"), 2, "'A' given twice"},
      {"regbody --marker body --probe body" + tip + " --point A=x --out " + tmp("b.json"), 2, "same tool"},
      {"regbody --marker body --probe probe" + tip + " --point A=x --max-spread-mm abc --out " + tmp("b.json"), 2, "--max-spread-mm"},
      {"regbody --marker body --probe probe --tip " + tmp("nope.json") + " --point A=x --out " + tmp("b.json"), 1, tmp("nope.json")},
      {"regbody --marker body --probe probe --tip " + tmp("garbage.json") + " --point A=x --out " + tmp("b.json"), 1, tmp("garbage.json")},
      {"regbody --marker body --probe wand" + tip + " --point A=x --out " + tmp("b.json"), 1, "calibrated for 'probe', not for 'wand'"},
      {"regbody --marker body --probe probe" + tip + " --point A=" + tmp("nope.jsonl") + " --out " + tmp("b.json"), 1, tmp("nope.jsonl")},
      {"regbody --marker body --probe probe" + tip + " --point A=" + tmp("slip.jsonl") + " --out " + tmp("b.json"), 1, "fiducial 'A': spread"},
      {"regbody --marker body --probe probe" + tip + " --point B=" + tmp("short.jsonl") + " --out " + tmp("b.json"), 1, "fiducial 'B': 6 frames"},
      {"register --ct " + tmp("ct.csv") + " --tracker " + tmp("ct.csv") + " --body " + tmp("body.json"), 2, "not both"},
      {"register --ct " + tmp("ct.csv"), 2, "--body"},
      {"register --ct " + tmp("ct.csv") + " --body " + tmp("nope.json"), 1, tmp("nope.json")},
      {"register --ct " + tmp("ct.csv") + " --body " + tmp("garbage.json"), 1, tmp("garbage.json")},
      {"register --ct " + tmp("ct.csv") + " --body " + tmp("S1.jsonl"), 1, tmp("S1.jsonl")},
      {"devices --watch x", 2, "--watch"},
      {"devices extra", 2, "extra"},
  };
  for (const auto& c : cases) {
    const auto r = og::test::run_cli(c.args);
    EXPECT_EQ(r.code, c.code) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.expect), std::string::npos) << c.args << "\n" << r.out;
  }
  EXPECT_FALSE(std::filesystem::exists(tmp("b.json")));  // nothing written on failure
}

TEST(CliRegbody, DevicesListsOrSaysWhyNot) {
  const auto r = og::test::run_cli("devices --json");
  if (r.code == 0) {
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_TRUE(j["devices"].is_array());
  } else {
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_NE(r.out.find("libusb"), std::string::npos) << r.out;
  }
  const auto t = og::test::run_cli("devices");
  EXPECT_TRUE(t.code == 0 || (t.code == 1 && t.out.find("libusb") != std::string::npos)) << t.out;
}

}  // namespace
