// The guidance session (navigation/guidance_session.h): the workflow rules every face runs.
// References are independent: poses built here from closed forms, register_points on pairs put in
// order by hand, the Fitzpatrick FLE formula written out, marker arrays fitted by SVD here
// (jitter), and the 1/sqrt(N) law of the mean of independent frames.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>

#include "engine/error.h"
#include "navigation/guidance_session.h"
#include "navigation/registration.h"
#include "nav_test_support.h"

namespace {

using Eigen::AngleAxisd;
using Eigen::Isometry3d;
using Eigen::Vector3d;
using og::nav::GuidanceSession;
using og::nav::HoldKind;
using og::nav::NamedPoint;
using og::nav::Role;
using og::nav::ToolStatus;
using og::nav::TrackerSample;

constexpr std::int64_t kFrameNs = 16'666'667;  // 60 Hz

using og::test::pose;
using og::test::sample_at;

// The scene (tracker frame, mm): CT registered to the tracker, the head array, the maxilla array.
const Isometry3d kTctTracker = pose(2.4, Vector3d(0.2, 1, 0.1), Vector3d(40, 1450, 300));
const Isometry3d kHead = pose(0.5, Vector3d::UnitX(), Vector3d(20, -35, -1500));
const Isometry3d kMax = pose(0.8, Vector3d(1, 0, 0.2), Vector3d(35, -95, -1470));

// A plan: the maxilla (its points near the marker) moved 3 mm forward and pitched 4 degrees.
og::plan::NavigationPlan small_plan() {
  og::plan::NavigationPlan p;
  p.frame.T_anat_ct = Isometry3d::Identity();
  p.frame.T_anat_ct.linear() = Vector3d(-1, -1, 1).asDiagonal();
  og::plan::NavigationSegment m;
  m.name = "maxilla";
  m.T_plan_init = pose(4.0 * M_PI / 180.0, Vector3d::UnitX(), Vector3d(0, -3, 1));
  p.segments.push_back(m);
  const Vector3d base = (kTctTracker * kMax).translation();
  const Vector3d offs[] = {{0, -20, 10}, {0, -25, -25}, {-25, 5, -25}, {25, 5, -25}};
  const char* names[] = {"ANS", "U1", "U6R", "U6L"};
  for (int i = 0; i < 4; ++i) p.points.push_back({names[i], "maxilla", base + offs[i], m.T_plan_init * (base + offs[i])});
  return p;
}

og::nav::RegistrationResult tracker_registration() {
  og::nav::RegistrationResult r;
  r.T_ct_tracker = kTctTracker;
  return r;
}

// A session with roles, plan and a registration in the tracker frame; `window_ns` its hold.
GuidanceSession make_session(std::int64_t window_ns) {
  og::nav::GuidanceOptions o;
  o.hold.window_ns = window_ns;
  GuidanceSession s(o);
  s.set_role(Role::Head, "head");
  s.set_role(Role::Maxilla, "maxilla");
  s.set_plan(small_plan());
  s.set_registration(tracker_registration(), "test");
  return s;
}

// Feeds one device frame: head then maxilla (NDI order within a BX reply).
void feed(GuidanceSession& s, const Isometry3d& head, const Isometry3d& maxilla, std::int64_t t, std::uint64_t frame) {
  s.ingest(sample_at("head", head, t, frame));
  s.ingest(sample_at("maxilla", maxilla, t, frame));
}

std::string kinds(const std::vector<og::nav::GuidanceEvent>& events) {
  std::string k;
  for (const auto& e : events) k.append(k.empty() ? "" : ",").append(e.kind);
  return k;
}

// ---- register_named --------------------------------------------------------------------------

const std::vector<NamedPoint> kCt = {{"F1", {-30, -60, -20}}, {"F2", {30, -60, -20}}, {"F3", {-35, -20, -35}},
                                     {"F4", {35, -20, -35}},  {"F5", {0, -75, -5}},   {"F6", {0, -10, -50}}};

std::vector<NamedPoint> seen_from(const Isometry3d& T_tracker_ct, const std::vector<NamedPoint>& ct, const Vector3d& f4_error) {
  std::vector<NamedPoint> out;
  for (auto it = ct.rbegin(); it != ct.rend(); ++it)  // the other order: pairing is by name
    out.push_back({it->name, T_tracker_ct * it->p_mm + (it->name == "F4" ? f4_error : Vector3d::Zero())});
  return out;
}

TEST(RegisterNamed, PairsByNameAndEqualsRegisterPointsOnOrderedPairs) {
  const auto trk = seen_from(kTctTracker.inverse(), kCt, Vector3d(0.4, -0.2, 0.3));
  const og::nav::NamedRegistration r = og::nav::register_named(kCt, trk);
  std::vector<Vector3d> fixed, moving;
  for (const auto& p : kCt) {
    fixed.push_back(p.p_mm);
    for (const auto& q : trk)
      if (q.name == p.name) moving.push_back(q.p_mm);
  }
  const og::nav::Registration ref = og::nav::register_points(fixed, moving);
  EXPECT_LT((r.fit.T_ct_tracker.matrix() - ref.T_ct_tracker.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(r.names.front(), "F1");
  EXPECT_EQ(r.names[r.fit.worst_index], "F4");
  EXPECT_NEAR(r.fle_rms_mm, ref.fre_rms_mm * std::sqrt(6.0 / 4.0), 1e-12);  // FLE^2 = FRE^2 N / (N - 2)
  // Leave F4 out: the other five fit exactly; the TRE prediction uses those five.
  const og::nav::NamedRegistration ex = og::nav::register_named(kCt, trk, "F4");
  EXPECT_EQ(ex.excluded, "F4");
  EXPECT_EQ(ex.used(), 5u);
  EXPECT_LT(ex.fit.fre_rms_mm, 1e-9);
  EXPECT_NEAR(ex.fit.residual_mm[3], Vector3d(0.4, -0.2, 0.3).norm(), 1e-6);
  EXPECT_LT((ex.fit.T_ct_tracker.matrix() - kTctTracker.matrix()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(RegisterNamed, RefusesMissingAndExtraNamesNamingThem) {
  auto trk = seen_from(kTctTracker.inverse(), kCt, Vector3d::Zero());
  trk.back().name = "chin";  // F1 -> chin
  trk.push_back({"F9", {1, 2, 3}});
  try {
    og::nav::register_named(kCt, trk, "", "ct.csv");
    FAIL() << "no error";
  } catch (const og::nav::FiducialMismatch& e) {
    EXPECT_EQ(std::string(e.what()), "fiducials do not match ct.csv: missing here: F1; not in ct.csv: chin, F9");
  }
  // Extra names alone are refused too (the old window checked only missing ones).
  auto extra = seen_from(kTctTracker.inverse(), kCt, Vector3d::Zero());
  extra.push_back({"F7", {0, 0, 0}});
  EXPECT_THROW(og::nav::register_named(kCt, extra), og::nav::FiducialMismatch);
  EXPECT_THROW(og::nav::register_named(kCt, seen_from(kTctTracker.inverse(), kCt, Vector3d::Zero()), "F8"), og::ArgumentError);
  const std::vector<NamedPoint> three(kCt.begin(), kCt.begin() + 3);
  EXPECT_THROW(og::nav::register_named(three, seen_from(kTctTracker.inverse(), three, Vector3d::Zero()), "F2"), og::ArgumentError);
}

// ---- the freshness rule -----------------------------------------------------------------------

TEST(GuidanceSession, OneFreshnessRuleForEveryCaller) {
  og::nav::PoseSample p;
  p.host_time_ns = 1'000'000'000;
  EXPECT_EQ(og::nav::pose_problem(std::nullopt, 0, 100'000'000), "no sample");
  EXPECT_EQ(og::nav::pose_problem(p, p.host_time_ns + 100'000'000, 100'000'000), "");
  EXPECT_EQ(og::nav::pose_problem(p, p.host_time_ns + 150'000'000, 100'000'000), "sample 150.0 ms old (limit 100.0 ms)");
  EXPECT_EQ(og::nav::pose_problem(p, p.host_time_ns - 150'000'000, 100'000'000), "sample 150.0 ms in the future (limit 100.0 ms)");
  p.status = ToolStatus::Missing;
  EXPECT_EQ(og::nav::pose_problem(p, p.host_time_ns, 100'000'000), "not visible");
  // The session's tool table and current_pose use it.
  GuidanceSession s = make_session(0);
  feed(s, kHead, kMax, 5'000'000'000, 7);
  EXPECT_TRUE(s.current_pose("head", 5'050'000'000).has_value());
  std::string why;
  EXPECT_FALSE(s.current_pose("head", 5'150'000'000, &why).has_value());
  EXPECT_EQ(why, "'head': sample 150.0 ms old (limit 100.0 ms)");
  EXPECT_EQ(s.tools(5'150'000'000).front().problem, "sample 150.0 ms old (limit 100.0 ms)");
}

TEST(GuidanceSession, ARepeatedDeviceFrameIsDroppedSoItCannotLookFresh) {
  GuidanceSession s = make_session(0);
  feed(s, kHead, kMax, 5'000'000'000, 7);
  // The same frame again, received 80 ms later (a poll within one camera frame, or a stalled
  // device answering with its last frame): dropped, so the age still counts from the first.
  EXPECT_FALSE(s.ingest(sample_at("head", kHead, 5'080'000'000, 7)));
  EXPECT_EQ(s.repeated_frames(), 1u);
  EXPECT_EQ(s.latest("head")->host_time_ns, 5'000'000'000);
  EXPECT_TRUE(s.ingest(sample_at("head", kHead, 5'090'000'000, 8)));
}

// ---- captures: one device frame ---------------------------------------------------------------

// The patient's head moves 1 mm per frame (head array and maxilla move together, rigidly); the
// maxilla relative to the head never changes: T_head_maxPi = kHead^-1 kMax exactly.
Isometry3d patient_at(std::uint64_t frame) {
  return pose(0.002 * double(frame), Vector3d(0, 0, 1), Vector3d(1.0 * double(frame), 0.3 * double(frame), 0));
}

TEST(GuidanceSession, CapturesPairHeadAndMarkerOfOneDeviceFrameWhileTheHeadMoves) {
  // A registration in the marker frame (a registration body on the splint: no tracker-frame
  // stillness needed), the default 0.5 s hold. Frames arrive head first; a capture that paired the
  // newest head with the newest marker would pair frame f+1's head with frame f's maxilla and be
  // off by the head's move between frames (1 mm here).
  GuidanceSession s = make_session(500'000'000);
  og::nav::RegistrationResult r;
  r.T_ct_maxR = kTctTracker * kMax;
  s.set_registration(r, "body");
  const Isometry3d want = kHead.inverse() * kMax;
  std::int64_t t = 1'000'000'000;
  std::uint64_t f = 100;
  ASSERT_TRUE(s.request_capture(HoldKind::RegistrationPose, t));
  for (int k = 0; k < 40 && !s.registration_pose_captured(); ++k, ++f, t += kFrameNs) feed(s, patient_at(f) * kHead, patient_at(f) * kMax, t, f);
  ASSERT_TRUE(s.registration_pose_captured()) << kinds(s.take_events());
  EXPECT_LT((s.calibration()->T_maxR_head.matrix() - want.inverse().matrix()).cwiseAbs().maxCoeff(), 1e-9);
  // Now the maxilla's samples lag one frame behind the head's (a tool reported in messages of its
  // own): frame f's head, then frame f-1's maxilla. The newest two never belong together.
  ASSERT_TRUE(s.request_capture(HoldKind::InitialMaxilla, t));
  for (int k = 0; k < 40 && !s.initial_captured(); ++k, ++f, t += kFrameNs) {
    s.ingest(sample_at("head", patient_at(f) * kHead, t, f));
    if (k > 0) s.ingest(sample_at("maxilla", patient_at(f - 1) * kMax, t, f - 1));
  }
  ASSERT_TRUE(s.initial_captured());
  EXPECT_LT((s.calibration()->T_head_maxPi.matrix() - want.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  const auto events = s.take_events();
  ASSERT_GE(events.size(), 2u);
  EXPECT_EQ(events[events.size() - 2].kind, "capture_registration_pose");
  EXPECT_EQ(events.back().kind, "capture_initial_maxilla");
  EXPECT_EQ(events.back().frames, 31u);  // 0.5 s at 60 Hz
  EXPECT_EQ(events.back().last_frame - events.back().first_frame, 30u);
  EXPECT_LT(events.back().sd_mm, 1e-9) << "the marker does not move relative to the head";
  // With the chain: the maxilla has not moved from its CT position, every point is its planned move away.
  const auto g = s.evaluate(t);
  ASSERT_TRUE(g.valid()) << g.reason;
  for (size_t i = 0; i < g.reading->points.size(); ++i) {
    const auto& p = small_plan().points[i];
    EXPECT_NEAR(g.reading->points[i].distance_mm, (p.planned_ct_mm - p.initial_ct_mm).norm(), 1e-9);
  }
}

TEST(GuidanceSession, AOneFrameCaptureTakesTheNewestFrameThatHasBothMarkers) {
  GuidanceSession s = make_session(0);
  og::nav::RegistrationResult r;
  r.T_ct_maxR = kTctTracker * kMax;
  s.set_registration(r, "body");
  const std::int64_t t = 2'000'000'000;
  feed(s, patient_at(1) * kHead, patient_at(1) * kMax, t, 1);
  s.ingest(sample_at("head", patient_at(2) * kHead, t + kFrameNs, 2));  // frame 2's maxilla not here yet
  ASSERT_TRUE(s.request_capture(HoldKind::BothCaptures, t + kFrameNs));
  EXPECT_LT((s.calibration()->T_head_maxPi.matrix() - (kHead.inverse() * kMax).matrix()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(s.take_events().back().first_frame, 1u);
  // No frame with both: refused with the reason.
  GuidanceSession lone = make_session(0);
  lone.set_registration(r, "body");
  lone.ingest(sample_at("head", kHead, t, 1));
  lone.ingest(sample_at("maxilla", kMax, t, 2));
  std::string why;
  EXPECT_FALSE(lone.request_capture(HoldKind::RegistrationPose, t, &why));
  EXPECT_NE(why.find("no recent device frame has both"), std::string::npos) << why;
}

TEST(GuidanceSession, ASourceWithoutFrameNumbersCannotBeCapturedFrom) {
  GuidanceSession s = make_session(500'000'000);
  ASSERT_TRUE(s.request_capture(HoldKind::RegistrationPose, 0));
  for (int k = 0; k < 40; ++k) feed(s, kHead, kMax, k * kFrameNs, 0);  // frame 0: no known instant
  EXPECT_TRUE(s.hold().has_value()) << "never paired";
  s.update(1'600'000'000);
  EXPECT_FALSE(s.hold().has_value());
  auto e = s.take_events();
  ASSERT_FALSE(e.empty());
  EXPECT_EQ(e.back().kind, "capture_refused");
  EXPECT_NE(e.back().message.find("no device frame numbers"), std::string::npos) << e.back().message;
  // One unnumbered sample among numbered ones (an OpenIGTLink server's first, unstamped message)
  // does not spoil a hold.
  ASSERT_TRUE(s.request_capture(HoldKind::RegistrationPose, 2'000'000'000));
  feed(s, kHead, kMax, 2'000'000'000, 0);
  for (int k = 1; k <= 31; ++k) feed(s, kHead, kMax, 2'000'000'000 + k * kFrameNs, std::uint64_t(k));
  EXPECT_TRUE(s.registration_pose_captured());
  // A one-frame capture from a source without numbers is refused at once.
  GuidanceSession one = make_session(0);
  feed(one, kHead, kMax, 1000, 0);
  std::string why;
  EXPECT_FALSE(one.request_capture(HoldKind::RegistrationPose, 1000, &why));
  EXPECT_NE(why.find("no device frame numbers"), std::string::npos) << why;
}

// ---- hold still -------------------------------------------------------------------------------

// A 4-marker array (NDI-like, 88 mm span): the pose the tracker reports is the rigid fit of its
// markers seen with isotropic Gaussian jitter of 3-D RMS `jitter_mm` (fitted here by SVD).
const std::vector<Vector3d> kArray = {{0, 0, 0}, {0, 28.6, 41.0}, {0, 0, 88.0}, {0, -44.3, 40.5}};
Isometry3d jittered(const Isometry3d& T, double jitter_mm, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, jitter_mm / std::sqrt(3.0));
  std::vector<Vector3d> seen;
  for (const Vector3d& m : kArray) seen.push_back(T * m + Vector3d(n(rng), n(rng), n(rng)));
  return og::nav::register_points(seen, kArray).T_ct_tracker;
}

// Builds a calibrated session (exact calibration) and returns it.
GuidanceSession calibrated(const og::nav::HoldStillOptions& hold) {
  og::nav::GuidanceOptions o;
  o.hold = hold;
  GuidanceSession s(o);
  s.set_role(Role::Head, "head");
  s.set_role(Role::Maxilla, "maxilla");
  s.set_plan(small_plan());
  s.set_calibration(og::nav::calibrate_chain(kTctTracker, kMax, kHead, kHead, kMax));
  return s;
}

TEST(GuidanceSession, AveragingNFramesDividesTheJitterBySqrtN) {
  // 0.09 mm per marker (the frame-to-frame jitter of IR trackers); the averaged reading of the
  // first landmark, measured 300 times with N = 4, 16 and 64 frames: SD(N) sqrt(N) is the same.
  og::nav::HoldStillOptions hold;
  hold.max_drift_mm = hold.max_sd_mm = 100;  // this test is about the statistics, not the limits
  std::mt19937_64 rng(11);
  std::vector<double> sd;
  for (int N : {4, 16, 64}) {
    hold.window_ns = std::int64_t(N - 1) * kFrameNs;
    GuidanceSession s = calibrated(hold);
    std::vector<Vector3d> got;
    std::int64_t t = 1'000'000'000;
    std::uint64_t f = 1;
    for (int rep = 0; rep < 300; ++rep) {
      ASSERT_TRUE(s.request_measure(t));
      for (int k = 0; k < N; ++k, ++f, t += kFrameNs) feed(s, jittered(kHead, 0.09, rng), jittered(kMax, 0.09, rng), t, f);
      ASSERT_FALSE(s.hold().has_value());
      ASSERT_TRUE(s.last_measurement().has_value()) << kinds(s.take_events());
      ASSERT_EQ(s.last_measurement()->frames, size_t(N));
      got.push_back(s.last_measurement()->reading.points[0].current_ct_mm);
    }
    Vector3d mean = Vector3d::Zero();
    for (const auto& p : got) mean += p / double(got.size());
    double sq = 0;
    for (const auto& p : got) sq += (p - mean).squaredNorm();
    sd.push_back(std::sqrt(sq / double(got.size() - 1)));
  }
  std::printf("averaged reading of ANS, SD over 300 holds: N=4 %.4f mm, N=16 %.4f mm, N=64 %.4f mm (x sqrt(N): %.4f %.4f %.4f)\n",
              sd[0], sd[1], sd[2], sd[0] * 2, sd[1] * 4, sd[2] * 8);
  EXPECT_GT(sd[0], 0.02) << "the jitter reaches the landmark";
  EXPECT_NEAR(sd[1] / sd[0], 0.5, 0.5 * 0.15) << sd[0] << " " << sd[1];
  EXPECT_NEAR(sd[2] / sd[0], 0.25, 0.25 * 0.15) << sd[0] << " " << sd[2];
}

TEST(GuidanceSession, AToolMovingOneMillimetreDuringTheHoldIsRefused) {
  std::mt19937_64 rng(5);
  GuidanceSession s = calibrated(og::nav::HoldStillOptions{});  // the defaults: 0.5 s, 0.25 mm drift
  std::int64_t t = 1'000'000'000;
  std::uint64_t f = 1;
  // Held still (jitter only): measured, with its SD shown.
  ASSERT_TRUE(s.request_measure(t));
  for (int k = 0; k < 31; ++k, ++f, t += kFrameNs) feed(s, jittered(kHead, 0.09, rng), jittered(kMax, 0.09, rng), t, f);
  auto e = s.take_events();
  ASSERT_EQ(kinds(e), "measurement") << (e.empty() ? "" : e.back().message);
  ASSERT_TRUE(s.last_measurement().has_value());
  EXPECT_EQ(s.last_measurement()->point_sd_mm.size(), 4u);
  EXPECT_LT(s.last_measurement()->point_sd_mm[0], 0.25);
  EXPECT_NEAR(s.last_measurement()->window_s, 0.5, 1e-6);
  // The maxilla moving 1 mm along x over the window (with the same jitter): refused, nothing new.
  const auto before = s.last_measurement()->host_time_ns;
  ASSERT_TRUE(s.request_measure(t));
  for (int k = 0; k < 31; ++k, ++f, t += kFrameNs) {
    const Isometry3d moved = Eigen::Translation3d(k / 30.0, 0, 0) * kMax;
    feed(s, jittered(kHead, 0.09, rng), jittered(moved, 0.09, rng), t, f);
  }
  e = s.take_events();
  ASSERT_EQ(kinds(e), "measurement_refused");
  EXPECT_NE(e.back().message.find("moved"), std::string::npos) << e.back().message;
  EXPECT_NE(e.back().message.find("limit 0.25 mm"), std::string::npos) << e.back().message;
  EXPECT_EQ(s.last_measurement()->host_time_ns, before);
  // The same for a capture: the maxilla moving while the initial maxilla is captured.
  GuidanceSession c = make_session(500'000'000);
  ASSERT_TRUE(c.request_capture(HoldKind::BothCaptures, t));
  for (int k = 0; k < 31; ++k, ++f, t += kFrameNs) feed(c, kHead, Eigen::Translation3d(0, k / 30.0, 0) * kMax, t, f);
  EXPECT_FALSE(c.registration_pose_captured());
  EXPECT_EQ(kinds(c.take_events()), "registration,capture_refused");
}

TEST(GuidanceSession, AMarkerLostOrAHoldNotFilledInTimeIsRefusedWithTheReason) {
  GuidanceSession s = make_session(500'000'000);
  std::int64_t t = 1'000'000'000;
  ASSERT_TRUE(s.request_capture(HoldKind::RegistrationPose, t));
  feed(s, kHead, kMax, t, 1);
  s.ingest(sample_at("head", kHead, t + kFrameNs, 2));
  s.ingest(sample_at("maxilla", kMax, t + kFrameNs, 2, ToolStatus::Missing));
  auto e = s.take_events();
  ASSERT_EQ(kinds(e), "registration,capture_refused");
  EXPECT_NE(e.back().message.find("maxilla marker 'maxilla': not visible during the hold"), std::string::npos) << e.back().message;
  // Only the head in view: after window + 1 s the hold gives up.
  ASSERT_TRUE(s.request_capture(HoldKind::RegistrationPose, t));
  for (int k = 0; k < 10; ++k) s.ingest(sample_at("head", kHead, t + k * kFrameNs, 10 + std::uint64_t(k)));
  s.update(t + 1'400'000'000);
  EXPECT_TRUE(s.hold().has_value());
  s.update(t + 1'600'000'000);
  EXPECT_FALSE(s.hold().has_value());
  e = s.take_events();
  ASSERT_EQ(kinds(e), "capture_refused");
  EXPECT_NE(e.back().message.find("only 0 frames with every tool"), std::string::npos) << e.back().message;
  EXPECT_NE(e.back().message.find("in view"), std::string::npos) << e.back().message;
}

// ---- evaluate ---------------------------------------------------------------------------------

TEST(GuidanceSession, EvaluateNamesTheNextStepUntilNavigatingThenGivesNumbersOrAReason) {
  og::nav::GuidanceOptions o;
  o.hold.window_ns = 0;
  GuidanceSession s(o);
  EXPECT_EQ(s.evaluate(0).reason, "next: connect the tracker");
  s.set_role(Role::Head, "head");
  s.set_role(Role::Maxilla, "maxilla");
  feed(s, kHead, kMax, 1'000'000'000, 1);
  EXPECT_EQ(s.evaluate(0).reason, "next: choose the plan");
  og::plan::NavigationPlan two = small_plan();
  og::plan::NavigationSegment mandible;
  mandible.name = "mandible";
  two.segments.push_back(mandible);
  two.segments.front().name = "upper";
  for (auto& p : two.points) p.segment = "upper";
  s.set_plan(two);
  EXPECT_EQ(s.evaluate(0).reason, "next: choose the tracked segment");
  EXPECT_THROW(s.select_segment("nose"), og::ArgumentError);
  s.select_segment("upper");
  EXPECT_EQ(s.evaluate(0).reason, "next: load the registration");
  s.set_registration(tracker_registration(), "test");
  EXPECT_NE(s.evaluate(0).reason.find("next: capture the registration pose"), std::string::npos);
  ASSERT_TRUE(s.request_capture(HoldKind::RegistrationPose, 1'000'000'000));
  EXPECT_NE(s.evaluate(0).reason.find("next: capture the initial maxilla"), std::string::npos);
  EXPECT_FALSE(s.evaluate(0).navigating);
  ASSERT_TRUE(s.request_capture(HoldKind::InitialMaxilla, 1'000'000'000));
  auto g = s.evaluate(1'010'000'000);
  ASSERT_TRUE(g.valid()) << g.reason;
  EXPECT_TRUE(g.navigating);
  EXPECT_EQ(*g.latency_ns, 10'000'000);
  g = s.evaluate(1'200'000'000);
  EXPECT_FALSE(g.valid());
  EXPECT_TRUE(g.navigating);
  EXPECT_EQ(g.reason, "head marker: sample 200.0 ms old (limit 100.0 ms); maxilla marker: sample 200.0 ms old (limit 100.0 ms)");
  s.disconnect();
  EXPECT_EQ(s.evaluate(1'010'000'000).reason, "no tracker connected");
}

TEST(GuidanceSession, SourceStateTextSaysWhenNothingHasArrivedYet) {
  EXPECT_EQ(og::nav::source_state_text(og::nav::SourceState::Tracking, false), "connected, waiting for the first sample");
  EXPECT_EQ(og::nav::source_state_text(og::nav::SourceState::Tracking, true), "tracking");
  EXPECT_EQ(og::nav::source_state_text(og::nav::SourceState::LostContact, true), "lost contact");
}

}  // namespace
