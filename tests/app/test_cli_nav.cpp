// orthoguide register, run as a user would: synthetic fiducial CSVs related by a known rigid
// transform, paired by name; exclusion, predicted TRE, and the one-line errors.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cli_test_support.h"

namespace fs = std::filesystem;

namespace {

using RegRun = og::test::CliResult;
RegRun run_cli(const std::string& args) { return og::test::run_cli(args); }
std::string scratch(const std::string& name) { return og::test::cli_tmp("og_cli_nav", name); }

struct Named {
  std::string name;
  Eigen::Vector3d p;
};

void write_csv(const std::string& path, const std::vector<Named>& pts, bool header = true) {
  std::ofstream f(path);
  if (header) f << "name,x,y,z\n";
  f.precision(17);
  for (const auto& q : pts) f << q.name << "," << q.p.x() << "," << q.p.y() << "," << q.p.z() << "\n";
}

// Six CT fiducials spread over a head-sized volume, and T_tracker_ct, a rotation of ~40 deg plus
// a translation: the tracker file is T_tracker_ct * p, written in another order.
const std::vector<Named> kCt = {{"nasion", {0, -95, 40}},    {"sella", {0, 10, 45}},       {"orbit_l", {35, -80, 35}},
                                {"orbit_r", {-35, -80, 35}}, {"gonion_l", {50, -20, -45}}, {"menton", {0, -75, -70}}};

Eigen::Isometry3d known_T_tracker_ct() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(-412.5, 133.25, -1650.0);
  return T;
}

std::vector<Named> tracker_points(const Eigen::Isometry3d& T_tracker_ct, const std::vector<Named>& ct) {
  std::vector<Named> t;
  for (auto it = ct.rbegin(); it != ct.rend(); ++it) t.push_back({it->name, T_tracker_ct * it->p});  // reversed order
  return t;
}

Eigen::Matrix4d matrix_of(const nlohmann::json& j) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = j.at(static_cast<size_t>(r)).at(static_cast<size_t>(c)).get<double>();
  return m;
}

}  // namespace

TEST(CliRegister, KnownTransformIsRecoveredWithZeroFre) {
  const std::string ct = scratch("ct.csv"), trk = scratch("trk.csv"), out = scratch("reg.json");
  fs::remove(out);
  write_csv(ct, kCt);
  write_csv(trk, tracker_points(known_T_tracker_ct(), kCt), false);
  const RegRun r = run_cli("register --ct " + ct + " --tracker " + trk + " --json --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_LT(j["fre_rms_mm"].get<double>(), 1e-9);
  EXPECT_EQ(j["fiducials_used"], 6);
  EXPECT_TRUE(j["excluded"].is_null());
  const Eigen::Matrix4d expected = known_T_tracker_ct().inverse().matrix();
  EXPECT_LT((matrix_of(j["T_ct_tracker"]) - expected).cwiseAbs().maxCoeff(), 1e-9) << matrix_of(j["T_ct_tracker"]);
  ASSERT_EQ(j["residuals"].size(), 6u);
  for (size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(j["residuals"][i]["name"], kCt[i].name);  // the CT file's order
    EXPECT_LT(j["residuals"][i]["residual_mm"].get<double>(), 1e-9);
  }
  // --out holds the same document, written whole.
  std::ifstream f(out);
  ASSERT_TRUE(f.good());
  std::stringstream s;
  s << f.rdbuf();
  EXPECT_EQ(nlohmann::json::parse(s.str()), j);
  EXPECT_EQ(j["format"], "orthoguide-registration");
}

TEST(CliRegister, DisplacedFiducialIsTheWorstAndCanBeExcluded) {
  const std::string ct = scratch("ct_x.csv"), trk = scratch("trk_x.csv");
  write_csv(ct, kCt);
  auto t = tracker_points(known_T_tracker_ct(), kCt);
  const Eigen::Vector3d shift(3.0, -4.0, 12.0);  // |shift| = 13 mm
  for (auto& q : t)
    if (q.name == "orbit_l") q.p += shift;
  write_csv(trk, t);
  const RegRun all = run_cli("register --ct " + ct + " --tracker " + trk);
  ASSERT_EQ(all.code, 0) << all.out;
  EXPECT_NE(all.out.find("worst fiducial: orbit_l"), std::string::npos) << all.out;
  const RegRun ex = run_cli("register --ct " + ct + " --tracker " + trk + " --exclude orbit_l --json");
  ASSERT_EQ(ex.code, 0) << ex.out;
  const auto j = nlohmann::json::parse(ex.out);
  EXPECT_EQ(j["excluded"], "orbit_l");
  EXPECT_EQ(j["fiducials_used"], 5);
  EXPECT_LT(j["fre_rms_mm"].get<double>(), 1e-9);  // the other five are exact
  for (const auto& res : j["residuals"]) {
    if (res["name"] == "orbit_l") {
      EXPECT_FALSE(res["used"].get<bool>());
      EXPECT_NEAR(res["residual_mm"].get<double>(), 13.0, 1e-9);  // a rigid map keeps the shift's length
    } else {
      EXPECT_TRUE(res["used"].get<bool>());
    }
  }
  EXPECT_LT((matrix_of(j["T_ct_tracker"]) - known_T_tracker_ct().inverse().matrix()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(run_cli("register --ct " + ct + " --tracker " + trk + " --exclude nobody").code, 2);
}

TEST(CliRegister, PredictedTreFollowsFromFreAtTheCentroidAndGrowsOutside) {
  const std::string ct = scratch("ct_n.csv"), trk = scratch("trk_n.csv"), tg = scratch("targets.csv");
  write_csv(ct, kCt);
  auto t = tracker_points(known_T_tracker_ct(), kCt);
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 0.4);
  for (auto& q : t) q.p += Eigen::Vector3d(g(rng), g(rng), g(rng));
  write_csv(trk, t);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& q : kCt) centroid += q.p / 6.0;
  write_csv(tg, {{"centroid", centroid}, {"far", centroid + Eigen::Vector3d(0, 0, 300)}});
  const RegRun r = run_cli("register --ct " + ct + " --tracker " + trk + " --targets " + tg + " --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  // FRE recomputed here from the reported transform and the files' points.
  const Eigen::Isometry3d T(matrix_of(j["T_ct_tracker"]));
  double sum = 0;
  for (size_t i = 0; i < 6; ++i) {
    const Eigen::Vector3d trk_p = [&] {
      for (const auto& q : t)
        if (q.name == kCt[i].name) return q.p;
      return Eigen::Vector3d(0, 0, 0);
    }();
    sum += (T * trk_p - kCt[i].p).squaredNorm();
  }
  const double fre = std::sqrt(sum / 6.0);
  EXPECT_GT(fre, 0.1);
  EXPECT_NEAR(j["fre_rms_mm"].get<double>(), fre, 1e-9);
  const double fle = fre * std::sqrt(6.0 / 4.0);  // FLE^2 = FRE^2 N / (N - 2)
  EXPECT_NEAR(j["fle_rms_mm_estimate"].get<double>(), fle, 1e-9);
  ASSERT_EQ(j["targets"].size(), 2u);
  EXPECT_EQ(j["targets"][0]["name"], "centroid");
  EXPECT_NEAR(j["targets"][0]["predicted_tre_mm"].get<double>(), fle / std::sqrt(6.0), 1e-9);  // d_k = 0 at the centroid
  EXPECT_GT(j["targets"][1]["predicted_tre_mm"].get<double>(), 2.0 * fle / std::sqrt(6.0));
}

TEST(CliRegister, NameMismatchNamesTheMissingAndExtraFiducials) {
  const std::string ct = scratch("ct_m.csv"), trk = scratch("trk_m.csv");
  write_csv(ct, kCt);
  auto t = tracker_points(known_T_tracker_ct(), kCt);
  t[0].name = "chin";  // menton -> chin
  write_csv(trk, t);
  const RegRun r = run_cli("register --ct " + ct + " --tracker " + trk);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.out, "orthoguide: " + trk + ": fiducials do not match " + ct + ": missing here: menton; not in " + ct + ": chin\n");
}

TEST(CliRegister, BadNumbersAndBadRowsAreNamedByFileAndLine) {
  const std::string ct = scratch("ct_b.csv"), trk = scratch("trk_b.csv");
  write_csv(trk, tracker_points(known_T_tracker_ct(), kCt));
  {
    std::ofstream f(ct);
    f << "name,x,y,z\nnasion,0,-95,40\n\n# comment\nsella,0,1O,45\n";
  }
  RegRun r = run_cli("register --ct " + ct + " --tracker " + trk);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.out, "orthoguide: " + ct + ": line 5: y of 'sella' is not a number: '1O'\n");
  {
    std::ofstream f(ct);
    f << "nasion,0,-95\n";
  }
  r = run_cli("register --ct " + ct + " --tracker " + trk);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.out, "orthoguide: " + ct + ": line 1: needs 4 fields name,x,y,z, got 3\n");
  {
    std::ofstream f(ct);
    f << "a,0,0,0\nb,1,0,0\na,0,1,0\n";
  }
  r = run_cli("register --ct " + ct + " --tracker " + trk);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.out, "orthoguide: " + ct + ": line 3: fiducial 'a' appears twice\n");
  // Collinear fiducials: the registration's own error, attributed to the CT file.
  write_csv(ct, {{"a", {0, 0, 0}}, {"b", {1, 0, 0}}, {"c", {2, 0, 0}}});
  write_csv(trk, {{"a", {0, 0, 0}}, {"b", {1, 0, 0}}, {"c", {2, 0, 0}}});
  r = run_cli("register --ct " + ct + " --tracker " + trk);
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.out.rfind("orthoguide: " + ct + ": ", 0), 0u) << r.out;
}

TEST(CliRegister, UsageErrorsExitWithTwo) {
  EXPECT_EQ(run_cli("register --tracker x.csv").code, 2);
  EXPECT_EQ(run_cli("register --ct x.csv").code, 2);
  EXPECT_EQ(run_cli("register --ct a.csv --tracker b.csv --bogus").code, 2);
  const RegRun r = run_cli("register --ct " + scratch("none.csv") + " --tracker b.csv");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.out.rfind("orthoguide: " + scratch("none.csv") + ": ", 0), 0u) << r.out;
}
