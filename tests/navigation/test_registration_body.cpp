// Registration body: fiducials measured in the marker frame from simulated probe recordings with
// known poses and noise; the file round trip; every error.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <functional>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "nav_test_support.h"
#include "../engine/test_support.h"
#include "engine/error.h"
#include "navigation/registration_body.h"

namespace {

using og::nav::BodyFiducial;
using og::nav::RegistrationBody;
using og::nav::ToolStatus;
using og::nav::TrackerSample;

using og::test::pose;
using og::test::sample;

const Eigen::Vector3d kTip(1.5, -2.0, 160.0);       // probe tip, probe frame
const Eigen::Vector3d kFid(12.0, -30.0, 45.0);      // the fiducial, marker frame (truth)

// `n` frames of a probe touching kFid on a body whose marker sits at T_tracker_marker(i) (moving
// when `move`), the probe at a different orientation each frame, and Gaussian noise of `sigma_mm`
// per axis on the tip position (applied to the probe translation).
std::vector<TrackerSample> recording(int n, double sigma_mm, bool move, unsigned seed = 7) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma_mm);
  std::vector<TrackerSample> out;
  for (int i = 0; i < n; ++i) {
    const double a = 0.01 * i;
    const Eigen::Isometry3d T_tracker_marker =
        move ? pose(0.3 + a, {0.2, 1, 0.1}, {-100.0 + 3.0 * i, 50.0 - i, -1500.0 + 0.5 * i})
             : pose(0.3, {0.2, 1, 0.1}, {-100.0, 50.0, -1500.0});
    const Eigen::Vector3d fid_tracker = T_tracker_marker * kFid;
    Eigen::Isometry3d T_tracker_probe = pose(0.5 + 0.02 * i, {1, 0.3 * std::sin(i), -0.4}, Eigen::Vector3d::Zero());
    // choose the translation so that the tip lands on the fiducial, plus noise
    T_tracker_probe.translation() = fid_tracker - T_tracker_probe.linear() * kTip +
                                    Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    const auto f = static_cast<std::uint64_t>(100 + i);
    out.push_back(sample("body", T_tracker_marker, f));
    out.push_back(sample("probe", T_tracker_probe, f));
  }
  return out;
}

TEST(RegistrationBody, MeanWithinNoiseOfTruthAndSpreadMatchesNoise) {
  const double sigma = 0.1;
  const int n = 400;
  const auto rec = recording(n, sigma, false);
  const BodyFiducial f = og::nav::measure_body_fiducial(rec, "body", "probe", kTip, "F1");
  EXPECT_EQ(f.name, "F1");
  EXPECT_EQ(f.frames, static_cast<std::size_t>(n));
  // 3-D error of the mean: each axis has sigma/sqrt(n); allow 4 sigma in 3-D.
  EXPECT_LT((f.p_marker_mm - kFid).norm(), 4.0 * sigma * std::sqrt(3.0) / std::sqrt(double(n)));
  // RMS spread of 3-D Gaussian noise is sigma*sqrt(3) (rotation by the marker keeps it isotropic).
  EXPECT_NEAR(f.rms_mm, sigma * std::sqrt(3.0), 0.1 * sigma * std::sqrt(3.0));
}

TEST(RegistrationBody, MarkerMovingBetweenFramesDoesNotChangeTheAnswer) {
  const auto still = og::nav::measure_body_fiducial(recording(50, 0.0, false), "body", "probe", kTip, "F1");
  const auto moving = og::nav::measure_body_fiducial(recording(50, 0.0, true), "body", "probe", kTip, "F1");
  EXPECT_LT((still.p_marker_mm - kFid).norm(), 1e-9);
  EXPECT_LT((moving.p_marker_mm - kFid).norm(), 1e-9);
  EXPECT_LT(moving.rms_mm, 1e-9);
}

TEST(RegistrationBody, OnlyFramesWithBothToolsOkAndSameDeviceFrameCount) {
  auto rec = recording(30, 0.0, true);
  // 5 frames where the marker is missing, with a garbage pose: skipped.
  for (int i = 0; i < 5; ++i) rec[static_cast<std::size_t>(2 * i)].status = ToolStatus::Missing;
  for (int i = 0; i < 5; ++i) rec[static_cast<std::size_t>(2 * i)].T_tracker_tool[3] = 1e6;
  // a probe sample from a frame with no marker sample at all, far away: skipped.
  rec.push_back(sample("probe", pose(0, {1, 0, 0}, {9999, 0, 0}), 5000));
  // another tool in the recording: ignored.
  rec.push_back(sample("head", pose(0, {1, 0, 0}, {1, 2, 3}), 101));
  const auto f = og::nav::measure_body_fiducial(rec, "body", "probe", kTip, "F1");
  EXPECT_EQ(f.frames, 25u);
  EXPECT_LT((f.p_marker_mm - kFid).norm(), 1e-9);
}

TEST(RegistrationBody, TooFewFramesNamesFiducialAndCount) {
  const auto rec = recording(9, 0.0, false);
  try {
    og::nav::measure_body_fiducial(rec, "body", "probe", kTip, "nasion_ball");
    FAIL() << "expected ArgumentError";
  } catch (const og::ArgumentError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("nasion_ball"), std::string::npos) << m;
    EXPECT_NE(m.find("9 frames"), std::string::npos) << m;
    EXPECT_NE(m.find("10"), std::string::npos) << m;
  }
  og::nav::FiducialMeasureOptions lax;
  lax.min_frames = 5;
  EXPECT_NO_THROW(og::nav::measure_body_fiducial(rec, "body", "probe", kTip, "nasion_ball", lax));
}

TEST(RegistrationBody, SpreadAboveLimitNamesFiducialAndFigure) {
  const auto rec = recording(100, 1.0, false);  // ~1.7 mm RMS
  try {
    og::nav::measure_body_fiducial(rec, "body", "probe", kTip, "F3");
    FAIL() << "expected ArgumentError";
  } catch (const og::ArgumentError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("F3"), std::string::npos) << m;
    EXPECT_NE(m.find("spread 1."), std::string::npos) << m;
    EXPECT_NE(m.find("0.5 mm"), std::string::npos) << m;
  }
  og::nav::FiducialMeasureOptions lax;
  lax.max_spread_mm = 3.0;
  EXPECT_NO_THROW(og::nav::measure_body_fiducial(rec, "body", "probe", kTip, "F3", lax));
}

TEST(RegistrationBody, BadArguments) {
  const auto rec = recording(20, 0.0, false);
  EXPECT_THROW(og::nav::measure_body_fiducial(rec, "", "probe", kTip, "F"), og::ArgumentError);
  EXPECT_THROW(og::nav::measure_body_fiducial(rec, "probe", "probe", kTip, "F"), og::ArgumentError);
  EXPECT_THROW(og::nav::measure_body_fiducial(rec, "body", "probe", Eigen::Vector3d(NAN, 0, 0), "F"), og::ArgumentError);
  og::nav::FiducialMeasureOptions bad;
  bad.max_spread_mm = 0.0;
  EXPECT_THROW(og::nav::measure_body_fiducial(rec, "body", "probe", kTip, "F", bad), og::ArgumentError);
  EXPECT_THROW(og::nav::measure_body_fiducial({}, "body", "probe", kTip, "F"), og::ArgumentError);
  EXPECT_THROW(og::nav::measure_body_fiducial(rec, "body", "wand", kTip, "F"), og::ArgumentError);  // no such tool
}

RegistrationBody example_body() {
  RegistrationBody b;
  b.marker_tool = "body";
  b.probe_tool = "probe";
  b.tip_probe_mm = {0.1, -0.2, 160.123456789012345};
  b.fiducials = {{"F1", {1.0 / 3.0, 2, 3}, 0.05, 40}, {"F2", {-4, 5.5, 6e-7}, 0.1, 12}, {"F3", {7, 8, -9}, 0.0, 10}};
  return b;
}

TEST(RegistrationBodyFile, RoundTripIsExact) {
  og::test::TempFolder dir;
  const auto b = example_body();
  og::nav::write_registration_body(dir.file("body.json"), b);
  const auto j = nlohmann::json::parse(og::test::read_bytes(dir.file("body.json")));
  EXPECT_EQ(j["format"], "orthoguide-registration-body");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["fiducials"][1]["name"], "F2");
  const auto r = og::nav::read_registration_body(dir.file("body.json"));
  EXPECT_EQ(r.marker_tool, "body");
  EXPECT_EQ(r.probe_tool, "probe");
  EXPECT_EQ(r.tip_probe_mm, b.tip_probe_mm);
  ASSERT_EQ(r.fiducials.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(r.fiducials[i].name, b.fiducials[i].name);
    EXPECT_EQ(r.fiducials[i].p_marker_mm, b.fiducials[i].p_marker_mm);
    EXPECT_EQ(r.fiducials[i].rms_mm, b.fiducials[i].rms_mm);
    EXPECT_EQ(r.fiducials[i].frames, b.fiducials[i].frames);
  }
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"body.json"});  // no temp file left
}

TEST(RegistrationBodyFile, WriterRejectsBadBodies) {
  og::test::TempFolder dir;
  auto b = example_body();
  b.fiducials[2].name = "F1";
  EXPECT_THROW(og::nav::write_registration_body(dir.file("b.json"), b), og::ArgumentError);
  b = example_body();
  b.marker_tool.clear();
  EXPECT_THROW(og::nav::write_registration_body(dir.file("b.json"), b), og::ArgumentError);
  b = example_body();
  b.fiducials.clear();
  EXPECT_THROW(og::nav::write_registration_body(dir.file("b.json"), b), og::ArgumentError);
  b = example_body();
  b.fiducials[0].p_marker_mm.x() = INFINITY;
  EXPECT_THROW(og::nav::write_registration_body(dir.file("b.json"), b), og::ArgumentError);
  EXPECT_THROW(og::nav::write_registration_body(dir.file("no/such/dir/b.json"), example_body()), og::IoError);
  EXPECT_FALSE(std::filesystem::exists(dir.file("b.json")));
}

// A mutation of the written file and the words its error must contain.
struct Bad {
  std::string what;
  std::function<void(nlohmann::json&)> mutate;
  std::string expect;
};

TEST(RegistrationBodyFile, StrictReaderNamesFileAndField) {
  og::test::TempFolder dir;
  const std::string good = dir.file("good.json");
  og::nav::write_registration_body(good, example_body());
  const auto base = nlohmann::json::parse(og::test::read_bytes(good));
  const std::vector<Bad> cases = {
      {"format", [](nlohmann::json& j) { j["format"] = "orthoguide-registration"; }, "\"format\""},
      {"version", [](nlohmann::json& j) { j["version"] = 2; }, "\"version\" 2"},
      {"version type", [](nlohmann::json& j) { j["version"] = "1"; }, "\"version\""},
      {"marker missing", [](nlohmann::json& j) { j.erase("marker_tool"); }, "missing field \"marker_tool\""},
      {"marker empty", [](nlohmann::json& j) { j["marker_tool"] = ""; }, "\"marker_tool\""},
      {"probe type", [](nlohmann::json& j) { j["probe_tool"] = 3; }, "\"probe_tool\" must be a string"},
      {"tip size", [](nlohmann::json& j) { j["tip_probe_mm"] = {1, 2}; }, "\"tip_probe_mm\""},
      {"unknown top", [](nlohmann::json& j) { j["colour"] = "red"; }, "unknown field \"colour\""},
      {"no fiducials", [](nlohmann::json& j) { j["fiducials"] = nlohmann::json::array(); }, "\"fiducials\" is empty"},
      {"fid x type", [](nlohmann::json& j) { j["fiducials"][1]["x"] = "1"; }, "fiducials[1]: \"x\" must be a number"},
      {"fid z missing", [](nlohmann::json& j) { j["fiducials"][2].erase("z"); }, "fiducials[2]: missing field \"z\""},
      {"fid dup", [](nlohmann::json& j) { j["fiducials"][2]["name"] = "F1"; }, "'F1' appears twice"},
      {"fid unknown", [](nlohmann::json& j) { j["fiducials"][0]["w"] = 1; }, "fiducials[0]: unknown field \"w\""},
      {"fid frames", [](nlohmann::json& j) { j["fiducials"][0]["frames"] = -3; }, "\"frames\""},
      {"fid rms", [](nlohmann::json& j) { j["fiducials"][0]["rms_mm"] = -0.1; }, "\"rms_mm\" is negative"},
  };
  for (const auto& c : cases) {
    auto j = base;
    c.mutate(j);
    const std::string p = dir.file("bad.json");
    og::test::write_bytes(p, j.dump());
    try {
      og::nav::read_registration_body(p);
      ADD_FAILURE() << c.what << ": expected IoError";
    } catch (const og::IoError& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.rfind(p, 0), 0u) << c.what << ": " << m;
      EXPECT_NE(m.find(c.expect), std::string::npos) << c.what << ": " << m;
    }
  }
  og::test::write_bytes(dir.file("x.json"), "{not json");
  EXPECT_THROW(og::nav::read_registration_body(dir.file("x.json")), og::IoError);
  EXPECT_THROW(og::nav::read_registration_body(dir.file("absent.json")), og::IoError);
}

}  // namespace
