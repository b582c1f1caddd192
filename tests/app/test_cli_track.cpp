// orthoguide tracker-sim / track / guide end to end, as child processes. References are closed
// forms: the SimTool motion formula (navigation/sim_motion.h) evaluated here, and the planned
// marker pose p_tracker(planned) = T_tracker_head * T_ct_head^-1 * T_plan_init * p_ct.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli_test_support.h"
#include "navigation/recording.h"
#include "planning/plan_export.h"
#include "nav_controller.h"

namespace {

using nlohmann::json;
using og::test::cli_tmp;
using og::test::run_cli;

void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

/// The JSON lines of `out`: every one, or (readings_only) the readings, not the guide's event lines.
std::vector<json> json_lines(const std::string& out, bool readings_only = true) {
  std::vector<json> v;
  std::istringstream in(out);
  std::string line;
  while (std::getline(in, line))
    if (!line.empty() && line.front() == '{') {
      json j = json::parse(line);
      if (!readings_only || !j.contains("event")) v.push_back(std::move(j));
    }
  return v;
}

json rows(const Eigen::Matrix4d& m) {
  json r = json::array();
  for (int i = 0; i < 4; ++i) r.push_back({m(i, 0), m(i, 1), m(i, 2), m(i, 3)});
  return r;
}

Eigen::Matrix4d matrix(const json& r) {
  Eigen::Matrix4d m;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) m(i, j) = r[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)].get<double>();
  return m;
}

/// A running `orthoguide tracker-sim`; its first line gives the --source spec.
class Sim {
 public:
  Sim(const std::string& scenario, const std::string& transport, double seconds) {
    const std::string cmd = std::string(OG_CLI_PATH) + " tracker-sim --scenario " + scenario + " " + transport +
                            " --seconds " + std::to_string(seconds) + " 2>&1";
    pipe_ = popen(cmd.c_str(), "r");
    char buf[512] = {};
    if (pipe_ && std::fgets(buf, sizeof buf, pipe_)) first_line_ = buf;
    const auto at = first_line_.find("--source ");
    if (at != std::string::npos) spec_ = first_line_.substr(at + 9, first_line_.find(')', at) - at - 9);
  }
  ~Sim() { finish(); }
  /// Waits for the simulator to exit; its exit code.
  int finish() {
    if (!pipe_) return code_;
    const int status = pclose(pipe_);
    pipe_ = nullptr;
    code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128;
    return code_;
  }
  const std::string& spec() const { return spec_; }
  const std::string& first_line() const { return first_line_; }

 private:
  FILE* pipe_ = nullptr;
  std::string first_line_, spec_;
  int code_ = -1;
};

// The tools of the track test: a head marker and a maxilla marker at about 1.5 m.
const Eigen::Vector3d kHeadC(20, -35, -1500), kMaxC(35, -95, -1470);
const Eigen::Quaterniond kHeadQ(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitX()));
const Eigen::Quaterniond kMaxQ(Eigen::AngleAxisd(0.8, Eigen::Vector3d::UnitX()));

json tool_json(const std::string& name, int handle, const Eigen::Vector3d& c, const Eigen::Quaterniond& q,
               double amplitude_mm, double rot_deg) {
  return {{"name", name}, {"handle", handle}, {"center_mm", {c.x(), c.y(), c.z()}}, {"amplitude_mm", amplitude_mm},
          {"axis", {0, 1, 0}}, {"period_frames", 120}, {"q_tracker_tool", {q.w(), q.x(), q.y(), q.z()}},
          {"rotation_amplitude_deg", rot_deg}, {"rotation_axis", {0, 0, 1}}};
}

// SimTool's noise-free pose, written out from the formula in sim_motion.h (no move).
Eigen::Isometry3d expected_pose(const Eigen::Vector3d& c, const Eigen::Quaterniond& q, double amplitude_mm, double rot_deg,
                                double frame) {
  const double s = std::sin(2 * M_PI * frame / 120.0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(rot_deg * s * M_PI / 180, Eigen::Vector3d::UnitZ()) * q).toRotationMatrix();
  T.translation() = c + amplitude_mm * s * Eigen::Vector3d::UnitY();
  return T;
}

TEST(CliTrack, SimulatorToTrackJsonThenRecordAndReplayBitExact) {
  json sc = {{"format", "orthoguide-tracker-scenario"}, {"version", 1}, {"protocol", "ndi"}, {"frame_rate_hz", 60},
             {"noise_rms_mm", 0.25}, {"seed", 3},
             {"tools", {tool_json("head", 10, kHeadC, kHeadQ, 2.0, 1.0), tool_json("maxilla", 11, kMaxC, kMaxQ, 3.0, 2.0)}}};
  const std::string scenario = cli_tmp("cli_track", "track.json");
  write_text(scenario, sc.dump());
  const std::string rec = cli_tmp("cli_track", "rec.jsonl");
  std::remove(rec.c_str());
  og::test::CliResult r;
  {
    Sim sim(scenario, "--ndi-tcp 0", 4.0);
    ASSERT_NE(sim.spec().find("ndi-tcp:127.0.0.1:"), std::string::npos) << sim.first_line();
    r = run_cli("track --source " + sim.spec() + " --tool head --tool maxilla --frames 120 --json --record " + rec);
    EXPECT_EQ(sim.finish(), 0);
  }
  ASSERT_EQ(r.code, 0) << r.out;
  const auto lines = json_lines(r.out);
  ASSERT_EQ(lines.size(), 120u);
  double sum_sq = 0;
  for (const json& l : lines) {
    const std::string tool = l["tool"];
    ASSERT_TRUE(tool == "head" || tool == "maxilla") << l.dump();
    EXPECT_EQ(l["status"], "ok");
    const double f = l["device_frame"].get<double>();
    EXPECT_NEAR(l["device_time_s"].get<double>(), f / 60.0, 1e-6);
    EXPECT_GT(l["host_time_ns"].get<std::int64_t>(), 0);
    const Eigen::Isometry3d want = tool == "head" ? expected_pose(kHeadC, kHeadQ, 2.0, 1.0, f) : expected_pose(kMaxC, kMaxQ, 3.0, 2.0, f);
    const Eigen::Matrix4d got = matrix(l["T_tracker_tool"]);
    EXPECT_LT((got.topLeftCorner<3, 3>() - want.linear()).norm(), 1e-5) << l.dump();  // noise is translation only
    const double e = (got.topRightCorner<3, 1>() - want.translation()).norm();
    EXPECT_LT(e, 1.5) << l.dump();  // 6 sigma per axis of 0.25 mm 3-D RMS noise
    sum_sq += e * e;
  }
  const double rms = std::sqrt(sum_sq / static_cast<double>(lines.size()));
  EXPECT_GT(rms, 0.15);
  EXPECT_LT(rms, 0.35);

  // Replay the recording: the same poses, frames and device times, bit for bit.
  const auto replayed = run_cli("track --source replay:" + rec + " --json --fast");
  ASSERT_EQ(replayed.code, 0) << replayed.out;
  const auto again = json_lines(replayed.out);
  ASSERT_EQ(again.size(), lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    EXPECT_EQ(again[i]["tool"], lines[i]["tool"]);
    EXPECT_EQ(again[i]["device_frame"], lines[i]["device_frame"]);
    EXPECT_EQ(again[i]["device_time_s"].get<double>(), lines[i]["device_time_s"].get<double>());
    const Eigen::Matrix4d a = matrix(again[i]["T_tracker_tool"]), b = matrix(lines[i]["T_tracker_tool"]);
    for (int k = 0; k < 16; ++k) EXPECT_EQ(a.data()[k], b.data()[k]) << i;
  }
  // Text mode reads as a table.
  const auto text = run_cli("track --source replay:" + rec + " --fast --frames 2");
  EXPECT_EQ(text.code, 0);
  EXPECT_NE(text.out.find("head             ok"), std::string::npos) << text.out;
}

// ---- guide ----------------------------------------------------------------------------------------

struct GuideCase {
  std::string plan, reg, cal;
  Eigen::Isometry3d T_ct_tracker, T_plan_init, T_tracker_head, T_tracker_maxPi, T_tracker_target;
  og::plan::NavigationPlan nav;
};

GuideCase make_guide_case(const std::string& folder) {
  GuideCase g;
  g.T_ct_tracker = Eigen::Isometry3d::Identity();
  g.T_ct_tracker.linear() = Eigen::AngleAxisd(2.5, Eigen::Vector3d(0.2, 1, 0.1).normalized()).toRotationMatrix();
  g.T_ct_tracker.translation() = Eigen::Vector3d(40, 1450, 300);
  g.T_plan_init = Eigen::Isometry3d::Identity();
  g.T_plan_init.linear() = Eigen::AngleAxisd(4.0 * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
  g.T_plan_init.translation() = Eigen::Vector3d(1.0, -5.0, 3.0);
  g.T_tracker_head = Eigen::Isometry3d::Identity();
  g.T_tracker_head.linear() = kHeadQ.toRotationMatrix();
  g.T_tracker_head.translation() = kHeadC;
  g.T_tracker_maxPi = Eigen::Isometry3d::Identity();
  g.T_tracker_maxPi.linear() = kMaxQ.toRotationMatrix();
  g.T_tracker_maxPi.translation() = kMaxC;
  // Static head: T_ct_head = T_ct_tracker * T_tracker_head, so the planned marker pose is
  // T_tracker_head * T_ct_head^-1 * T_plan_init * T_ct_head * T_tracker_head^-1 * T_tracker_maxPi.
  const Eigen::Isometry3d T_ct_head = g.T_ct_tracker * g.T_tracker_head;
  g.T_tracker_target = g.T_tracker_head * T_ct_head.inverse() * g.T_plan_init * T_ct_head * g.T_tracker_head.inverse() *
                       g.T_tracker_maxPi;
  og::plan::NavigationSegment seg;
  seg.name = "maxilla";
  seg.T_plan_init = g.T_plan_init;
  g.nav.frame.T_anat_ct = Eigen::Isometry3d::Identity();
  g.nav.frame.T_anat_ct.linear() = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  g.nav.segments = {seg};
  // Landmarks near the marker, in CT coordinates (where the maxilla is in the CT).
  const Eigen::Vector3d base = (g.T_ct_tracker * g.T_tracker_maxPi).translation();
  const char* names[] = {"ANS", "A", "U1", "U6R"};
  const Eigen::Vector3d offs[] = {{0, -20, 10}, {0, -15, -5}, {0, -25, -25}, {-25, 5, -25}};
  for (int i = 0; i < 4; ++i) {
    og::plan::PointOfInterest p;
    p.name = names[i];
    p.segment = "maxilla";
    p.initial_ct_mm = base + offs[i];
    p.planned_ct_mm = g.T_plan_init * p.initial_ct_mm;
    g.nav.points.push_back(p);
  }
  g.plan = cli_tmp(folder, "navigation-plan.json");
  write_text(g.plan, og::plan::format_navigation_plan(g.nav));
  g.reg = cli_tmp(folder, "reg.json");
  write_text(g.reg, json{{"T_ct_tracker", rows(g.T_ct_tracker.matrix())}, {"fre_mm", 0.2}}.dump());
  // The exact calibration (noise-free poses).
  const Eigen::Isometry3d T_ct_maxR = g.T_ct_tracker * g.T_tracker_maxPi;
  g.cal = cli_tmp(folder, "exact-cal.json");
  write_text(g.cal, json{{"format", "orthoguide-chain-calibration"}, {"version", 1}, {"T_ct_maxR", rows(T_ct_maxR.matrix())},
                         {"T_maxR_head", rows((g.T_tracker_maxPi.inverse() * g.T_tracker_head).matrix())},
                         {"T_head_maxPi", rows((g.T_tracker_head.inverse() * g.T_tracker_maxPi).matrix())}}
                        .dump());
  return g;
}

std::string glide_scenario(const GuideCase& g, const std::string& folder, const std::string& protocol, double noise,
                           const json& events) {
  json maxilla = tool_json("maxilla", 11, kMaxC, kMaxQ, 0, 0);
  maxilla["move"] = true;
  maxilla["move_start_frame"] = 60;
  maxilla["move_frames"] = 60;
  maxilla["T_tracker_target"] = rows(g.T_tracker_target.matrix());
  json sc = {{"format", "orthoguide-tracker-scenario"}, {"version", 1}, {"protocol", protocol}, {"frame_rate_hz", 60},
             {"noise_rms_mm", noise}, {"seed", 9}, {"tools", {tool_json("head", 10, kHeadC, kHeadQ, 0, 0), maxilla}},
             {"events", events}};
  const std::string path = cli_tmp(folder, protocol + "-glide.json");
  write_text(path, sc.dump());
  return path;
}

std::vector<json> valid_lines(const std::vector<json>& lines) {
  std::vector<json> v;
  for (const json& l : lines)
    if (l["valid"].get<bool>()) v.push_back(l);
  return v;
}

TEST(CliGuide, GlideToThePlanEndsWithinHalfAMillimetre) {
  const GuideCase g = make_guide_case("cli_guide");
  // Noise-free: the calibration captured from the stream is exact, the end is exact.
  {
    const std::string sc = glide_scenario(g, "cli_guide", "ndi", 0.0, json::array());
    const std::string saved = cli_tmp("cli_guide", "saved-cal.json");
    Sim sim(sc, "--ndi-tcp 0", 3.5);
    const auto r = run_cli("guide --plan " + g.plan + " --registration " + g.reg + " --source " + sim.spec() +
                           " --head head --maxilla maxilla --seconds 3 --save-calibration " + saved + " --json");
    ASSERT_EQ(r.code, 0) << r.out;
    const auto v = valid_lines(json_lines(r.out));
    ASSERT_GT(v.size(), 60u) << r.out.substr(0, 2000);
    // Before the glide: the whole planned move remains.
    for (std::size_t i = 0; i < 4; ++i) {
      const auto& p = g.nav.points[i];
      EXPECT_NEAR(v.front()["points"][i]["distance_mm"].get<double>(), (p.planned_ct_mm - p.initial_ct_mm).norm(), 0.01);
      EXPECT_EQ(v.front()["points"][i]["name"], p.name);
    }
    for (std::size_t k = v.size() - 10; k < v.size(); ++k) {
      for (const auto& p : v[k]["points"]) EXPECT_LT(p["distance_mm"].get<double>(), 0.01) << v[k].dump();
      EXPECT_LT(v[k]["residual"]["translation_mm"].get<double>(), 0.01);
      EXPECT_LT(v[k]["residual"]["rotation_deg"].get<double>(), 0.01);
      EXPECT_GE(v[k]["latency_ms"].get<double>(), 0.0);
    }
    const json cal = json::parse(read_text(saved));
    EXPECT_EQ(cal["format"], "orthoguide-chain-calibration");
  }
  // 0.25 mm noise with the exact calibration: the mean of the last lines is within 0.5 mm.
  {
    const std::string sc = glide_scenario(g, "cli_guide", "ndi", 0.25, json::array());
    Sim sim(sc, "--ndi-tcp 0", 3.5);
    const auto r = run_cli("guide --plan " + g.plan + " --calibration " + g.cal + " --source " + sim.spec() +
                           " --head head --maxilla maxilla --seconds 3 --json");
    ASSERT_EQ(r.code, 0) << r.out;
    const auto v = valid_lines(json_lines(r.out));
    ASSERT_GT(v.size(), 60u);
    for (std::size_t i = 0; i < 4; ++i) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (std::size_t k = v.size() - 30; k < v.size(); ++k) {
        const json& p = v[k]["points"][i];
        mean += Eigen::Vector3d(p["dx_mm"], p["dy_mm"], p["dz_mm"]) / 30.0;
        EXPECT_LT(p["distance_mm"].get<double>(), 1.5);
      }
      EXPECT_LT(mean.norm(), 0.5) << g.nav.points[i].name;
    }
  }
}

TEST(CliGuide, InitAfterSecondsAndMarkerFrameRegistration) {
  const GuideCase g = make_guide_case("cli_guide_init");
  const std::string sc = glide_scenario(g, "cli_guide_init", "ndi", 0.0, json::array());
  // The registration already in the marker frame (a registration body): T_ct_maxR.
  const std::string reg = cli_tmp("cli_guide_init", "reg-maxR.json");
  write_text(reg, json{{"T_ct_maxR", rows((g.T_ct_tracker * g.T_tracker_maxPi).matrix())}}.dump());
  const std::string saved = cli_tmp("cli_guide_init", "saved.json");
  Sim sim(sc, "--ndi-tcp 0", 3.5);
  // Held still 0.2 s each: the registration pose over about 0-0.2 s, the initial maxilla asked for
  // 0.3 s later and captured by 0.7 s, before the glide starts at 1 s.
  const auto r = run_cli("guide --plan " + g.plan + " --registration " + reg + " --source " + sim.spec() +
                         " --head head --maxilla maxilla --init-after-s 0.3 --average-ms 200 --save-calibration " + saved +
                         " --seconds 3 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto lines = json_lines(r.out);
  ASSERT_GT(lines.size(), 30u);
  // The splint-exchange wait: the first ~0.3 s are "calibrating" lines without numbers.
  std::size_t calibrating = 0;
  for (const json& l : lines)
    if (!l["valid"].get<bool>() && l["reason"].get<std::string>().find("intermediate splint") != std::string::npos) ++calibrating;
  EXPECT_GE(calibrating, 10u);
  const auto v = valid_lines(lines);
  ASSERT_GT(v.size(), 60u);
  for (const auto& p : v.back()["points"]) EXPECT_LT(p["distance_mm"].get<double>(), 0.01) << v.back().dump();
  // The saved calibration is the exact one (float precision of the BX records).
  const json cal = json::parse(read_text(saved));
  const Eigen::Matrix4d want = (g.T_tracker_head.inverse() * g.T_tracker_maxPi).matrix();
  EXPECT_LT((matrix(cal["T_head_maxPi"]) - want).norm(), 1e-3);
  EXPECT_LT((matrix(cal["T_maxR_head"]) - want.inverse()).norm(), 1e-3);
}

TEST(CliGuide, DropoutGivesInvalidLinesThenValidAgain) {
  const GuideCase g = make_guide_case("cli_guide_drop");
  // NDI: the maxilla reported missing for 0.5 s.
  {
    const std::string sc = glide_scenario(g, "cli_guide_drop", "ndi", 0.0,
                                          json::array({{{"at_s", 1.0}, {"event", "missing"}, {"tool", "maxilla"}, {"for_s", 0.5}}}));
    Sim sim(sc, "--ndi-tcp 0", 3.0);
    const auto r = run_cli("guide --plan " + g.plan + " --calibration " + g.cal + " --source " + sim.spec() +
                           " --head head --maxilla maxilla --seconds 2.5 --json");
    ASSERT_EQ(r.code, 0) << r.out;
    const auto lines = json_lines(r.out);
    std::size_t first_invalid = lines.size(), valid_after = 0, not_visible = 0;
    for (std::size_t i = 0; i < lines.size(); ++i) {
      if (!lines[i]["valid"].get<bool>()) {
        EXPECT_FALSE(lines[i].contains("points")) << lines[i].dump();
        EXPECT_FALSE(lines[i].contains("latency_ms"));
        if (first_invalid == lines.size() && i > 0) first_invalid = i;
        if (first_invalid < lines.size()) {
          // The dropout; or, on a machine too slow to keep up (a sanitizer build under load), a
          // sample past the staleness limit, which must not give numbers either.
          const std::string reason = lines[i]["reason"].get<std::string>();
          const bool missing = reason.find("not visible") != std::string::npos;
          not_visible += missing;
          EXPECT_TRUE(missing || reason.find(" ms old (limit 100.0 ms)") != std::string::npos) << lines[i].dump();
        }
      } else if (first_invalid < lines.size()) {
        ++valid_after;
      }
    }
    ASSERT_LT(first_invalid, lines.size()) << r.out.substr(0, 3000);
    EXPECT_GT(not_visible, 0u) << "the dropout was never reported";
    EXPECT_TRUE(lines[first_invalid - 1]["valid"].get<bool>());
    EXPECT_GT(valid_after, 20u);
  }
  // OpenIGTLink: the maxilla left out of the messages -> only the timer can report it: stale.
  {
    const std::string sc = glide_scenario(g, "cli_guide_drop", "igtl", 0.0,
                                          json::array({{{"at_s", 1.0}, {"event", "missing"}, {"tool", "maxilla"}, {"for_s", 0.5}}}));
    Sim sim(sc, "--igtl 0", 3.0);
    const auto r = run_cli("guide --plan " + g.plan + " --calibration " + g.cal + " --source " + sim.spec() +
                           " --head head --maxilla maxilla --seconds 2.5 --stale-ms 100 --json");
    ASSERT_EQ(r.code, 0) << r.out;
    const auto lines = json_lines(r.out);
    std::size_t stale = 0, valid_after = 0;
    for (const json& l : lines) {
      if (!l["valid"].get<bool>() && l["reason"].get<std::string>().find("old") != std::string::npos) ++stale;
      else if (stale > 0 && l["valid"].get<bool>()) ++valid_after;
    }
    EXPECT_GE(stale, 2u) << r.out.substr(0, 3000);
    EXPECT_GT(valid_after, 20u);
  }
}

TEST(CliTrack, BadArgumentsAreUsageErrorsNamingTheArgument) {
  const std::string sc = std::string(OG_SOURCE_DIR) + "/assets/scenarios/head-maxilla.json";
  const struct {
    std::string args;
    const char* names;
  } cases[] = {
      {"track", "--source"},
      {"track --source bogus:x", "--source: source 'bogus:x'"},
      {"track --source igtl:h:0", "port '0'"},
      {"track --source replay:x --frames 0", "--frames"},
      {"track --source replay:x --frames 2.5", "--frames"},
      {"track --source replay:x --frames 2 --seconds 1", "--frames and --seconds"},
      {"track --source replay:x --speed 2", "--speed"},
      {"track --source replay:x --tool", "--tool"},
      {"track --source replay:x --tool =a.rom", "--tool '=a.rom'"},
      {"track --source igtl:127.0.0.1 --tool probe=probe.rom", "only apply to NDI"},
      {"tracker-sim", "--scenario"},
      {"tracker-sim --scenario " + sc, "--ndi-pty, --ndi-tcp PORT, --igtl PORT"},
      {"tracker-sim --scenario " + sc + " --ndi-pty --igtl 1", "exactly one"},
      {"tracker-sim --scenario " + sc + " --ndi-tcp 70000", "--ndi-tcp"},
      {"tracker-sim --scenario " + sc + " --igtl 0", "--ndi-pty or --ndi-tcp PORT"},
      {"guide --source replay:x --head a --maxilla b", "--plan"},
      {"guide --plan p --source replay:x --maxilla b", "--head"},
      {"guide --plan p --source replay:x --head a", "--maxilla"},
      {"guide --plan p --source replay:x --head a --maxilla a", "same tool"},
      {"guide --plan p --source replay:x --head a --maxilla b", "--registration"},
      {"guide --plan p --registration r --source replay:x --head a --maxilla b --stale-ms 0", "--stale-ms"},
      {"guide --plan p --calibration c --init-after-s 1 --source replay:x --head a --maxilla b", "--init-after-s"},
  };
  for (const auto& c : cases) {
    const auto r = run_cli(c.args);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.names), std::string::npos) << c.args << "\n" << r.out;
  }
}

TEST(CliTrack, NothingConnectedIsExitOne) {
  const auto r = run_cli("track --source ndi-tcp:127.0.0.1:1 --seconds 1");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("ndi-tcp:127.0.0.1:1: no sample arrived within 1"), std::string::npos) << r.out;
  const auto rom = run_cli("track --source ndi-tcp:127.0.0.1 --tool probe=/no/such/probe.rom");
  EXPECT_EQ(rom.code, 1) << rom.out;
  EXPECT_NE(rom.out.find("/no/such/probe.rom"), std::string::npos) << rom.out;
  const auto missing = run_cli("track --source replay:/no/such/file.jsonl");
  EXPECT_EQ(missing.code, 1) << missing.out;
  EXPECT_NE(missing.out.find("/no/such/file.jsonl"), std::string::npos) << missing.out;
}

TEST(CliTrack, TrackerSimOnAPtyAndSigtermExitsCleanly) {
  const std::string sc = std::string(OG_SOURCE_DIR) + "/assets/scenarios/head-maxilla.json";
  Sim sim(sc, "--ndi-pty", 3.0);
  ASSERT_NE(sim.spec().find("ndi-serial:/dev/pts/"), std::string::npos) << sim.first_line();
  const auto r = run_cli("track --source " + sim.spec() + " --tool head --tool maxilla --frames 10 --json");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(json_lines(r.out).size(), 10u);
  // SIGTERM once it listens (so its handler is in place, however slow the machine): a clean exit 0
  // well before --seconds.
  const std::string out = cli_tmp("cli-track-sigterm", "sim.txt");
  const auto t = run_cli("tracker-sim --scenario " + sc + " --ndi-tcp 0 --seconds 30 > " + out + " 2>&1 & P=$!; " +
                         "for i in $(seq 600); do grep -q 'listening on' " + out + " && break; sleep 0.05; done; " +
                         "kill -TERM $P; wait $P; rc=$?; cat " + out + "; exit $rc");
  EXPECT_EQ(t.code, 0) << t.out;
  EXPECT_NE(t.out.find("listening on 127.0.0.1:"), std::string::npos) << t.out;
}

}  // namespace

// ---- the guide and Navigate mode: one guidance session -----------------------------------------
//
// One scripted scenario over TCP (the simulator, NDI Combined API or OpenIGTLink): the patient's
// head moves (head array and maxilla 10 mm along a sine, together), the maxilla marker drops out
// twice, the maxilla glides away from its initial pose. `orthoguide guide` captures from the stream
// and records every sample it takes; Navigate mode's controller (the Session) is then given the
// same samples, the same capture touches at the same points, the same clock: every reading, every
// invalid reason and every capture message must be the same, frame by frame. And the captures,
// made while the head moves and the marker drops out, must be the exact relative pose (a head of
// one device frame paired with a marker of another would be off by the head's move in between).

namespace {

struct TwoPaths {
  GuideCase g;
  std::string scenario, reg, rec, cal;
  Eigen::Isometry3d T_head_maxPi_true;
  og::test::CliResult guide;
};

TwoPaths run_guide_on_moving_head(const std::string& protocol) {
  TwoPaths t;
  const std::string folder = "guide_two_paths_" + protocol;
  t.g = make_guide_case(folder);
  json head = tool_json("head", 10, kHeadC, kHeadQ, 10, 0);
  json maxilla = tool_json("maxilla", 11, kMaxC, kMaxQ, 10, 0);
  maxilla["move"] = true;
  maxilla["move_start_frame"] = 108;  // 1.8 s, after both captures
  maxilla["move_frames"] = 60;
  maxilla["T_tracker_target"] = rows(t.g.T_tracker_target.matrix());
  const json events = json::array({{{"at_s", 0.15}, {"event", "missing"}, {"tool", "maxilla"}, {"for_s", 0.1}},
                                   {{"at_s", 2.2}, {"event", "missing"}, {"tool", "maxilla"}, {"for_s", 0.2}}});
  const json sc = {{"format", "orthoguide-tracker-scenario"}, {"version", 1}, {"protocol", protocol}, {"frame_rate_hz", 60},
                   {"noise_rms_mm", 0.0}, {"seed", 3}, {"tools", {head, maxilla}}, {"events", events}};
  t.scenario = cli_tmp(folder, "moving-head.json");
  write_text(t.scenario, sc.dump());
  // The registration in the marker frame (a registration body), so that only the marker's pose
  // relative to the head must hold still during a capture, not its pose in the camera.
  t.reg = cli_tmp(folder, "reg-maxR.json");
  write_text(t.reg, json{{"T_ct_maxR", rows((t.g.T_ct_tracker * t.g.T_tracker_maxPi).matrix())}}.dump());
  t.rec = cli_tmp(folder, "guide.ogrec");
  t.cal = cli_tmp(folder, "cal.json");
  // The sine moves both markers alike, no rotation: the marker relative to the head is constant.
  t.T_head_maxPi_true = t.g.T_tracker_head.inverse() * t.g.T_tracker_maxPi;
  Sim sim(t.scenario, protocol == "ndi" ? "--ndi-tcp 0" : "--igtl 0", 3.8);
  t.guide = run_cli("guide --plan " + t.g.plan + " --registration " + t.reg + " --source " + sim.spec() +
                    " --head head --maxilla maxilla --init-after-s 0.3 --average-ms 300 --record " + t.rec +
                    " --save-calibration " + t.cal + " --seconds 3.2 --json");
  return t;
}

void same_readings_frame_by_frame(const std::string& protocol) {
  const TwoPaths t = run_guide_on_moving_head(protocol);
  ASSERT_EQ(t.guide.code, 0) << t.guide.out.substr(0, 3000);
  const std::vector<json> lines = json_lines(t.guide.out, false);
  const og::nav::Recording rec = og::nav::read_recording(t.rec);

  // The guide's captures: exact, although the head moved 0.5 mm a frame and the marker dropped out.
  const json cal = json::parse(read_text(t.cal));
  EXPECT_LT((matrix(cal["T_head_maxPi"]) - t.T_head_maxPi_true.matrix()).cwiseAbs().maxCoeff(), 2e-3) << "float poses";
  EXPECT_LT((matrix(cal["T_maxR_head"]) - t.T_head_maxPi_true.inverse().matrix()).cwiseAbs().maxCoeff(), 2e-3);

  og::app::NavController nav;  // Navigate mode's controller: the window's, without a window
  og::app::NavState& n = nav.state();
  nav.set_hold_window(0.3);
  nav.set_plan(og::plan::read_navigation_plan(t.g.plan), t.g.plan);
  nav.load_registration(t.reg);
  std::size_t injected = 0, valid = 0, invalid = 0, captures = 0;
  std::set<std::string> reasons;
  for (const json& l : lines) {
    const auto upto = l["samples"].get<std::size_t>();
    ASSERT_LE(upto, rec.samples.size());
    while (injected < upto) nav.inject(rec.samples[injected++]);
    n.clock_override_ns = l["host_time_ns"].get<std::int64_t>();
    if (l.contains("event")) {
      const std::string event = l["event"];
      if (event == "capture_requested") {
        // The touches the guide made by itself, after a frame of the window (roles by name).
        nav.update();
        const bool started = l["kind"] == "registration_pose" ? nav.capture_registration() : nav.capture_maxilla();
        ASSERT_TRUE(started) << l.dump() << "\n" << n.message;
      } else {
        nav.update();
        EXPECT_EQ(n.message, l["message"].get<std::string>()) << l.dump();
        captures += event.rfind("capture_", 0) == 0 && event != "capture_refused";
      }
      continue;
    }
    nav.update();
    ASSERT_EQ(n.reading.valid(), l["valid"].get<bool>()) << l.dump() << "\nwindow: " << n.reading.reason;
    if (!n.reading.valid()) {
      EXPECT_EQ(n.reading.reason, l["reason"].get<std::string>());
      reasons.insert(n.reading.reason.substr(0, 20));
      ++invalid;
      continue;
    }
    ++valid;
    const auto& pts = n.reading.reading->points;
    ASSERT_EQ(pts.size(), l["points"].size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const json& p = l["points"][i];
      EXPECT_EQ(pts[i].name, p["name"].get<std::string>());
      EXPECT_NEAR(pts[i].delta_anat_mm.x(), p["dx_mm"].get<double>(), 1e-12);
      EXPECT_NEAR(pts[i].delta_anat_mm.y(), p["dy_mm"].get<double>(), 1e-12);
      EXPECT_NEAR(pts[i].delta_anat_mm.z(), p["dz_mm"].get<double>(), 1e-12);
      EXPECT_NEAR(pts[i].distance_mm, p["distance_mm"].get<double>(), 1e-12);
    }
    const auto& res = n.reading.reading->residual;
    EXPECT_NEAR(res.translation_mm, l["residual"]["translation_mm"].get<double>(), 1e-12);
    EXPECT_NEAR(res.rotation_deg, l["residual"]["rotation_deg"].get<double>(), 1e-12);
    EXPECT_NEAR(double(*n.reading.latency_ns) / 1e6, l["latency_ms"].get<double>(), 1e-9);
  }
  EXPECT_EQ(captures, 2u) << "the registration pose and the initial maxilla";
  EXPECT_GT(valid, 60u);
  EXPECT_GT(invalid, 10u);
  std::string all;
  for (const auto& r : reasons) all += r + " | ";
  EXPECT_TRUE(all.find("maxilla marker") != std::string::npos) << "the dropout was compared too: " << all;
  EXPECT_TRUE(all.find("capturing") != std::string::npos || all.find("next:") != std::string::npos) << all;
  // Navigate mode's captures are the guide's, to the last bit the file holds.
  ASSERT_TRUE(n.guidance.chain().has_value());
  EXPECT_LT((n.guidance.calibration()->T_head_maxPi.matrix() - matrix(cal["T_head_maxPi"])).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((n.guidance.calibration()->T_maxR_head.matrix() - matrix(cal["T_maxR_head"])).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace

TEST(GuideAndNavigateMode, SameReadingsFrameByFrameAndCapturesOfOneDeviceFrameOverNdi) { same_readings_frame_by_frame("ndi"); }
TEST(GuideAndNavigateMode, SameReadingsFrameByFrameAndCapturesOfOneDeviceFrameOverIgtl) { same_readings_frame_by_frame("igtl"); }

// ---- track against the OpenIGTLink reference servers ---------------------------------------------
// TrackingDataServer and QuaternionTrackingDataServer (openigtlink-examples) stream only once asked
// with STT_TDATA / STT_QTDATA: `track --source igtl:` asks by default and receives every channel.

/// A TCP port nobody listens on now.
int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  const bool ok = fd >= 0 && ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  if (fd >= 0) ::close(fd);
  return ok ? ntohs(a.sin_port) : 0;
}

void track_reference_server(const char* exe) {
  const int port = free_port();
  ASSERT_GT(port, 0);
  const std::string out = cli_tmp("cli-track-igtl-ref", "server.txt"), p = std::to_string(port);
  // The server in the background (it waits for a client, then for STT_*), track against it.
  const std::string cmd = std::string(exe) + " " + p + " > " + out + " 2>&1 & S=$!; sleep 0.3; " + OG_CLI_PATH +
                          " track --source igtl:127.0.0.1:" + p + " --frames 90 --json 2>&1; C=$?; kill $S; wait $S 2>/dev/null; exit $C";
  og::test::CliResult r;
  FILE* f = popen(cmd.c_str(), "r");
  ASSERT_NE(f, nullptr);
  char buf[4096];
  for (std::size_t got; (got = fread(buf, 1, sizeof buf, f)) > 0;) r.out.append(buf, got);
  const int status = pclose(f);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128;
  ASSERT_EQ(r.code, 0) << r.out.substr(0, 3000);
  std::map<std::string, std::vector<json>> by_tool;
  for (const json& j : json_lines(r.out)) by_tool[j["tool"].get<std::string>()].push_back(j);
  ASSERT_EQ(by_tool.size(), 3u) << r.out.substr(0, 2000);
  for (const auto& [tool, v] : by_tool) {
    EXPECT_GE(v.size(), 30u) << tool;
    EXPECT_EQ(v.front()["status"], "ok");
  }
  // Each message carries the three channels of one instant: one device frame number for all three.
  EXPECT_EQ(by_tool["Channel 0"][5]["device_frame"], by_tool["Channel 2"][5]["device_frame"]);
  // Before the first sample the source says it is connected and waiting, not "tracking".
  const auto wait = r.out.find("connected, waiting for the first sample"), tracking = r.out.find(": tracking");
  ASSERT_NE(tracking, std::string::npos) << r.out.substr(0, 2000);
  if (wait != std::string::npos) {
    EXPECT_LT(wait, tracking);
  }
}

TEST(CliTrack, ReceivesTheReferenceTrackingDataServerUnasked) { track_reference_server(OG_IGTL_TDATA_SERVER); }
TEST(CliTrack, ReceivesTheReferenceQuaternionTrackingDataServerUnasked) { track_reference_server(OG_IGTL_QTDATA_SERVER); }
