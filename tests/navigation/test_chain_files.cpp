// chain_files: the registration result and the chain calibration. References are
// hand-written texts and transforms built from angle-axis (never the writer's own output alone).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

#include "../engine/test_support.h"
#include "engine/error.h"
#include "navigation/chain_files.h"

namespace {

using Eigen::AngleAxisd;
using Eigen::Isometry3d;
using Eigen::Vector3d;
using nlohmann::json;

Isometry3d pose(double angle_rad, const Vector3d& axis, const Vector3d& t) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = AngleAxisd(angle_rad, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

json rows(const Isometry3d& T) {
  json r = json::array();
  for (int i = 0; i < 4; ++i) r.push_back({T.matrix()(i, 0), T.matrix()(i, 1), T.matrix()(i, 2), T.matrix()(i, 3)});
  return r;
}

// The error text of parse_registration_result(text), "" when it parses.
std::string reg_error(const std::string& text) {
  try {
    og::nav::parse_registration_result(text, "reg.json");
  } catch (const og::IoError& e) {
    return e.what();
  }
  return "";
}

std::string cal_error(const std::string& text) {
  try {
    og::nav::parse_chain_calibration(text, "cal.json");
  } catch (const og::IoError& e) {
    return e.what();
  }
  return "";
}

void expect_has(const std::string& msg, std::initializer_list<const char*> parts) {
  EXPECT_FALSE(msg.empty());
  for (const char* p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
}

TEST(ChainFiles, ParsesTheRegistrationAsTheCliWritesIt) {
  // Key for key what app/cli_nav.cpp (cmd_register --out) writes, tracker variant, one excluded.
  const Isometry3d T = pose(0.7, Vector3d(1, 2, 3), Vector3d(10, -20, 1500));
  json j;
  j["format"] = "orthoguide-registration";
  j["version"] = 1;
  j["ct_fiducials"] = "ct.csv";
  j["tracker_fiducials"] = "trk.csv";
  j["fiducials_used"] = 3;
  j["excluded"] = "F4";
  j["fre_rms_mm"] = 0.25;
  j["fle_rms_mm_estimate"] = 0.43;
  j["worst"] = "F2";
  j["worst_residual_mm"] = 0.4;
  j["residuals"] = json::array({{{"name", "F1"}, {"residual_mm", 0.1}, {"used", true}},
                                {{"name", "F2"}, {"residual_mm", 0.4}, {"used", true}},
                                {{"name", "F3"}, {"residual_mm", 0.2}, {"used", true}},
                                {{"name", "F4"}, {"residual_mm", 3.5}, {"used", false}}});
  j["T_ct_tracker"] = rows(T);
  j["targets"] = json::array({{{"name", "ANS"}, {"p_ct_mm", {1, 2, 3}}, {"predicted_tre_mm", 0.5}}});
  const og::nav::RegistrationResult r = og::nav::parse_registration_result(j.dump(2), "reg.json");
  ASSERT_TRUE(r.T_ct_tracker.has_value());
  EXPECT_FALSE(r.T_ct_maxR.has_value());
  EXPECT_LT((r.T_ct_tracker->matrix() - T.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  ASSERT_TRUE(r.fre_rms_mm.has_value());
  EXPECT_DOUBLE_EQ(*r.fre_rms_mm, 0.25);
  ASSERT_EQ(r.residuals.size(), 4u);
  EXPECT_EQ(r.residuals[3].name, "F4");
  EXPECT_DOUBLE_EQ(r.residuals[3].residual_mm, 3.5);
  EXPECT_FALSE(r.residuals[3].used);
  EXPECT_TRUE(r.residuals[0].used);

  // Body variant: T_ct_maxR + marker_tool.
  j.erase("T_ct_tracker");
  j.erase("tracker_fiducials");
  j["body"] = "body.json";
  j["marker_tool"] = "regbody";
  j["T_ct_maxR"] = rows(T);
  og::test::TempFolder dir;
  const std::string path = (dir.path() / "reg.json").string();
  std::ofstream(path) << j.dump(2);
  const og::nav::RegistrationResult b = og::nav::read_registration_result(path);
  ASSERT_TRUE(b.T_ct_maxR.has_value());
  EXPECT_FALSE(b.T_ct_tracker.has_value());
  EXPECT_EQ(b.marker_tool, "regbody");
  EXPECT_LT((b.T_ct_maxR->matrix() - T.matrix()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(ChainFiles, MinimalRegistrationHasOnlyTheTransform) {
  const og::nav::RegistrationResult r =
      og::nav::parse_registration_result(R"({"T_ct_maxR":[[1,0,0,1],[0,1,0,2],[0,0,1,3],[0,0,0,1]]})", "r.json");
  ASSERT_TRUE(r.T_ct_maxR.has_value());
  EXPECT_EQ(r.T_ct_maxR->translation(), Vector3d(1, 2, 3));
  EXPECT_FALSE(r.fre_rms_mm.has_value());
  EXPECT_TRUE(r.residuals.empty());
  EXPECT_TRUE(r.marker_tool.empty());
}

TEST(ChainFiles, RegistrationErrorsNameTheFileAndTheKey) {
  const std::string I = "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]";
  expect_has(reg_error("{nope"), {"reg.json", "not JSON"});
  expect_has(reg_error("[1,2]"), {"reg.json", "object"});
  expect_has(reg_error("{}"), {"reg.json", "T_ct_tracker", "T_ct_maxR", "missing"});
  expect_has(reg_error(R"({"T_ct_tracker":)" + I + R"(,"T_ct_maxR":)" + I + "}"), {"reg.json", "both"});
  expect_has(reg_error(R"({"T_ct_tracker":[[1,0,0],[0,1,0]]})"), {"reg.json", "T_ct_tracker", "4 rows"});
  expect_has(reg_error(R"({"T_ct_maxR":[[1,0,0,0],[0,1,0,0],[0,0,1,"x"],[0,0,0,1]]})"), {"T_ct_maxR", "4 rows"});
  // Scaled, mirrored, projective: not rigid.
  expect_has(reg_error(R"({"T_ct_tracker":[[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]})"), {"T_ct_tracker", "not a rigid"});
  expect_has(reg_error(R"({"T_ct_tracker":[[-1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]})"), {"T_ct_tracker", "not a rigid"});
  expect_has(reg_error(R"({"T_ct_tracker":[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]})"), {"T_ct_tracker", "not a rigid"});
  expect_has(reg_error(R"({"format":"other","T_ct_tracker":)" + I + "}"), {"reg.json", "format"});
  expect_has(reg_error(R"({"version":2,"T_ct_tracker":)" + I + "}"), {"reg.json", "version"});
  expect_has(reg_error(R"({"fre_rms_mm":"a","T_ct_tracker":)" + I + "}"), {"fre_rms_mm"});
  expect_has(reg_error(R"({"fre_rms_mm":-1,"T_ct_tracker":)" + I + "}"), {"fre_rms_mm"});
  expect_has(reg_error(R"({"marker_tool":3,"T_ct_maxR":)" + I + "}"), {"marker_tool"});
  expect_has(reg_error(R"({"residuals":{},"T_ct_tracker":)" + I + "}"), {"residuals"});
  expect_has(reg_error(R"({"residuals":[3],"T_ct_tracker":)" + I + "}"), {"residuals[0]"});
  expect_has(reg_error(R"({"residuals":[{"residual_mm":1}],"T_ct_tracker":)" + I + "}"), {"residuals[0].name"});
  expect_has(reg_error(R"({"residuals":[{"name":"F1","residual_mm":1},{"name":"F2"}],"T_ct_tracker":)" + I + "}"),
             {"residuals[1].residual_mm"});
  expect_has(reg_error(R"({"residuals":[{"name":"F1","residual_mm":1,"used":1}],"T_ct_tracker":)" + I + "}"),
             {"residuals[0].used"});
  EXPECT_THROW(og::nav::read_registration_result("/nonexistent/reg.json"), og::IoError);
}

TEST(ChainFiles, CalibrationRoundTripsAndTheTextIsTheDocumentedFormat) {
  og::nav::ChainCalibration c;
  c.T_ct_maxR = pose(0.3, Vector3d(0, 0, 1), Vector3d(1, 2, 3));
  c.T_maxR_head = pose(-1.1, Vector3d(1, 1, 0), Vector3d(-40, 5, 80.25));
  c.T_head_maxPi = pose(2.9, Vector3d(0.2, -1, 0.5), Vector3d(0.001, -1e-3, 123456.5));
  og::test::TempFolder dir;
  const std::string path = (dir.path() / "cal.json").string();
  og::nav::write_chain_calibration(path, c);
  // Independent reading of the text: the keys and matrices the docs name.
  const json j = json::parse(og::test::read_bytes(path));
  EXPECT_EQ(j["format"], "orthoguide-chain-calibration");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j.size(), 5u);
  EXPECT_DOUBLE_EQ(j["T_maxR_head"][2][3].get<double>(), 80.25);
  EXPECT_DOUBLE_EQ(j["T_head_maxPi"][3][3].get<double>(), 1.0);
  const og::nav::ChainCalibration back = og::nav::read_chain_calibration(path);
  EXPECT_EQ(back.T_ct_maxR.matrix(), c.T_ct_maxR.matrix());  // bit-exact (JSON keeps doubles round-trip)
  EXPECT_EQ(back.T_maxR_head.matrix(), c.T_maxR_head.matrix());
  EXPECT_EQ(back.T_head_maxPi.matrix(), c.T_head_maxPi.matrix());
  // No temporary file left next to it (atomic write).
  size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 1u);
  og::nav::ChainCalibration bad = c;
  bad.T_maxR_head.matrix()(0, 3) = std::nan("");
  EXPECT_THROW(og::nav::format_chain_calibration(bad), og::ArgumentError);
}

TEST(ChainFiles, CalibrationErrorsNameTheFileAndTheKey) {
  const std::string I = "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]";
  const std::string head = R"({"format":"orthoguide-chain-calibration","version":1,)";
  const std::string all = R"("T_ct_maxR":)" + I + R"(,"T_maxR_head":)" + I + R"(,"T_head_maxPi":)" + I;
  EXPECT_EQ(cal_error(head + all + "}"), "");
  expect_has(cal_error("nope"), {"cal.json", "not JSON"});
  expect_has(cal_error("3"), {"cal.json", "object"});
  expect_has(cal_error(head + all + R"(,"extra":1})"), {"cal.json", "extra", "unknown key"});
  expect_has(cal_error(R"({"format":"x","version":1,)" + all + "}"), {"cal.json", "format"});
  expect_has(cal_error(R"({"version":1,)" + all + "}"), {"cal.json", "format"});
  expect_has(cal_error(R"({"format":"orthoguide-chain-calibration","version":2,)" + all + "}"), {"cal.json", "version"});
  expect_has(cal_error(R"({"format":"orthoguide-chain-calibration",)" + all + "}"), {"cal.json", "version"});
  expect_has(cal_error(head + R"("T_ct_maxR":)" + I + R"(,"T_maxR_head":)" + I + "}"), {"cal.json", "T_head_maxPi", "missing"});
  expect_has(cal_error(head + R"("T_ct_maxR":)" + I + R"(,"T_maxR_head":[[1]],"T_head_maxPi":)" + I + "}"),
             {"cal.json", "T_maxR_head", "4 rows"});
  expect_has(cal_error(head + R"("T_ct_maxR":[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,2]],"T_maxR_head":)" + I +
                       R"(,"T_head_maxPi":)" + I + "}"),
             {"cal.json", "T_ct_maxR", "not a rigid"});
  EXPECT_THROW(og::nav::read_chain_calibration("/nonexistent/cal.json"), og::IoError);
}

TEST(ChainFiles, ProbeTipAsPivotWritesIt) {
  const og::nav::ProbeTip t = og::nav::parse_probe_tip(
      R"({"format":"orthoguide-pivot","version":1,"tool":"probe","tip_probe_mm":[0.5,-1,-160.25],"rms_mm":0.1})", "tip.json");
  EXPECT_EQ(t.tool, "probe");
  EXPECT_EQ(t.tip_probe_mm, Vector3d(0.5, -1, -160.25));
  auto err = [](const std::string& text) {
    try {
      og::nav::parse_probe_tip(text, "tip.json");
    } catch (const og::IoError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  expect_has(err("x"), {"tip.json", "not JSON"});
  expect_has(err(R"({"version":1,"tool":"p","tip_probe_mm":[0,0,0]})"), {"tip.json", "format"});
  expect_has(err(R"({"format":"orthoguide-pivot","version":2,"tool":"p","tip_probe_mm":[0,0,0]})"), {"version"});
  expect_has(err(R"({"format":"orthoguide-pivot","version":1,"tip_probe_mm":[0,0,0]})"), {"tool"});
  expect_has(err(R"({"format":"orthoguide-pivot","version":1,"tool":"p","tip_probe_mm":[0,0]})"), {"tip_probe_mm"});
  expect_has(err(R"({"format":"orthoguide-pivot","version":1,"tool":"p","tip_probe_mm":[0,"a",0]})"), {"tip_probe_mm"});
}

}  // namespace
