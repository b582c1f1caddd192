// Navigate mode's session side: connect to a simulated NDI tracker over TCP (tools appear; unplug ->
// not tracking; replug -> tracking again without reconnecting by hand), and the guidance numbers
// after the two captures against a TransformChain built independently (calibrate_chain) and closed
// forms (maxilla at its plan -> 0 mm; 2 mm off along CT +x -> 2 mm, dx = -2 in the anatomical frame).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <thread>

#include "../engine/test_support.h"
#include "gui.h"
#include "navigation/ndi_simulator.h"
#include "navigation/transform_chain.h"
#include "planning/relocation.h"
#include "engine/mesh_io.h"
#include "session.h"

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

og::nav::TrackerSample sample(const char* tool, const Isometry3d& T, std::int64_t t_ns, std::uint64_t frame,
                              og::nav::ToolStatus status = og::nav::ToolStatus::Ok) {
  og::nav::TrackerSample s;
  s.set_tool_name(tool);
  s.set_T_tracker_tool(T.matrix());
  s.host_time_ns = t_ns;
  s.device_frame = frame;
  s.status = status;
  return s;
}

// Polls the session's navigation until `done` or 5 s pass.
template <class F>
bool wait_for(og::app::Session& session, F done) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (std::chrono::steady_clock::now() < deadline) {
    session.nav_update();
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
  og::app::HeadlessUi ui;
  og::app::Session session;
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
  og::app::NavState& n = session.state().nav;
  n.source_text = "ndi-tcp:127.0.0.1:" + std::to_string(sim->tcp_port());
  n.tool_names_text = "head, maxilla";
  session.nav_connect();
  ASSERT_TRUE(wait_for(session, [&] {
    return n.source_state == og::nav::SourceState::Tracking && n.tools.size() == 2 &&
           n.tools[0].status == og::nav::ToolStatus::Ok && n.tools[1].status == og::nav::ToolStatus::Ok;
  })) << n.message << " / " << n.source_error;
  EXPECT_EQ(n.tools[0].name, "head");
  EXPECT_EQ(n.tools[1].name, "maxilla");
  EXPECT_EQ(n.roles[og::app::NavState::kHead], "head");
  EXPECT_EQ(n.roles[og::app::NavState::kMaxilla], "maxilla");
  EXPECT_TRUE(wait_for(session, [&] { return n.tools.size() == 2 && n.tools[0].rate_hz > 0; })) << "no frame rate";

  // Registration, the plan and the two captures on live samples: guidance runs.
  session.nav_set_plan(small_plan(), "test plan");
  session.nav_set_registration(kTctTracker, std::nullopt, std::nullopt, {}, "test");
  ASSERT_TRUE(session.nav_capture_registration()) << n.message;
  ASSERT_TRUE(session.nav_capture_maxilla()) << n.message;
  ASSERT_TRUE(wait_for(session, [&] { return n.result.valid(); })) << n.not_tracking;
  EXPECT_TRUE(n.not_tracking.empty());
  // The maxilla has not moved since the capture: it is 0 mm from its initial position, i.e. each
  // point is |T_plan_init p - p| from its plan.
  const og::plan::NavigationPlan plan = small_plan();
  for (size_t i = 0; i < 3; ++i)
    EXPECT_NEAR(n.result.reading->points[i].distance_mm, (plan.points[i].planned_ct_mm - plan.points[i].initial_ct_mm).norm(), 1e-3);

  // Unplug: the numbers go, a reason comes.
  sim->unplug();
  ASSERT_TRUE(wait_for(session, [&] { return !n.result.valid() && !n.not_tracking.empty(); }));
  EXPECT_FALSE(n.result.reading.has_value());
  // Replug: the same source reconnects by itself and guidance resumes with the old calibration.
  sim->replug();
  ASSERT_TRUE(wait_for(session, [&] { return n.result.valid(); })) << n.not_tracking;
  EXPECT_TRUE(n.not_tracking.empty());
  // Disconnect: every tool forgotten, no numbers.
  session.nav_disconnect();
  session.nav_update();
  EXPECT_TRUE(n.tools.empty());
  EXPECT_FALSE(n.result.valid());
  EXPECT_NE(n.not_tracking.find("no tracker"), std::string::npos) << n.not_tracking;
}

TEST(NavigateMode, GuidanceEqualsAnIndependentChainAndTheClosedForm) {
  og::app::HeadlessUi ui;
  og::app::Session session;
  og::app::NavState& n = session.state().nav;
  const og::plan::NavigationPlan plan = small_plan();
  session.nav_set_plan(plan, "test plan");
  EXPECT_EQ(n.segment, "maxilla");
  const std::int64_t t0 = 5'000'000'000;
  n.clock_override_ns = t0 + 10'000'000;
  session.nav_inject(sample("head", kHead, t0, 1));
  session.nav_inject(sample("maxilla", kMaxR, t0, 1));
  session.nav_update();
  EXPECT_FALSE(session.nav_capture_registration()) << "no registration loaded yet";
  session.nav_set_registration(kTctTracker, std::nullopt, 0.3, {{"F1", 0.2}}, "test");
  ASSERT_TRUE(session.nav_capture_registration()) << n.message;
  const std::int64_t t1 = t0 + 1'000'000'000;
  session.nav_inject(sample("head", kHead, t1, 2));
  session.nav_inject(sample("maxilla", kMaxPi, t1, 2));
  n.clock_override_ns = t1 + 5'000'000;
  ASSERT_TRUE(session.nav_capture_maxilla()) << n.message;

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
    session.nav_inject(sample("head", head_now, t2, std::uint64_t(3 + off)));
    session.nav_inject(sample("maxilla", max_now, t2, std::uint64_t(3 + off)));
    n.clock_override_ns = t2 + 12'000'000;
    session.nav_update();
    ASSERT_TRUE(n.result.valid()) << n.not_tracking;
    ASSERT_TRUE(n.latency_ns.has_value());
    EXPECT_EQ(*n.latency_ns, 12'000'000);
    const og::nav::ChainResult ref = reference.evaluate(og::nav::pose_sample(sample("head", head_now, t2, 3)),
                                                        og::nav::pose_sample(sample("maxilla", max_now, t2, 3)), t2 + 12'000'000);
    ASSERT_TRUE(ref.valid());
    const auto& got = n.result.reading->points;
    ASSERT_EQ(got.size(), 3u);
    for (size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].name, ref.reading->points[i].name);
      EXPECT_NEAR((got[i].delta_anat_mm - ref.reading->points[i].delta_anat_mm).norm(), 0.0, 1e-9);
      EXPECT_NEAR(got[i].distance_mm, 2.0 * off, 1e-6);
      EXPECT_NEAR((got[i].delta_anat_mm - Vector3d(-2.0 * off, 0, 0)).norm(), 0.0, 1e-6);  // x_anat = -x_ct
    }
    EXPECT_NEAR(n.result.reading->residual.translation_mm, 2.0 * off, 1e-6);
    EXPECT_NEAR(n.result.reading->residual.rotation_deg, 0.0, 1e-6);
  }
  // The maxilla marker missing: no numbers, a reason.
  const std::int64_t t4 = t1 + 4'000'000'000;
  session.nav_inject(sample("head", kHead, t4, 9));
  session.nav_inject(sample("maxilla", kMaxPi, t4, 9, og::nav::ToolStatus::Missing));
  n.clock_override_ns = t4 + 1'000'000;
  session.nav_update();
  EXPECT_FALSE(n.result.valid());
  EXPECT_FALSE(n.not_tracking.empty());
  ASSERT_EQ(n.tools.size(), 2u);
  EXPECT_EQ(n.tools[1].status, og::nav::ToolStatus::Missing);
  // Stale: 150 ms after the last samples (limit 100 ms).
  session.nav_inject(sample("maxilla", kMaxPi, t4, 10));
  n.clock_override_ns = t4 + 150'000'000;
  session.nav_update();
  EXPECT_FALSE(n.result.valid());
  EXPECT_FALSE(n.not_tracking.empty());
  EXPECT_TRUE(n.tools[0].stale);
  // Back within the limit: numbers again.
  n.clock_override_ns = t4 + 50'000'000;
  session.nav_update();
  EXPECT_TRUE(n.result.valid()) << n.not_tracking;
}

TEST(NavigateMode, LoadsARegistrationFileAndReportsABadOne) {
  og::app::HeadlessUi ui;
  og::app::Session session;
  og::app::NavState& n = session.state().nav;
  og::test::TempFolder dir;
  const std::string good = (dir.path() / "reg.json").string(), bad = (dir.path() / "bad.json").string();
  {
    std::ofstream f(good);
    f << R"({"format":"orthoguide-registration","fre_rms_mm":0.42,"residuals":[{"name":"F1","residual_mm":0.3,"used":true}],)"
      << R"("T_ct_tracker":[[1,0,0,10],[0,1,0,20],[0,0,1,30],[0,0,0,1]]})";
    std::ofstream g(bad);
    g << R"({"T_ct_tracker":[[1,0,0],[0,1,0]]})";
  }
  session.nav_load_registration(good);
  ASSERT_TRUE(n.T_ct_tracker.has_value()) << n.message;
  EXPECT_EQ(n.T_ct_tracker->translation(), Vector3d(10, 20, 30));
  ASSERT_TRUE(n.fre_mm.has_value());
  EXPECT_DOUBLE_EQ(*n.fre_mm, 0.42);
  ASSERT_EQ(n.residuals_mm.size(), 1u);
  EXPECT_EQ(n.residuals_mm[0].first, "F1");
  session.nav_load_registration(bad);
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
