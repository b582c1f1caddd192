// Navigate mode's controller (app/nav_controller.h), on its own, without a window or a GL context:
// actions in, state out. Connect to a simulated NDI tracker over TCP (tools appear; unplug ->
// not tracking; replug -> tracking again without reconnecting by hand), and the guidance numbers
// after the two captures against a TransformChain built independently (calibrate_chain) and closed
// forms (maxilla at its plan -> 0 mm; 2 mm off along CT +x -> 2 mm, dx = -2 in the anatomical frame).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <thread>

#include "../engine/test_support.h"
#include "cli_test_support.h"
#include "../navigation/nav_test_support.h"
#include "navigation/ndi_simulator.h"
#include "navigation/registration_body.h"
#include "navigation/scenario.h"
#include "navigation/transform_chain.h"
#include "planning/relocation.h"
#include "engine/mesh_io.h"
#include "nav_controller.h"

namespace {

using Eigen::AngleAxisd;
using Eigen::Isometry3d;
using Eigen::Vector3d;

Isometry3d pose(double angle, const Vector3d& axis, const Vector3d& t) {
  Isometry3d T = Isometry3d::Identity();
  T.linear() = AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = t;
  return T;
}

// A plan with a maxilla moved 3 mm forward (CT -y) and pitched 4 degrees, three points on it and
// one on the skull.
og::plan::NavigationPlan small_plan() {
  og::plan::NavigationPlan p;
  p.frame = og::plan::ct_anatomical_frame();
  og::plan::NavigationSegment m;
  m.name = "maxilla";
  m.T_plan_init = pose(4.0 * M_PI / 180.0, Vector3d::UnitX(), Vector3d(0, -3, 1));
  p.segments.push_back(m);
  og::plan::NavigationSegment sk;
  sk.name = "skull";
  p.segments.push_back(sk);
  const Vector3d pts[] = {{126, -206, 0}, {102, -171, 3}, {151, -172, 3}};
  const char* names[] = {"U1", "U6-R", "U6-L"};
  for (int i = 0; i < 3; ++i) p.points.push_back({names[i], "maxilla", pts[i], m.T_plan_init * pts[i]});
  p.points.push_back({"N", "skull", Vector3d(122, -201, 72), Vector3d(122, -201, 72)});
  return p;
}

using og::test::sample_at;

// A registration result in the tracker frame (probed fiducials), as a file would give it.
og::nav::RegistrationResult registration(const Isometry3d& T_ct_tracker, std::optional<double> fre_mm = std::nullopt) {
  og::nav::RegistrationResult r;
  r.T_ct_tracker = T_ct_tracker;
  r.fre_rms_mm = fre_mm;
  if (fre_mm) r.residuals.push_back({"F1", 0.2, true});
  return r;
}

// Polls the controller until `done` or 5 s pass.
template <class F>
bool wait_for(og::app::NavController& nav, F done) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (std::chrono::steady_clock::now() < deadline) {
    nav.update();
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

const Isometry3d kTctTracker = pose(1.1, Vector3d(1, 0.2, 0.1), Vector3d(130, -190, 1400));
const Isometry3d kHead = pose(0.2, Vector3d::UnitY(), Vector3d(-60, 40, -1400));
const Isometry3d kMaxR = pose(0.3, Vector3d::UnitX(), Vector3d(10, -20, -1450));
const Isometry3d kMaxPi = pose(0.45, Vector3d(1, 0, 0.3), Vector3d(15, -25, -1440));


// ---- Tool models: the generator of assets/tools/*.glb (OG_REFRESH_TOOL_MODELS=1 rewrites them) ----
// Tool frame = the tracker's tool frame (the .rom's), mm. Marker spheres: NDI passive spheres,
// 11.5 mm across. Probe: markers in the z = 0 plane, the shaft to the tip at (0, 0, -160).

void add_part(og::Mesh& m, const og::Mesh& part) {
  const auto base = uint32_t(m.positions_mm.size());
  m.positions_mm.insert(m.positions_mm.end(), part.positions_mm.begin(), part.positions_mm.end());
  m.normals.insert(m.normals.end(), part.normals.begin(), part.normals.end());
  for (const auto& t : part.triangles) m.triangles.push_back({base + t[0], base + t[1], base + t[2]});
}

og::Mesh sphere(const Eigen::Vector3f& c, float r, int lat = 10, int lon = 16) {
  og::Mesh m;
  for (int i = 0; i <= lat; ++i)
    for (int j = 0; j < lon; ++j) {
      const float th = float(M_PI) * float(i) / float(lat), ph = 2.0f * float(M_PI) * float(j) / float(lon);
      const Eigen::Vector3f n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      m.positions_mm.push_back(c + r * n);
      m.normals.push_back(n);
    }
  auto id = [lon](int i, int j) { return uint32_t(i * lon + (j % lon)); };
  for (int i = 0; i < lat; ++i)
    for (int j = 0; j < lon; ++j) {
      if (i > 0) m.triangles.push_back({id(i, j), id(i + 1, j), id(i, j + 1)});
      if (i + 1 < lat) m.triangles.push_back({id(i, j + 1), id(i + 1, j), id(i + 1, j + 1)});
    }
  return m;
}

// A closed cylinder from a to b.
og::Mesh cylinder(const Eigen::Vector3f& a, const Eigen::Vector3f& b, float r, int seg = 12) {
  og::Mesh m;
  const Eigen::Vector3f ax = (b - a).normalized();
  const Eigen::Vector3f u = ax.unitOrthogonal(), v = ax.cross(u);
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < seg; ++j) {
      const float ph = 2.0f * float(M_PI) * float(j) / float(seg);
      const Eigen::Vector3f n = std::cos(ph) * u + std::sin(ph) * v;
      m.positions_mm.push_back((k ? b : a) + r * n);
      m.normals.push_back(n);
    }
  for (int j = 0; j < seg; ++j) {
    const uint32_t a0 = uint32_t(j), a1 = uint32_t((j + 1) % seg), b0 = uint32_t(seg + j), b1 = uint32_t(seg + (j + 1) % seg);
    m.triangles.push_back({a0, a1, b1});
    m.triangles.push_back({a0, b1, b0});
  }
  const auto ca = uint32_t(m.positions_mm.size());
  m.positions_mm.push_back(a);
  m.normals.push_back(-ax);
  m.positions_mm.push_back(b);
  m.normals.push_back(ax);
  for (int j = 0; j < seg; ++j) {
    m.triangles.push_back({ca, uint32_t((j + 1) % seg), uint32_t(j)});
    m.triangles.push_back({ca + 1, uint32_t(seg + j), uint32_t(seg + (j + 1) % seg)});
  }
  return m;
}

og::Mesh box(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
  og::Mesh m;
  const int faces[6][4] = {{0, 2, 6, 4}, {1, 5, 7, 3}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 6, 7, 5}};
  const Eigen::Vector3f normals[6] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
  for (int f = 0; f < 6; ++f) {
    const auto base = uint32_t(m.positions_mm.size());
    for (int k = 0; k < 4; ++k) {
      const int c = faces[f][k];
      m.positions_mm.emplace_back(c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(), c & 4 ? hi.z() : lo.z());
      m.normals.push_back(normals[f]);
    }
    m.triangles.push_back({base, base + 1, base + 2});
    m.triangles.push_back({base, base + 2, base + 3});
  }
  return m;
}

// A marker frame: four spheres on arms from the origin.
void add_marker_frame(og::Mesh& m, const std::array<Eigen::Vector3f, 4>& spheres) {
  for (const auto& c : spheres) {
    add_part(m, sphere(c, 5.75f));
    if (c.norm() > 1e-3f) add_part(m, cylinder(Eigen::Vector3f::Zero(), c, 2.0f));
  }
}

og::Mesh tool_model(const std::string& name) {
  og::Mesh m;
  if (name == "probe") {
    add_marker_frame(m, {Eigen::Vector3f(0, 0, 0), {0, 50, 0}, {-25, 88, 0}, {25, 117, 0}});
    add_part(m, cylinder({0, 0, 0}, {0, 0, -150}, 3.0f));
    add_part(m, cylinder({0, 0, -150}, {0, 0, -160}, 1.0f));
  } else if (name == "head_reference") {
    add_marker_frame(m, {Eigen::Vector3f(0, 0, 0), {50, 0, 0}, {20, 45, 0}, {-30, 60, 0}});
    add_part(m, cylinder({0, 0, 0}, {0, 0, -45}, 4.0f));  // the post screwed to the skull
  } else if (name == "maxilla_marker") {
    add_marker_frame(m, {Eigen::Vector3f(0, 0, 0), {40, 0, 0}, {15, 35, 0}, {-25, 45, 0}});
    add_part(m, cylinder({0, 0, 0}, {0, -60, -20}, 3.0f));  // the arm to the splint
  } else if (name == "registration_body") {
    add_marker_frame(m, {Eigen::Vector3f(0, 0, 0), {45, 0, 0}, {20, 40, 0}, {-25, 50, 0}});
    add_part(m, box({-20, -70, -45}, {20, -40, -25}));  // the body with its fiducial divots
    for (int i = 0; i < 6; ++i) add_part(m, sphere({-15.0f + 6.0f * float(i), -40.0f, -35.0f + 4.0f * float(i % 2)}, 1.5f, 6, 8));
    add_part(m, cylinder({0, 0, 0}, {0, -40, -35}, 3.0f));
  }
  return m;
}

}  // namespace

TEST(NavigateMode, ConnectsToASimulatedTrackerAndSurvivesAnUnplug) {
  og::app::NavController nav;
  og::nav::NdiSimulatorConfig cfg;
  og::nav::SimTool head, maxilla;
  head.name = "head";
  head.handle = 0x0A;
  head.amplitude_mm = 0;
  maxilla.name = "maxilla";
  maxilla.handle = 0x0B;
  maxilla.amplitude_mm = 0;
  maxilla.center_mm = Vector3d(20, -30, -1450);
  cfg.tools = {head, maxilla};
  cfg.noise_rms_mm = 0.0;
  auto sim = og::nav::NdiSimulator::listen_tcp(cfg);
  og::app::NavState& n = nav.state();
  n.source_text = "ndi-tcp:127.0.0.1:" + std::to_string(sim->tcp_port());
  n.tool_names_text = "head, maxilla";
  nav.connect();
  ASSERT_TRUE(wait_for(nav, [&] {
    return n.guidance.source_state() == "tracking" && n.tools.size() == 2 && n.tools[0].status == og::nav::ToolStatus::Ok &&
           n.tools[1].status == og::nav::ToolStatus::Ok;
  })) << n.message << " / " << n.guidance.source_state();
  EXPECT_EQ(n.tools[0].name, "head");
  EXPECT_EQ(n.tools[1].name, "maxilla");
  EXPECT_EQ(n.guidance.role(og::nav::Role::Head), "head");
  EXPECT_EQ(n.guidance.role(og::nav::Role::Maxilla), "maxilla");
  EXPECT_TRUE(wait_for(nav, [&] { return n.tools.size() == 2 && n.tools[0].rate_hz > 0; })) << "no frame rate";

  // Registration, the plan and the two captures on live samples, each held still for the default
  // 0.5 s (the progress shows meanwhile): guidance runs.
  nav.set_plan(small_plan(), "test plan");
  nav.set_registration(registration(kTctTracker), "test");
  ASSERT_TRUE(nav.capture_registration()) << n.message;
  EXPECT_FALSE(nav.capture_maxilla()) << "the registration pose first";
  ASSERT_TRUE(wait_for(nav, [&] { return n.hold && n.hold->frames > 5; })) << n.message;
  EXPECT_DOUBLE_EQ(n.hold->window_s, 0.5);
  EXPECT_LT(n.hold->elapsed_s, 0.5);
  ASSERT_TRUE(wait_for(nav, [&] { return n.guidance.registration_pose_captured(); })) << n.message;
  EXPECT_NE(n.message.find("Registration pose captured"), std::string::npos) << n.message;
  ASSERT_TRUE(nav.capture_maxilla()) << n.message;
  ASSERT_TRUE(wait_for(nav, [&] { return n.reading.valid(); })) << n.not_tracking << " / " << n.message;
  EXPECT_TRUE(n.not_tracking.empty());
  // The maxilla has not moved since the capture: it is 0 mm from its initial position, i.e. each
  // point is |T_plan_init p - p| from its plan.
  const og::plan::NavigationPlan plan = small_plan();
  for (size_t i = 0; i < 3; ++i)
    EXPECT_NEAR(n.reading.reading->points[i].distance_mm, (plan.points[i].planned_ct_mm - plan.points[i].initial_ct_mm).norm(), 1e-3);

  // Unplug: the numbers go, a reason comes.
  sim->unplug();
  ASSERT_TRUE(wait_for(nav, [&] { return !n.reading.valid() && !n.not_tracking.empty(); }));
  EXPECT_FALSE(n.reading.reading.has_value());
  // Replug: the same source reconnects by itself and guidance resumes with the old calibration.
  sim->replug();
  ASSERT_TRUE(wait_for(nav, [&] { return n.reading.valid(); })) << n.not_tracking;
  EXPECT_TRUE(n.not_tracking.empty());
  // Disconnect: every tool forgotten, no numbers.
  nav.disconnect();
  nav.update();
  EXPECT_TRUE(n.tools.empty());
  EXPECT_FALSE(n.reading.valid());
  EXPECT_NE(n.not_tracking.find("no tracker"), std::string::npos) << n.not_tracking;
}

TEST(NavigateMode, GuidanceEqualsAnIndependentChainAndTheClosedForm) {
  og::app::NavController nav;
  og::app::NavState& n = nav.state();
  const og::plan::NavigationPlan plan = small_plan();
  nav.set_plan(plan, "test plan");
  EXPECT_EQ(n.guidance.segment(), "maxilla");
  nav.set_hold_window(0);  // one-frame captures: this test is about the numbers
  const std::int64_t t0 = 5'000'000'000;
  n.clock_override_ns = t0 + 10'000'000;
  nav.inject(sample_at("head", kHead, t0, 1));
  nav.inject(sample_at("maxilla", kMaxR, t0, 1));
  nav.update();
  EXPECT_FALSE(nav.capture_registration()) << "no registration loaded yet";
  nav.set_registration(registration(kTctTracker, 0.3), "test");
  ASSERT_TRUE(nav.capture_registration()) << n.message;
  const std::int64_t t1 = t0 + 1'000'000'000;
  nav.inject(sample_at("head", kHead, t1, 2));
  nav.inject(sample_at("maxilla", kMaxPi, t1, 2));
  n.clock_override_ns = t1 + 5'000'000;
  ASSERT_TRUE(nav.capture_maxilla()) << n.message;

  const og::nav::ChainCalibration cal = og::nav::calibrate_chain(kTctTracker, kMaxR, kHead, kHead, kMaxPi);
  const og::nav::TransformChain reference(cal, plan, "maxilla");
  const Isometry3d T_ct_head = kTctTracker * kHead, T_ct_maxPi = kTctTracker * kMaxPi;
  for (int off = 0; off < 2; ++off) {
    // The patient turns (cancels out); the maxilla is at its plan, or 2 mm along CT +x from it.
    const Isometry3d patient = pose(0.07, Vector3d(0.2, 0.1, 1), Vector3d(5, -4, 3));
    const Isometry3d T_now_init = Eigen::Translation3d(2.0 * off, 0, 0) * plan.segments[0].T_plan_init;
    const Isometry3d head_now = patient * kHead;
    const Isometry3d max_now = head_now * T_ct_head.inverse() * T_now_init * T_ct_maxPi;
    const std::int64_t t2 = t1 + 1'000'000'000 * (off + 1);
    nav.inject(sample_at("head", head_now, t2, std::uint64_t(3 + off)));
    nav.inject(sample_at("maxilla", max_now, t2, std::uint64_t(3 + off)));
    n.clock_override_ns = t2 + 12'000'000;
    nav.update();
    ASSERT_TRUE(n.reading.valid()) << n.not_tracking;
    ASSERT_TRUE(n.reading.latency_ns.has_value());
    EXPECT_EQ(*n.reading.latency_ns, 12'000'000);
    const og::nav::ChainResult ref = reference.evaluate(og::nav::pose_sample(sample_at("head", head_now, t2, 3)),
                                                        og::nav::pose_sample(sample_at("maxilla", max_now, t2, 3)), t2 + 12'000'000);
    ASSERT_TRUE(ref.valid());
    const auto& got = n.reading.reading->points;
    ASSERT_EQ(got.size(), 3u);
    for (size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].name, ref.reading->points[i].name);
      EXPECT_NEAR((got[i].delta_anat_mm - ref.reading->points[i].delta_anat_mm).norm(), 0.0, 1e-9);
      EXPECT_NEAR(got[i].distance_mm, 2.0 * off, 1e-6);
      EXPECT_NEAR((got[i].delta_anat_mm - Vector3d(-2.0 * off, 0, 0)).norm(), 0.0, 1e-6);  // x_anat = -x_ct
    }
    EXPECT_NEAR(n.reading.reading->residual.translation_mm, 2.0 * off, 1e-6);
    EXPECT_NEAR(n.reading.reading->residual.rotation_deg, 0.0, 1e-6);
  }
  // The maxilla marker missing: no numbers, a reason.
  const std::int64_t t4 = t1 + 4'000'000'000;
  nav.inject(sample_at("head", kHead, t4, 9));
  nav.inject(sample_at("maxilla", kMaxPi, t4, 9, og::nav::ToolStatus::Missing));
  n.clock_override_ns = t4 + 1'000'000;
  nav.update();
  EXPECT_FALSE(n.reading.valid());
  EXPECT_FALSE(n.not_tracking.empty());
  ASSERT_EQ(n.tools.size(), 2u);
  EXPECT_EQ(n.tools[1].status, og::nav::ToolStatus::Missing);
  // Stale: 150 ms after the last samples (limit 100 ms).
  nav.inject(sample_at("head", kHead, t4, 10));
  nav.inject(sample_at("maxilla", kMaxPi, t4, 10));
  n.clock_override_ns = t4 + 150'000'000;
  nav.update();
  EXPECT_FALSE(n.reading.valid());
  EXPECT_FALSE(n.not_tracking.empty());
  EXPECT_NE(n.tools[0].problem.find("ms old"), std::string::npos) << n.tools[0].problem;
  // Back within the limit: numbers again.
  n.clock_override_ns = t4 + 50'000'000;
  nav.update();
  EXPECT_TRUE(n.reading.valid()) << n.not_tracking;
}

TEST(NavigateMode, LoadsARegistrationFileAndReportsABadOne) {
  og::app::NavController nav;
  og::app::NavState& n = nav.state();
  og::test::TempFolder dir;
  const std::string good = (dir.path() / "reg.json").string(), bad = (dir.path() / "bad.json").string();
  {
    std::ofstream f(good);
    f << R"({"format":"orthoguide-registration","fre_rms_mm":0.42,"residuals":[{"name":"F1","residual_mm":0.3,"used":true}],)"
      << R"("T_ct_tracker":[[1,0,0,10],[0,1,0,20],[0,0,1,30],[0,0,0,1]]})";
    std::ofstream g(bad);
    g << R"({"T_ct_tracker":[[1,0,0],[0,1,0]]})";
  }
  nav.load_registration(good);
  ASSERT_TRUE(n.guidance.registration().has_value()) << n.message;
  const og::nav::RegistrationResult& r = n.guidance.registration()->result;
  ASSERT_TRUE(r.T_ct_tracker.has_value()) << n.message;
  EXPECT_EQ(r.T_ct_tracker->translation(), Vector3d(10, 20, 30));
  ASSERT_TRUE(r.fre_rms_mm.has_value());
  EXPECT_DOUBLE_EQ(*r.fre_rms_mm, 0.42);
  ASSERT_EQ(r.residuals.size(), 1u);
  EXPECT_EQ(r.residuals[0].name, "F1");
  nav.load_registration(bad);
  EXPECT_NE(n.message.find("T_ct_tracker"), std::string::npos) << n.message;
  EXPECT_NE(n.message.find("bad.json"), std::string::npos) << n.message;
}

TEST(NavigateMode, ToolModelsInAssetsAreTheGeneratedShapes) {
  const char* refresh = std::getenv("OG_REFRESH_TOOL_MODELS");
  for (const char* name : {"probe", "head_reference", "maxilla_marker", "registration_body"}) {
    const og::Mesh want = tool_model(name);
    const std::string path = std::string(OG_SOURCE_DIR) + "/assets/tools/" + name + ".glb";
    if (refresh && std::string(refresh) == "1") og::write_glb(want, path, name);
    const og::Mesh got = og::read_glb(path);
    ASSERT_EQ(got.positions_mm.size(), want.positions_mm.size()) << name;
    ASSERT_EQ(got.triangles, want.triangles) << name;
    ASSERT_EQ(got.normals.size(), want.normals.size()) << name;
    float worst = 0;
    for (size_t i = 0; i < got.positions_mm.size(); ++i) worst = std::max(worst, (got.positions_mm[i] - want.positions_mm[i]).norm());
    EXPECT_LT(worst, 1e-4f) << name << ": positions are not in mm";
  }
}

TEST(NavigateMode, GlbReaderAppliesNodeTransformsAndMetres) {
  // write_glb stores mm with a node scale of 0.001 (metres): read_glb must undo both; a cube's
  // corners are known exactly.
  og::test::TempFolder dir;
  const og::Mesh cube = og::test::unit_cube();
  og::write_glb(cube, dir.file("cube.glb"), "cube");
  const og::Mesh back = og::read_mesh(dir.file("cube.glb"));
  ASSERT_EQ(back.positions_mm.size(), cube.positions_mm.size());
  EXPECT_EQ(back.triangles, cube.triangles);
  for (size_t i = 0; i < cube.positions_mm.size(); ++i)
    EXPECT_LT((back.positions_mm[i] - cube.positions_mm[i]).norm(), 1e-6f);
  std::ofstream(dir.file("junk.glb")) << "not a glb";
  EXPECT_THROW(og::read_glb(dir.file("junk.glb")), og::IoError);
}

namespace {

// Six CT fiducials spread over a maxilla-sized volume (not coplanar).
const std::vector<std::pair<std::string, Vector3d>> kCtFiducials = {
    {"F1", {-30, -60, -20}}, {"F2", {30, -60, -20}}, {"F3", {-35, -20, -35}},
    {"F4", {35, -20, -35}},  {"F5", {0, -75, -5}},   {"F6", {0, -10, -50}}};

void write_ct_csv(const std::string& path) {
  std::ofstream f(path);
  f << "name,x,y,z\n";
  for (const auto& [name, p] : kCtFiducials) f << name << "," << p.x() << "," << p.y() << "," << p.z() << "\n";
}

}  // namespace

TEST(NavigateMode, RegistersTheBodyToTheCtWithoutProbing) {
  og::app::NavController nav;
  og::app::NavState& n = nav.state();
  og::test::TempFolder dir;
  const std::string ct = dir.file("ct.csv"), body_path = dir.file("body.json");
  write_ct_csv(ct);
  // The body's fiducials are the CT ones seen from the marker: p_marker = T_ct_maxR^-1 p_ct, given
  // in a different order (pairing is by name), F4 0.3 mm off along x.
  const Isometry3d T_ct_maxR = pose(0.9, Vector3d(0.3, -1, 0.4), Vector3d(12, -140, 35));
  og::nav::RegistrationBody body;
  body.marker_tool = "regbody-7";
  body.probe_tool = "probe";
  for (size_t k = kCtFiducials.size(); k-- > 0;) {
    og::nav::BodyFiducial f;
    f.name = kCtFiducials[k].first;
    f.p_marker_mm = T_ct_maxR.inverse() * kCtFiducials[k].second;
    f.frames = 20;
    body.fiducials.push_back(f);
  }
  og::nav::write_registration_body(body_path, body);
  nav.register_body(body_path, ct);
  ASSERT_EQ(n.message.rfind("Registration made", 0), 0u) << n.message;
  const auto reg = [&]() -> const og::nav::RegistrationResult& { return n.guidance.registration()->result; };
  ASSERT_TRUE(reg().T_ct_maxR.has_value());
  EXPECT_FALSE(reg().T_ct_tracker.has_value());
  EXPECT_LT((reg().T_ct_maxR->matrix() - T_ct_maxR.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  ASSERT_TRUE(reg().fre_rms_mm.has_value());
  EXPECT_LT(*reg().fre_rms_mm, 1e-9);
  ASSERT_EQ(reg().residuals.size(), 6u);
  EXPECT_EQ(reg().residuals[0].name, "F1");  // the CT file's order
  EXPECT_EQ(n.guidance.role(og::nav::Role::RegistrationBody), "regbody-7");
  EXPECT_EQ(n.guidance.registration()->predicted_tre_mm.size(), 0u) << "no plan, no points to predict at";

  // One fiducial displaced by 0.3 mm: FRE > 0, that residual the largest.
  body.fiducials[2].p_marker_mm += T_ct_maxR.inverse().linear() * Vector3d(0.3, 0, 0);  // F4
  og::nav::write_registration_body(body_path, body);
  nav.register_body(body_path, ct);
  ASSERT_EQ(n.message.rfind("Registration made", 0), 0u) << n.message;
  ASSERT_TRUE(reg().fre_rms_mm.has_value());
  EXPECT_GT(*reg().fre_rms_mm, 0.05);
  size_t worst = 0;
  for (size_t i = 0; i < reg().residuals.size(); ++i)
    if (reg().residuals[i].residual_mm > reg().residuals[worst].residual_mm) worst = i;
  EXPECT_EQ(reg().residuals[worst].name, "F4");

  // A CT fiducial the body does not have: refused, the message names it and the file.
  {
    std::ofstream f(ct, std::ios::app);
    f << "F9,1,2,3\n";
  }
  nav.register_body(body_path, ct);
  EXPECT_EQ(n.message.rfind("Registration not made", 0), 0u) << n.message;
  EXPECT_NE(n.message.find("F9"), std::string::npos) << n.message;
  EXPECT_NE(n.message.find("body.json"), std::string::npos) << n.message;
  nav.register_body(dir.file("none.json"), ct);
  EXPECT_EQ(n.message.rfind("Registration not made", 0), 0u) << n.message;
  EXPECT_NE(n.message.find("none.json"), std::string::npos) << n.message;
}

TEST(NavigateMode, ThePracticeScenarioRegistersWithItsBodyFileAndGuides) {
  // The practice kit in assets/scenarios (docs/navigation.md, "Practice"): tracker-sim's scenario
  // with a registration body moving with the maxilla, the body's file and the CT fiducials. The
  // window's path: connect, "Register body to CT", the two captures, guidance numbers.
  const std::string dir = std::string(OG_SOURCE_DIR) + "/assets/scenarios/";
  og::nav::ScenarioRunner sim(og::nav::read_scenario(dir + "practice-body.json"), og::nav::ScenarioTransport::NdiTcp, 0);
  sim.start();
  og::app::NavController nav;
  og::app::NavState& n = nav.state();
  n.source_text = sim.source_spec();
  n.tool_names_text = "head, maxilla, regbody";
  nav.connect();
  ASSERT_TRUE(wait_for(nav, [&] {
    return n.tools.size() == 3 && std::all_of(n.tools.begin(), n.tools.end(), [](const og::nav::ToolRow& t) { return t.status == og::nav::ToolStatus::Ok; });
  })) << n.message << " / " << n.guidance.source_state();
  EXPECT_EQ(n.guidance.role(og::nav::Role::RegistrationBody), "regbody") << "found by its name";
  using og::app::NavStep;
  auto done = [&](NavStep st) { return og::app::nav_steps_done(n)[size_t(st)]; };
  EXPECT_TRUE(done(NavStep::Tracker));
  EXPECT_EQ(og::app::suggested_nav_step(og::app::nav_steps_done(n)), NavStep::Registration);
  nav.set_plan(small_plan(), "test plan");
  nav.register_body(dir + "practice-registration-body.json", dir + "practice-ct-fiducials.csv");
  ASSERT_EQ(n.message.rfind("Registration made", 0), 0u) << n.message;
  const auto& reg = n.guidance.registration()->result;
  ASSERT_TRUE(reg.fre_rms_mm.has_value());
  EXPECT_LT(*reg.fre_rms_mm, 0.1) << "the CT fiducials are given to 0.1 mm";
  EXPECT_TRUE(done(NavStep::Registration));
  EXPECT_EQ(og::app::suggested_nav_step(og::app::nav_steps_done(n)), NavStep::Capture);
  ASSERT_TRUE(nav.capture_registration()) << n.message;
  ASSERT_TRUE(wait_for(nav, [&] { return n.guidance.registration_pose_captured(); })) << n.message;
  ASSERT_TRUE(nav.capture_maxilla()) << n.message;
  ASSERT_TRUE(wait_for(nav, [&] { return n.reading.valid(); })) << n.not_tracking << " / " << n.message;
  EXPECT_TRUE(done(NavStep::Capture));
  EXPECT_TRUE(done(NavStep::Guide));
  nav.apply(og::app::nav_action::SetStep{NavStep::Guide}, nullptr);
  EXPECT_EQ(n.step, NavStep::Guide);
  for (int i = 0; i < og::app::kNavStepCount; ++i) EXPECT_STRNE(og::app::nav_step_name(NavStep(i)), "");
  // Just captured, the maxilla is where it was: each point is about |T_plan_init p - p| from its
  // plan (0.1 mm marker jitter, averaged).
  const og::plan::NavigationPlan plan = small_plan();
  for (size_t i = 0; i < 3; ++i)
    EXPECT_NEAR(n.reading.reading->points[i].distance_mm, (plan.points[i].planned_ct_mm - plan.points[i].initial_ct_mm).norm(), 0.5);

  // Another case opened: its plan, registration and captures go; the tracker and roles stay.
  nav.forget_case();
  nav.update();
  EXPECT_FALSE(n.guidance.plan().has_value());
  EXPECT_FALSE(n.guidance.registration().has_value());
  EXPECT_FALSE(n.guidance.registration_pose_captured());
  EXPECT_FALSE(n.reading.valid());
  EXPECT_TRUE(n.plan_from.empty());
  EXPECT_NE(n.message.find("Another case"), std::string::npos) << n.message;
  EXPECT_NE(n.guidance.source(), nullptr);
  EXPECT_EQ(n.guidance.role(og::nav::Role::RegistrationBody), "regbody");
  EXPECT_TRUE(done(NavStep::Tracker));
  EXPECT_FALSE(done(NavStep::Registration));
}

TEST(NavigateMode, ThePracticeProbeRestsInEachDivotInTurnForProbeCollection) {
  // assets/scenarios/practice-probe.json: the practice kit with a probe that rests 4 s in each of
  // the body's divots in turn, F1 to F6 (docs/navigation.md, "Practice"); here at twice the
  // speed (the motion is in device frames: 2 s rests). Each fiducial is recorded while the probe rests in its
  // divot; the points, taken in the body marker's frame, are the body file's (an independent
  // reference: what `orthoguide regbody` measured), and the registration is accepted.
  const std::string dir = std::string(OG_SOURCE_DIR) + "/assets/scenarios/";
  og::nav::Scenario scenario = og::nav::read_scenario(dir + "practice-probe.json");
  constexpr double kSpeedUp = 2;
  scenario.frame_rate_hz *= kSpeedUp;
  const og::nav::SimTour tour = std::find_if(scenario.tools.begin(), scenario.tools.end(), [](const auto& t) { return t.name == "probe"; })->tour;
  ASSERT_EQ(tour.stops_mm.size(), 6u);
  og::nav::ScenarioRunner sim(scenario, og::nav::ScenarioTransport::NdiTcp, 0);
  sim.start();
  og::app::NavController nav;
  og::app::NavState& n = nav.state();
  n.source_text = sim.source_spec();
  n.tool_names_text = "head, maxilla, regbody, probe";
  nav.connect();
  ASSERT_TRUE(wait_for(nav, [&] {
    return n.tools.size() == 4 && std::all_of(n.tools.begin(), n.tools.end(), [](const og::nav::ToolRow& t) { return t.status == og::nav::ToolStatus::Ok; });
  })) << n.message;
  nav.set_plan(small_plan(), "test plan");
  n.tip_path = dir + "practice-probe-tip.json";
  n.ct_fiducials_path = dir + "practice-ct-fiducials.csv";
  nav.collect_start();
  ASSERT_EQ(n.message.rfind("Collecting", 0), 0u) << n.message;
  const og::nav::ProbeCollection& c = *n.guidance.collection();
  EXPECT_EQ(c.reference_tool, "regbody");
  const og::nav::RegistrationBody body = og::nav::read_registration_body(dir + "practice-registration-body.json");
  const std::uint64_t leg = tour.travel_frames + tour.rest_frames;
  for (size_t i = 0; i < 6; ++i) {
    // Wait for the probe to rest in divot i (the next round's, if this one's rest has begun).
    const std::uint64_t now = sim.ndi()->frame_number();
    std::uint64_t round = now > tour.start_frame ? (now - tour.start_frame) / (6 * leg) : 0;
    if (now > tour.start_frame + round * 6 * leg + i * leg + tour.travel_frames) ++round;
    const std::uint64_t rest = tour.start_frame + round * 6 * leg + i * leg + tour.travel_frames + 4;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (sim.ndi()->frame_number() < rest && std::chrono::steady_clock::now() < deadline) {
      nav.update();
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    ASSERT_TRUE(nav.collect_record()) << n.message;
    ASSERT_TRUE(wait_for(nav, [&] { return !n.guidance.hold(); })) << n.message;
    ASSERT_TRUE(c.p_mm[i].has_value()) << c.ct[i].name << ": " << n.message;
    const auto f = std::find_if(body.fiducials.begin(), body.fiducials.end(), [&](const auto& b) { return b.name == c.ct[i].name; });
    ASSERT_NE(f, body.fiducials.end());
    EXPECT_LT((*c.p_mm[i] - f->p_marker_mm).norm(), 0.3) << c.ct[i].name << " recorded " << c.p_mm[i]->transpose();
  }
  ASSERT_TRUE(c.fit.has_value()) << c.fit_problem;
  EXPECT_LT(c.fit->fit.fre_rms_mm, 0.3);
  ASSERT_TRUE(nav.collect_accept()) << n.message;
  ASSERT_TRUE(n.guidance.registration()->result.T_ct_maxR.has_value());
}

TEST(NavigateMode, LoadsWhatOrthoguideRegisterWrites) {
  og::app::NavController nav;
  og::app::NavState& n = nav.state();
  const std::string ct = og::test::cli_tmp("navreg", "ct.csv"), trk = og::test::cli_tmp("navreg", "trk.csv"),
                    out = og::test::cli_tmp("navreg", "reg.json");
  write_ct_csv(ct);
  const Isometry3d T_ct_tracker = pose(-0.4, Vector3d(1, 1, 0.2), Vector3d(100, 50, -1200));
  {
    std::ofstream f(trk);
    f.precision(17);
    for (const auto& [name, p] : kCtFiducials) {
      const Vector3d q = T_ct_tracker.inverse() * p;
      f << name << "," << q.x() << "," << q.y() << "," << q.z() << "\n";
    }
  }
  const og::test::CliResult r = og::test::run_cli("register --ct " + ct + " --tracker " + trk + " --exclude F6 --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  nav.load_registration(out);
  ASSERT_TRUE(n.guidance.registration().has_value()) << n.message;
  const og::nav::RegistrationResult& reg = n.guidance.registration()->result;
  ASSERT_TRUE(reg.T_ct_tracker.has_value()) << n.message;
  EXPECT_LT((reg.T_ct_tracker->matrix() - T_ct_tracker.matrix()).cwiseAbs().maxCoeff(), 1e-6);
  ASSERT_TRUE(reg.fre_rms_mm.has_value());
  EXPECT_LT(*reg.fre_rms_mm, 1e-6);
  ASSERT_EQ(reg.residuals.size(), 6u);
  EXPECT_EQ(reg.residuals[5].name, "F6");
  EXPECT_FALSE(reg.residuals[5].used);
}

TEST(NavigateMode, SettingsPathFollowsXdgThenHome) {
  EXPECT_EQ(og::app::default_nav_settings_path("/x/cfg", "/home/u"), "/x/cfg/orthoguide/navigate.json");
  EXPECT_EQ(og::app::default_nav_settings_path("", "/home/u"), "/home/u/.config/orthoguide/navigate.json");
  EXPECT_EQ(og::app::default_nav_settings_path(nullptr, "/home/u"), "/home/u/.config/orthoguide/navigate.json");
  EXPECT_EQ(og::app::default_nav_settings_path(nullptr, nullptr), "");
}

TEST(NavigateMode, RemembersTheTypedSourceAndIgnoresABadSettingsFile) {
  og::test::TempFolder dir;
  const std::string path = dir.file("cfg/orthoguide/navigate.json");
  {
    og::app::NavController nav;
    og::app::NavState& n = nav.state();
    nav.use_settings(path);  // absent: fine, defaults stay
    EXPECT_EQ(n.source_text, og::app::NavState{}.source_text);
    n.source_text = "ndi-tcp:127.0.0.1:1";  // parses; nothing listens there
    n.tool_names_text = "skull,splint";
    nav.connect();
    nav.disconnect();
  }
  const auto j = nlohmann::json::parse(og::test::read_bytes(path));
  EXPECT_EQ(j["source"], "ndi-tcp:127.0.0.1:1");
  EXPECT_EQ(j["tools"], "skull,splint");
  {
    og::app::NavController nav;
    nav.use_settings(path);
    EXPECT_EQ(nav.state().source_text, "ndi-tcp:127.0.0.1:1");
    EXPECT_EQ(nav.state().tool_names_text, "skull,splint");
  }
  // A text that does not parse is not remembered.
  {
    og::app::NavController nav;
    nav.use_settings(path);
    nav.state().source_text = "bogus:thing";
    nav.connect();
    EXPECT_EQ(nlohmann::json::parse(og::test::read_bytes(path))["source"], "ndi-tcp:127.0.0.1:1");
  }
  for (const char* bad : {"{not json", R"({"source": 3})", "[1]"}) {
    std::ofstream(path) << bad;
    og::app::NavController nav;
    nav.use_settings(path);
    EXPECT_EQ(nav.state().source_text, og::app::NavState{}.source_text) << bad;
    EXPECT_NE(nav.state().message.find("navigate.json"), std::string::npos) << nav.state().message;
  }
  // No settings path (tests, snapshots): nothing is written anywhere.
  og::app::NavController nav;
  nav.state().source_text = "ndi-tcp:127.0.0.1:2";
  nav.connect();
  nav.disconnect();
  EXPECT_TRUE(nav.state().settings_path.empty());
}

TEST(NavigateMode, UsbRefreshNeverThrows) {
  og::app::NavController nav;
  EXPECT_NO_THROW(nav.refresh_usb());
  const og::app::NavState& n = nav.state();
  EXPECT_TRUE(n.usb_listed);
  EXPECT_TRUE(!n.usb_devices.empty() || !n.usb_message.empty());
}

TEST(NavigateMode, RecordsTheSessionWhenGuidanceStartsAndTrackReplaysIt) {
  og::app::NavController nav;
  og::app::NavState& n = nav.state();
  const std::string root = og::test::cli_tmp("navrec", "sessions");
  std::filesystem::remove_all(root);
  n.record_root = root;
  nav.set_hold_window(0);
  nav.set_plan(small_plan(), "test plan");
  const std::int64_t t0 = 5'000'000'000;
  n.clock_override_ns = t0 + 10'000'000;
  nav.inject(sample_at("head", kHead, t0, 1));
  nav.inject(sample_at("maxilla", kMaxR, t0, 1));
  nav.update();
  EXPECT_TRUE(n.recording_folder.empty()) << "not before guidance";
  nav.set_registration(registration(kTctTracker, 0.3), "test");
  ASSERT_TRUE(nav.capture_registration()) << n.message;
  const std::int64_t t1 = t0 + 1'000'000'000;
  nav.inject(sample_at("head", kHead, t1, 2));
  nav.inject(sample_at("maxilla", kMaxPi, t1, 2));
  n.clock_override_ns = t1 + 5'000'000;
  ASSERT_TRUE(nav.capture_maxilla()) << n.message;
  ASSERT_FALSE(n.recording_folder.empty()) << n.message;
  const std::string folder = n.recording_folder;
  EXPECT_EQ(std::filesystem::path(folder).parent_path(), std::filesystem::path(root));
  // Live samples, a threshold edit, the maxilla lost (banner) and back.
  std::vector<og::nav::TrackerSample> live;
  for (std::uint64_t k = 0; k < 5; ++k) {
    const std::int64_t t = t1 + std::int64_t(k + 1) * 20'000'000;
    live.push_back(sample_at("head", kHead, t, 3 + k));
    live.push_back(sample_at("maxilla", kMaxPi, t, 3 + k));
    if (k == 2) live.back().status = og::nav::ToolStatus::Missing;
    for (size_t i = live.size() - 2; i < live.size(); ++i) nav.inject(live[i]);
    n.clock_override_ns = t + 5'000'000;
    if (k == 1) n.thresholds_mm[0] = 0.25f;
    nav.update();
    EXPECT_EQ(n.reading.valid(), k != 2) << k;
  }
  EXPECT_EQ(n.recorded_samples, 10u);
  nav.stop_recording();
  EXPECT_TRUE(n.recording_folder.empty());

  // The samples: what was injected after the start, bit-exact.
  const og::nav::Recording rec = og::nav::read_recording(folder + "/samples.ogrec");
  ASSERT_EQ(rec.samples.size(), live.size());
  for (size_t i = 0; i < live.size(); ++i) {
    EXPECT_EQ(rec.samples[i].name(), live[i].name());
    EXPECT_EQ(rec.samples[i].host_time_ns, live[i].host_time_ns);
    EXPECT_EQ(rec.samples[i].status, live[i].status);
    EXPECT_EQ(rec.samples[i].T_tracker_tool_matrix(), live[i].T_tracker_tool_matrix());
  }
  // The events, in order, each with the host time.
  std::ifstream ev(folder + "/events.jsonl");
  std::vector<std::string> names;
  std::vector<nlohmann::json> events;
  for (std::string line; std::getline(ev, line);) {
    events.push_back(nlohmann::json::parse(line));
    ASSERT_TRUE(events.back().contains("host_time_ns")) << line;
    names.push_back(events.back()["event"].get<std::string>());
  }
  const std::vector<std::string> want = {"recording_started", "capture_initial_maxilla", "thresholds",
                                         "banner_shown",      "banner_cleared",          "recording_stopped"};
  EXPECT_EQ(names, want);
  ASSERT_EQ(events.size(), want.size());
  EXPECT_FLOAT_EQ(events[2]["thresholds_mm"][0].get<float>(), 0.25f);
  EXPECT_FALSE(events[3]["reason"].get<std::string>().empty());
  EXPECT_EQ(events[3]["host_time_ns"].get<std::int64_t>(), t1 + 3 * 20'000'000 + 5'000'000);

  // orthoguide track reads the samples back.
  const og::test::CliResult r = og::test::run_cli("track --source replay:" + folder + "/samples.ogrec --json --fast");
  ASSERT_EQ(r.code, 0) << r.out;
  size_t lines = 0;
  std::istringstream out(r.out);
  for (std::string line; std::getline(out, line);)
    if (line.find("\"T_tracker_tool\"") != std::string::npos) ++lines;
  EXPECT_EQ(lines, live.size()) << r.out;
}

TEST(NavigateMode, RecordingNeedsAFolderAndLogsTheRegistration) {
  og::app::NavController nav;
  og::app::NavState& n = nav.state();
  EXPECT_FALSE(nav.start_recording());
  EXPECT_NE(n.message.find("no session folder"), std::string::npos) << n.message;
  og::test::TempFolder dir;
  n.record_root = dir.path().string();
  ASSERT_TRUE(nav.start_recording()) << n.message;
  og::nav::RegistrationResult body_reg;
  body_reg.T_ct_maxR = kTctTracker;
  body_reg.fre_rms_mm = 0.42;
  nav.set_registration(body_reg, "body.json + ct.csv");
  const std::string folder = n.recording_folder;
  nav.stop_recording();
  std::ifstream ev(folder + "/events.jsonl");
  std::string first, second;
  std::getline(ev, first);
  std::getline(ev, second);
  const auto j = nlohmann::json::parse(second);
  EXPECT_EQ(j["event"], "registration_accepted");
  EXPECT_EQ(j["kind"], "T_ct_maxR");
  EXPECT_DOUBLE_EQ(j["fre_rms_mm"].get<double>(), 0.42);
  // Two sessions in the same second get two folders.
  ASSERT_TRUE(nav.start_recording());
  EXPECT_NE(n.recording_folder, folder);
}

TEST(NavigateMode, CollectsFiducialsWithTheProbeRelativeToTheBody) {
  og::app::NavController nav;
  og::app::NavState& n = nav.state();
  og::test::TempFolder dir;
  n.ct_fiducials_path = dir.file("ct.csv");
  write_ct_csv(n.ct_fiducials_path);
  n.tip_path = dir.file("tip.json");
  const Vector3d tip(0.5, -0.25, -160);
  std::ofstream(n.tip_path) << R"({"format":"orthoguide-pivot","version":1,"tool":"probe","tip_probe_mm":[0.5,-0.25,-160]})";
  nav.set_plan(small_plan(), "test plan");
  n.guidance.set_role(og::nav::Role::RegistrationBody, "body");
  nav.collect_start();
  ASSERT_EQ(n.message.rfind("Collecting", 0), 0u) << n.message;
  const auto c = [&]() -> const og::nav::ProbeCollection& { return *n.guidance.collection(); };
  EXPECT_EQ(n.guidance.role(og::nav::Role::Probe), "probe");
  EXPECT_EQ(c().reference_tool, "body");
  // The body marker moves between fiducials (points are relative to it, so it must not matter);
  // the probe pivots about its tip while it is held in the divot.
  const Isometry3d T_ct_maxR = pose(0.6, Vector3d(1, -0.5, 0.2), Vector3d(-20, 130, 60));
  std::uint64_t frame = 10;
  std::int64_t t = 2'000'000'000;
  auto record = [&](size_t i, const Vector3d& error_mm) {
    n.clock_override_ns = t;
    ASSERT_TRUE(nav.collect_record()) << n.message;
    const Isometry3d T_tracker_body = pose(0.1 * double(i), Vector3d(0, 1, 1), Vector3d(10.0 * double(i), 0, -1500));
    const Vector3d p_body = T_ct_maxR.inverse() * kCtFiducials[i].second + error_mm;
    for (int k = 0; k < 40 && n.guidance.hold(); ++k, ++frame, t += 16'666'667) {
      Isometry3d T_body_probe = pose(0.3 + 0.01 * k, Vector3d(1, 0.2, 0), Vector3d::Zero());
      T_body_probe.translation() = p_body - T_body_probe.linear() * tip;
      nav.inject(sample_at("body", T_tracker_body, t, frame));
      nav.inject(sample_at("probe", T_tracker_body * T_body_probe, t, frame));
      if (k == 5) nav.inject(sample_at("probe", T_tracker_body, t, frame, og::nav::ToolStatus::Missing));  // a repeated frame: dropped
    }
    nav.update();
    EXPECT_FALSE(n.guidance.hold()) << "0.5 s at 60 Hz is 31 frames";
    ASSERT_TRUE(c().p_mm[i].has_value()) << n.message;
    EXPECT_EQ(c().frames[i], 31u);
    EXPECT_LT((*c().p_mm[i] - p_body).norm(), 1e-9);
    EXPECT_LT(c().sd_mm[i], 1e-9);
  };
  record(0, Vector3d::Zero());
  record(1, Vector3d::Zero());
  EXPECT_FALSE(c().fit.has_value()) << "no fit before 3";
  record(2, Vector3d::Zero());
  ASSERT_TRUE(c().fit.has_value());
  EXPECT_LT(c().fit->fit.fre_rms_mm, 1e-9);
  record(3, Vector3d(0, 0, 2.0));  // F4 2 mm off: the worst residual
  ASSERT_TRUE(c().fit.has_value());
  EXPECT_GT(c().fit->fit.fre_rms_mm, 0.3);
  size_t worst = 0;
  for (size_t i = 0; i < 4; ++i)
    if (*c().residual_mm(i) > *c().residual_mm(worst)) worst = i;
  EXPECT_EQ(worst, 3u);
  // TRE at the plan's points: Fitzpatrick's formula on the four used CT fiducials.
  ASSERT_EQ(c().predicted_tre_mm.size(), small_plan().points.size());
  // Exclude F4 with one touch: the fit of the other three is exact again.
  nav.collect_toggle_exclude(3);
  EXPECT_EQ(c().excluded, "F4");
  EXPECT_LT(c().fit->fit.fre_rms_mm, 1e-9);
  EXPECT_NEAR(*c().residual_mm(3), 2.0, 1e-6);  // measured with the new transform
  EXPECT_LT((c().fit->fit.T_ct_tracker.matrix() - T_ct_maxR.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  for (const auto& [name, tre] : c().predicted_tre_mm) EXPECT_LT(tre, 1e-9) << name;  // FLE estimate 0
  nav.collect_toggle_exclude(3);
  EXPECT_EQ(c().excluded, "");
  EXPECT_GT(c().fit->fit.fre_rms_mm, 0.3);
  nav.collect_toggle_exclude(3);
  // Accept: the registration is the body marker's (T_ct_maxR).
  ASSERT_TRUE(nav.collect_accept()) << n.message;
  const og::nav::RegistrationResult& reg = n.guidance.registration()->result;
  ASSERT_TRUE(reg.T_ct_maxR.has_value());
  EXPECT_FALSE(reg.T_ct_tracker.has_value());
  EXPECT_LT((reg.T_ct_maxR->matrix() - T_ct_maxR.matrix()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(reg.residuals.size(), 4u);
  EXPECT_FALSE(reg.residuals[3].used);
  EXPECT_FALSE(n.guidance.collection().has_value());

  // Redo clears; a missing tip file is reported by name.
  nav.collect_start();
  ASSERT_EQ(n.message.rfind("Collecting", 0), 0u) << n.message;
  record(0, Vector3d::Zero());
  nav.collect_redo();
  EXPECT_FALSE(c().p_mm[0].has_value());
  n.tip_path = dir.file("none.json");
  nav.collect_start();
  EXPECT_EQ(n.message.rfind("Collection not started", 0), 0u) << n.message;
  EXPECT_NE(n.message.find("none.json"), std::string::npos) << n.message;
}

TEST(NavigateMode, CollectsInTheTrackerFrameWithoutABody) {
  og::app::NavController nav;
  og::app::NavState& n = nav.state();
  og::test::TempFolder dir;
  n.ct_fiducials_path = dir.file("ct.csv");
  write_ct_csv(n.ct_fiducials_path);
  n.tip_path = dir.file("tip.json");
  std::ofstream(n.tip_path) << R"({"format":"orthoguide-pivot","version":1,"tool":"probe","tip_probe_mm":[0,0,-160]})";
  nav.set_hold_window(0.1);
  nav.collect_start();
  ASSERT_EQ(n.message.rfind("Collecting", 0), 0u) << n.message;
  EXPECT_TRUE(n.guidance.collection()->reference_tool.empty());
  std::uint64_t frame = 1;
  std::int64_t t = 1'000'000'000;
  for (size_t i = 0; i < 3; ++i) {
    n.clock_override_ns = t;
    ASSERT_TRUE(nav.collect_record()) << n.message;
    for (int k = 0; k < 20 && n.guidance.hold(); ++k, ++frame, t += 10'000'000) {
      Isometry3d T = pose(0.2, Vector3d::UnitX(), Vector3d::Zero());
      T.translation() = kTctTracker.inverse() * kCtFiducials[i].second - T.linear() * Vector3d(0, 0, -160);
      nav.inject(sample_at("probe", T, t, frame));
    }
    EXPECT_EQ(n.guidance.collection()->frames[i], 11u) << "0.1 s at 100 Hz";
  }
  ASSERT_TRUE(nav.collect_accept()) << n.message;
  ASSERT_TRUE(n.guidance.registration()->result.T_ct_tracker.has_value());
  EXPECT_LT((n.guidance.registration()->result.T_ct_tracker->matrix() - kTctTracker.matrix()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(NavigateMode, ThePanelsActionsChangeTheStateTheyName) {
  namespace a = og::app::nav_action;
  using F = a::SetText::Field;
  og::app::NavController nav;
  const og::app::NavState& n = nav.state();
  nav.apply(a::SetText{F::Source, "ndi-tcp:10.0.0.2"}, nullptr);
  nav.apply(a::SetText{F::TipPath, "tip.json"}, nullptr);
  EXPECT_EQ(n.source_text, "ndi-tcp:10.0.0.2");
  EXPECT_EQ(n.tip_path, "tip.json");
  nav.apply(a::SetThreshold{2, 3.5f}, nullptr);
  EXPECT_FLOAT_EQ(n.thresholds_mm[2], 3.5f);
  nav.apply(a::SetThreshold{7, 1.0f}, nullptr);  // no such threshold: nothing
  nav.apply(a::SetRole{og::nav::Role::Probe, "wand"}, nullptr);
  EXPECT_EQ(n.guidance.role(og::nav::Role::Probe), "wand");
  nav.apply(a::AskIntermediate{true}, nullptr);
  EXPECT_TRUE(n.confirm_intermediate);
  nav.apply(a::AskIntermediate{false}, nullptr);
  EXPECT_FALSE(n.confirm_intermediate);
  nav.apply(a::SetHoldWindow{1.0}, nullptr);
  EXPECT_EQ(n.guidance.options().hold.window_ns, 1'000'000'000);
  // No plan in Plan mode: "Use the current plan" says so; a bad source text is named.
  nav.apply(a::UseCurrentPlan{}, nullptr);
  EXPECT_NE(n.message.find("No plan in Plan mode"), std::string::npos) << n.message;
  nav.apply(a::SetText{F::Source, "bogus:x"}, nullptr);
  nav.apply(a::Connect{}, nullptr);
  EXPECT_NE(n.message.find("bogus:x"), std::string::npos) << n.message;
  // A capture before a registration is refused with the reason beside its button.
  nav.apply(a::CaptureRegistration{}, nullptr);
  EXPECT_EQ(n.hold_note.kind, og::nav::HoldKind::RegistrationPose);
  EXPECT_NE(n.hold_note.text.find("registration first"), std::string::npos) << n.hold_note.text;
  // The first update asks for the USB listing (run inline here).
  nav.update();
  EXPECT_TRUE(n.usb_listed);
  EXPECT_TRUE(!n.usb_devices.empty() || !n.usb_message.empty());
}
