// Scenario files (navigation/scenario.h): every field, every error, and the runner firing events.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <string>
#include <thread>

#include "engine/error.h"
#include "navigation/ndi_device.h"
#include "navigation/scenario.h"

namespace {

using og::nav::parse_scenario;
using og::nav::Scenario;
using og::nav::ScenarioEvent;

const char* kFull = R"({
  "format": "orthoguide-tracker-scenario", "version": 1, "protocol": "igtl",
  "frame_rate_hz": 40, "noise_rms_mm": 0.5, "seed": 42, "igtl_message": "qtdata", "igtl_header_version": 2,
  "tools": [
    {"name": "head", "handle": 12, "center_mm": [1, 2, -1500], "amplitude_mm": 3.5, "axis": [0, 0, 2],
     "period_frames": 90, "q_tracker_tool": [0, 1, 0, 0], "rotation_amplitude_deg": 4, "rotation_axis": [0, 1, 0],
     "move": true, "T_tracker_target": [[0, -1, 0, 10], [1, 0, 0, 20], [0, 0, 1, -1400], [0, 0, 0, 1]],
     "move_start_frame": 100, "move_frames": 50},
    {"name": "maxilla"}
  ],
  "events": [
    {"at_s": 2.0, "event": "corrupt_crc", "count": 3},
    {"at_s": 2.5, "event": "stall", "ms": 300},
    {"at_s": 3, "event": "disconnect", "for_s": 1.5},
    {"at_s": 4, "event": "out_of_volume", "tool": "head", "for_s": 0.5},
    {"at_s": 5, "event": "missing", "tool": "maxilla", "for_s": 0.25},
    {"at_s": 6, "event": "corrupt_crc"}
  ]
})";

TEST(Scenario, ParsesEveryField) {
  const Scenario s = parse_scenario(kFull, "full.json");
  EXPECT_EQ(s.protocol, Scenario::Protocol::Igtl);
  EXPECT_EQ(s.frame_rate_hz, 40);
  EXPECT_EQ(s.noise_rms_mm, 0.5);
  EXPECT_EQ(s.seed, 42u);
  EXPECT_EQ(s.igtl_message, og::nav::IgtlServerConfig::Message::QtData);
  EXPECT_EQ(s.igtl_header_version, 2);
  ASSERT_EQ(s.tools.size(), 2u);
  const og::nav::SimTool& h = s.tools[0];
  EXPECT_EQ(h.name, "head");
  EXPECT_EQ(h.handle, 12);
  EXPECT_EQ(h.center_mm, Eigen::Vector3d(1, 2, -1500));
  EXPECT_EQ(h.amplitude_mm, 3.5);
  EXPECT_EQ(h.axis, Eigen::Vector3d(0, 0, 2));
  EXPECT_EQ(h.period_frames, 90);
  EXPECT_EQ(h.q_tracker_tool.w(), 0);
  EXPECT_EQ(h.q_tracker_tool.x(), 1);  // [w, x, y, z]
  EXPECT_EQ(h.rotation_amplitude_deg, 4);
  EXPECT_EQ(h.rotation_axis, Eigen::Vector3d(0, 1, 0));
  EXPECT_TRUE(h.move);
  Eigen::Matrix4d T;
  T << 0, -1, 0, 10, 1, 0, 0, 20, 0, 0, 1, -1400, 0, 0, 0, 1;  // rows as written
  EXPECT_EQ(h.T_tracker_target.matrix(), T);
  EXPECT_EQ(h.move_start_frame, 100u);
  EXPECT_EQ(h.move_frames, 50u);
  // Defaults are SimTool's.
  const og::nav::SimTool d;
  EXPECT_EQ(s.tools[1].name, "maxilla");
  EXPECT_EQ(s.tools[1].center_mm, d.center_mm);
  EXPECT_EQ(s.tools[1].handle, d.handle);
  ASSERT_EQ(s.events.size(), 6u);
  EXPECT_EQ(s.events[0].kind, ScenarioEvent::Kind::CorruptCrc);
  EXPECT_EQ(s.events[0].at_s, 2.0);
  EXPECT_EQ(s.events[0].count, 3);
  EXPECT_EQ(s.events[1].kind, ScenarioEvent::Kind::Stall);
  EXPECT_EQ(s.events[1].ms, 300);
  EXPECT_EQ(s.events[2].kind, ScenarioEvent::Kind::Disconnect);
  EXPECT_EQ(s.events[2].for_s, 1.5);
  EXPECT_EQ(s.events[3].kind, ScenarioEvent::Kind::OutOfVolume);
  EXPECT_EQ(s.events[3].tool, "head");
  EXPECT_EQ(s.events[4].kind, ScenarioEvent::Kind::Missing);
  EXPECT_EQ(s.events[4].for_s, 0.25);
  EXPECT_EQ(s.events[5].count, 1);
  // Protocol-level defaults.
  const Scenario m = parse_scenario(
      R"({"format":"orthoguide-tracker-scenario","version":1,"protocol":"ndi","tools":[{"name":"t"}]})", "m.json");
  EXPECT_EQ(m.protocol, Scenario::Protocol::Ndi);
  EXPECT_EQ(m.frame_rate_hz, 60);
  EXPECT_EQ(m.noise_rms_mm, 0.25);
  EXPECT_EQ(m.igtl_message, og::nav::IgtlServerConfig::Message::Transform);
  EXPECT_EQ(m.igtl_header_version, 1);
  EXPECT_TRUE(m.events.empty());
}

// `edit` applied to a minimal valid document; returns the error message.
std::string error_of(const std::string& text) {
  try {
    parse_scenario(text, "bad.json");
  } catch (const og::ArgumentError& e) {
    return e.what();
  }
  return "(no error)";
}

std::string doc(const std::string& top, const std::string& tool = R"("name":"t")", const std::string& events = "") {
  std::string s = R"({"format":"orthoguide-tracker-scenario","version":1,"protocol":"ndi")";
  if (!top.empty()) s += "," + top;
  s += R"(,"tools":[{)" + tool + "}]";
  if (!events.empty()) s += R"(,"events":[)" + events + "]";
  return s + "}";
}

TEST(Scenario, EveryErrorNamesFileFieldAndExpectation) {
  const struct {
    std::string text;
    const char* expected;
  } cases[] = {
      {"{", "bad.json: not JSON"},
      {"[]", "bad.json: (top level): expected an object"},
      {R"({"version":1,"protocol":"ndi","tools":[{"name":"t"}]})", "bad.json: format: missing (required)"},
      {R"({"format":"x","version":1,"protocol":"ndi","tools":[{"name":"t"}]})", "bad.json: format: expected \"orthoguide-tracker-scenario\""},
      {R"({"format":"orthoguide-tracker-scenario","version":2,"protocol":"ndi","tools":[{"name":"t"}]})", "bad.json: version: expected an integer in [1, 1], got 2"},
      {R"({"format":"orthoguide-tracker-scenario","version":1,"protocol":"atracsys","tools":[{"name":"t"}]})", "bad.json: protocol: expected \"ndi\" or \"igtl\""},
      {R"({"format":"orthoguide-tracker-scenario","version":1,"protocol":"ndi"})", "bad.json: tools: missing (required)"},
      {R"({"format":"orthoguide-tracker-scenario","version":1,"protocol":"ndi","tools":[]})", "bad.json: tools: expected a non-empty array"},
      {doc(R"("colour":1)"), "bad.json: colour: unknown key"},
      {doc(R"("frame_rate_hz":0)"), "bad.json: frame_rate_hz: expected a number in (0, 10000]"},
      {doc(R"("frame_rate_hz":"60")"), "bad.json: frame_rate_hz: expected a number"},
      {doc(R"("noise_rms_mm":-1)"), "bad.json: noise_rms_mm: expected a number in [0, 100]"},
      {doc(R"("seed":1.5)"), "bad.json: seed: expected an integer"},
      {doc(R"("seed":-1)"), "bad.json: seed: expected an integer in [0, 4294967295]"},
      {doc(R"("igtl_message":"image")"), "bad.json: igtl_message: expected \"transform\", \"position\", \"qtdata\" or \"tdata\""},
      {doc(R"("igtl_header_version":3)"), "bad.json: igtl_header_version: expected an integer in [1, 2]"},
      {doc("", R"("handle":3)"), "bad.json: tools[0].name: missing (required)"},
      {doc("", R"("name":"")"), "bad.json: tools[0].name: expected a name of 1 to 31 bytes"},
      {doc("", R"("name":7)"), "bad.json: tools[0].name: expected a string"},
      {doc("", R"("name":"t","size":1)"), "bad.json: tools[0].size: unknown key"},
      {doc("", R"("name":"t","handle":0)"), "bad.json: tools[0].handle: expected an integer in [1, 255]"},
      {doc("", R"("name":"t","center_mm":[1,2])"), "bad.json: tools[0].center_mm: expected an array of 3 numbers"},
      {doc("", R"("name":"t","center_mm":[1,2,"3"])"), "bad.json: tools[0].center_mm: expected an array of 3 numbers"},
      {doc("", R"("name":"t","amplitude_mm":true)"), "bad.json: tools[0].amplitude_mm: expected a number"},
      {doc("", R"("name":"t","axis":[0,0,0])"), "bad.json: tools[0].axis: expected a non-zero direction"},
      {doc("", R"("name":"t","period_frames":0)"), "bad.json: tools[0].period_frames: expected a number in (0, inf]"},
      {doc("", R"("name":"t","q_tracker_tool":[1,0,0])"), "bad.json: tools[0].q_tracker_tool: expected an array of 4 numbers [w, x, y, z]"},
      {doc("", R"("name":"t","q_tracker_tool":[1,1,0,0])"), "bad.json: tools[0].q_tracker_tool: expected a unit quaternion"},
      {doc("", R"("name":"t","rotation_amplitude_deg":400)"), "bad.json: tools[0].rotation_amplitude_deg: expected a number in [-360, 360]"},
      {doc("", R"("name":"t","rotation_axis":"z")"), "bad.json: tools[0].rotation_axis: expected an array of 3 numbers"},
      {doc("", R"("name":"t","move":1)"), "bad.json: tools[0].move: expected true or false"},
      {doc("", R"("name":"t","T_tracker_target":[[1,0,0,0],[0,1,0,0],[0,0,1,0]])"), "bad.json: tools[0].T_tracker_target: expected 4 rows of 4 numbers"},
      {doc("", R"("name":"t","T_tracker_target":[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0]])"), "bad.json: tools[0].T_tracker_target[3]: expected a row of 4 numbers"},
      {doc("", R"("name":"t","T_tracker_target":[[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]])"), "bad.json: tools[0].T_tracker_target: not a rigid transform: not a rotation"},
      {doc("", R"("name":"t","move_start_frame":-1)"), "bad.json: tools[0].move_start_frame: expected an integer in [0, "},
      {doc("", R"("name":"t","move_frames":0)"), "bad.json: tools[0].move_frames: expected an integer in [1, "},
      {doc("", R"("name":"t","tour":[1])"), "bad.json: tools[0].tour: expected an object"},
      {doc("", R"("name":"t","tour":{})"), "bad.json: tools[0].tour.stops_mm: missing (required)"},
      {doc("", R"("name":"t","tour":{"stops_mm":[]})"), "bad.json: tools[0].tour.stops_mm: expected a non-empty array"},
      {doc("", R"("name":"t","tour":{"stops_mm":[[1,2,3],[1,2]]})"), "bad.json: tools[0].tour.stops_mm[1]: expected an array of 3 numbers"},
      {doc("", R"("name":"t","tour":{"stops_mm":[[1,2,3]],"rest_frames":0})"), "bad.json: tools[0].tour.rest_frames: expected an integer in [1, "},
      {doc("", R"("name":"t","tour":{"stops_mm":[[1,2,3]],"speed":2})"), "bad.json: tools[0].tour.speed: unknown key"},
      {doc("", R"("name":"t","tour":{"stops_mm":[[1,2,3]],"loop":"yes"})"), "bad.json: tools[0].tour.loop: expected true or false"},
      {doc("", R"("name":"t"},{"name":"t","handle":3)"), "bad.json: tools[1].name: expected a unique name"},
      {doc("", R"("name":"t"},{"name":"u")"), "bad.json: tools[1].handle: expected a unique handle, 10 is used twice"},
      {doc(R"("events":{})"), "bad.json: events: expected an array"},
      {doc("", R"("name":"t")", R"(3)"), "bad.json: events[0]: expected an object"},
      {doc("", R"("name":"t")", R"({"at_s":1})"), "bad.json: events[0].event: missing (required)"},
      {doc("", R"("name":"t")", R"({"event":"stall","ms":3})"), "bad.json: events[0].at_s: missing (required)"},
      {doc("", R"("name":"t")", R"({"at_s":-1,"event":"stall","ms":3})"), "bad.json: events[0].at_s: expected a number in [0, "},
      {doc("", R"("name":"t")", R"({"at_s":1,"event":"explode"})"), "bad.json: events[0].event: expected \"corrupt_crc\", \"stall\", \"disconnect\", \"out_of_volume\" or \"missing\", got \"explode\""},
      {doc("", R"("name":"t")", R"({"at_s":1,"event":"corrupt_crc","count":0})"), "bad.json: events[0].count: expected an integer in [1, "},
      {doc("", R"("name":"t")", R"({"at_s":1,"event":"corrupt_crc","ms":5})"), "bad.json: events[0].ms: unknown key"},
      {doc("", R"("name":"t")", R"({"at_s":1,"event":"stall"})"), "bad.json: events[0].ms: missing (required)"},
      {doc("", R"("name":"t")", R"({"at_s":1,"event":"disconnect","for_s":0})"), "bad.json: events[0].for_s: expected a number in (0, 3600]"},
      {doc("", R"("name":"t")", R"({"at_s":1,"event":"missing","for_s":1})"), "bad.json: events[0].tool: missing (required)"},
      {doc("", R"("name":"t")", R"({"at_s":1,"event":"out_of_volume","tool":"x","for_s":1})"), "bad.json: events[0].tool: expected the name of one of the scenario's tools, got \"x\""},
      {doc("", R"("name":"t")", R"({"at_s":1,"event":"missing","tool":"t"})"), "bad.json: events[0].for_s: missing (required)"},
  };
  for (const auto& c : cases) {
    const std::string e = error_of(c.text);
    EXPECT_NE(e.find(c.expected), std::string::npos) << c.text << "\n  -> " << e;
  }
}

TEST(SimMotion, ATourGlidesToEachStopRestsThereAndStartsAgain) {
  og::nav::SimTool t;
  t.center_mm = {0, 0, -1500};
  t.amplitude_mm = 0;
  t.tour.stops_mm = {{10, 0, -1500}, {10, 20, -1500}};
  t.tour.start_frame = 100;
  t.tour.travel_frames = 10;
  t.tour.rest_frames = 30;
  auto at = [&](std::uint64_t f) { return Eigen::Vector3d(og::nav::sim_pose(t, f).translation()); };
  EXPECT_LT((at(0) - t.center_mm).norm(), 1e-12) << "before the tour: the centre";
  EXPECT_LT((at(100) - t.center_mm).norm(), 1e-12);
  EXPECT_LT((at(105) - Eigen::Vector3d(5, 0, -1500)).norm(), 1e-12) << "half way to the first stop";
  for (std::uint64_t f = 110; f < 140; ++f) EXPECT_LT((at(f) - t.tour.stops_mm[0]).norm(), 1e-12) << f;
  EXPECT_LT((at(145) - Eigen::Vector3d(10, 10, -1500)).norm(), 1e-12) << "half way to the second";
  EXPECT_LT((at(150) - t.tour.stops_mm[1]).norm(), 1e-12);
  EXPECT_LT((at(185) - Eigen::Vector3d(10, 10, -1500)).norm(), 1e-12) << "second round: from the last stop back to the first";
  EXPECT_LT((at(190) - t.tour.stops_mm[0]).norm(), 1e-12);
  t.tour.loop = false;
  EXPECT_LT((at(100000) - t.tour.stops_mm[1]).norm(), 1e-12) << "without loop it stays at the last stop";
  // The sine stays on top of the tour.
  t.amplitude_mm = 2;
  t.axis = {0, 1, 0};
  t.period_frames = 40;
  EXPECT_LT((at(120) - (t.tour.stops_mm[0] + Eigen::Vector3d(0, 2 * std::sin(2 * M_PI * 120 / 40.0), 0))).norm(), 1e-12);
  // Read from a file: the same tour.
  const og::nav::Scenario s = og::nav::parse_scenario(
      R"({"format":"orthoguide-tracker-scenario","version":1,"protocol":"ndi","tools":[{"name":"p","tour":{"stops_mm":[[1,2,3],[4,5,6]],"start_frame":7,"travel_frames":8,"rest_frames":9,"loop":false}}]})",
      "t.json");
  const og::nav::SimTour& r = s.tools[0].tour;
  ASSERT_EQ(r.stops_mm.size(), 2u);
  EXPECT_EQ(r.stops_mm[1], Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ(r.start_frame, 7u);
  EXPECT_EQ(r.travel_frames, 8u);
  EXPECT_EQ(r.rest_frames, 9u);
  EXPECT_FALSE(r.loop);
}

TEST(Scenario, ReadsTheAssets) {
  for (const char* name : {"head-maxilla.json", "head-maxilla-faults.json", "head-maxilla-igtl.json"}) {
    const Scenario s = og::nav::read_scenario(std::string(OG_SOURCE_DIR) + "/assets/scenarios/" + name);
    EXPECT_EQ(s.tools.size(), 2u) << name;
    for (const auto& t : s.tools) EXPECT_GT(-t.center_mm.z(), 1000) << name;  // Polaris distances
  }
  // The practice kit: the body's three tools, and the probe with its tour of the six divots.
  EXPECT_EQ(og::nav::read_scenario(std::string(OG_SOURCE_DIR) + "/assets/scenarios/practice-body.json").tools.size(), 3u);
  const Scenario probe = og::nav::read_scenario(std::string(OG_SOURCE_DIR) + "/assets/scenarios/practice-probe.json");
  ASSERT_EQ(probe.tools.size(), 4u);
  EXPECT_EQ(probe.tools[3].name, "probe");
  EXPECT_EQ(probe.tools[3].tour.stops_mm.size(), 6u);
  EXPECT_THROW(og::nav::read_scenario("/no/such/scenario.json"), og::IoError);
}

TEST(ScenarioRunner, RejectsTransportsAndEventsThatDoNotFit) {
  const Scenario igtl = parse_scenario(kFull, "full.json");
  try {
    og::nav::ScenarioRunner r(igtl, og::nav::ScenarioTransport::NdiTcp);
    ADD_FAILURE();
  } catch (const og::ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("--igtl PORT"), std::string::npos) << e.what();
  }
  try {
    og::nav::ScenarioRunner r(igtl, og::nav::ScenarioTransport::Igtl);
    ADD_FAILURE();
  } catch (const og::ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("events[0] (corrupt_crc): not expressible over OpenIGTLink"), std::string::npos) << e.what();
  }
  Scenario pty = parse_scenario(doc("", R"("name":"t")", R"({"at_s":1,"event":"disconnect","for_s":1})"), "p.json");
  try {
    og::nav::ScenarioRunner r(pty, og::nav::ScenarioTransport::NdiPty);
    ADD_FAILURE();
  } catch (const og::ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("events[0] (disconnect): a pseudo-terminal cannot be replugged"), std::string::npos) << e.what();
  }
}

TEST(ScenarioRunner, FiresEventsAtTheirTimesOnTheSimulator) {
  // A corrupt_crc at 0.3 s and a maxilla dropout 0.5..0.8 s, seen by a real NdiClient.
  Scenario s = parse_scenario(doc(R"("noise_rms_mm":0)", R"("name":"head"},{"name":"maxilla","handle":11)",
                                  R"({"at_s":0.3,"event":"corrupt_crc","count":1},{"at_s":0.5,"event":"missing","tool":"maxilla","for_s":0.3})"),
                              "e.json");
  og::nav::ScenarioRunner runner(s, og::nav::ScenarioTransport::NdiTcp);
  EXPECT_EQ(runner.source_spec(), "ndi-tcp:127.0.0.1:" + std::to_string(runner.port()));
  og::nav::NdiClientConfig cfg;
  cfg.tool_names = {"head", "maxilla"};
  const std::uint16_t port = runner.port();
  og::nav::NdiClient client([port] { return std::make_unique<og::nav::TcpStream>("127.0.0.1", port); }, cfg, "t");
  client.start();
  runner.start();
  bool saw_missing = false, saw_ok_after = false;
  const auto t0 = std::chrono::steady_clock::now();
  og::nav::TrackerSample smp;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10) && !(saw_missing && saw_ok_after)) {
    while (client.samples().try_pop(smp)) {
      if (smp.name() != "maxilla") continue;
      if (smp.status == og::nav::ToolStatus::Missing) saw_missing = true;
      else if (saw_missing && smp.status == og::nav::ToolStatus::Ok) saw_ok_after = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  runner.stop();
  client.stop();
  EXPECT_TRUE(saw_missing);
  EXPECT_TRUE(saw_ok_after);
  EXPECT_EQ(runner.actions_done(), 3u);  // crc, missing on, missing off
  EXPECT_GE(client.stats().crc_errors, 1u);
}

}  // namespace
