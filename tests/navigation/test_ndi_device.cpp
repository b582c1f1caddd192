// NdiClient against NdiSimulator over a real pseudo-terminal and a real TCP socket. Poses are
// compared with the motion's closed form (computed here from the simulator's config), not with
// anything the simulator or client reports about itself.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <numbers>
#include <random>
#include <thread>
#include <vector>

#include "../../bench/guide_pipeline.h"
#include "../engine/test_support.h"
#include "navigation/ndi_device.h"
#include "navigation/ndi_simulator.h"

namespace {

using namespace og::nav;
using namespace std::chrono_literals;

NdiSimulatorConfig two_tools() {
  NdiSimulatorConfig c;
  SimTool a;
  a.handle = 0x0A;
  a.center_mm = {10, -20, -1500};
  a.amplitude_mm = 25;
  a.period_frames = 50;
  SimTool b;
  b.handle = 0x0B;
  b.center_mm = {-100, 40, -1300};
  b.amplitude_mm = 10;
  b.period_frames = 80;
  b.q_tracker_tool = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  c.tools = {a, b};
  c.seed = 42;
  return c;
}

NdiClientConfig client_config() {
  NdiClientConfig c;
  c.tool_names = {"pointer", "reference"};
  c.reply_timeout_ms = 100;
  c.break_reply_timeout_ms = 20;
  c.max_consecutive_errors = 3;
  c.retry_delay_ms = 10;
  return c;
}

// The scripted motion, restated: centre + amplitude * sin(2 pi frame / period) along x.
Eigen::Vector3d truth_mm(const SimTool& t, std::uint64_t frame) {
  return t.center_mm + Eigen::Vector3d(t.amplitude_mm * std::sin(2.0 * std::numbers::pi * static_cast<double>(frame) / t.period_frames), 0, 0);
}

bool wait_until(const std::function<bool()>& pred, std::chrono::milliseconds limit = 2000ms) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(1ms);
  }
  return pred();
}

// Pops samples until `per_tool` have arrived for every tool (or 3 s pass).
std::map<std::string, std::vector<TrackerSample>> collect(NdiClient& client, std::size_t per_tool, std::size_t tools = 2) {
  std::map<std::string, std::vector<TrackerSample>> got;
  wait_until(
      [&] {
        TrackerSample s;
        while (client.samples().try_pop(s)) got[std::string(s.name())].push_back(s);
        if (got.size() < tools) return false;
        for (const auto& [name, v] : got)
          if (v.size() < per_tool) return false;
        return true;
      },
      3000ms);
  return got;
}

void expect_tracks_truth(NdiClient& client, const NdiSimulatorConfig& sim_cfg) {
  const auto got = collect(client, 100);
  const char* names[] = {"pointer", "reference"};
  for (std::size_t k = 0; k < 2; ++k) {
    SCOPED_TRACE(names[k]);
    ASSERT_TRUE(got.count(names[k]));
    const std::vector<TrackerSample>& v = got.at(names[k]);
    ASSERT_GE(v.size(), 100u);
    Eigen::Vector3d mean_err = Eigen::Vector3d::Zero();
    double sq = 0.0;
    std::int64_t last_ns = 0;
    for (std::size_t i = 0; i < 100; ++i) {
      const TrackerSample& s = v[i];
      EXPECT_EQ(s.status, ToolStatus::Ok);
      EXPECT_GE(s.host_time_ns, last_ns);
      last_ns = s.host_time_ns;
      if (i > 0) {
        EXPECT_GT(s.device_frame, v[i - 1].device_frame);
      }
      const Eigen::Matrix4d T = s.T_tracker_tool_matrix();
      const Eigen::Vector3d err = T.block<3, 1>(0, 3) - truth_mm(sim_cfg.tools[k], s.device_frame);
      mean_err += err;
      EXPECT_LT(err.norm(), 1.2);  // > 8 sigma of the per-axis noise: a wrong frame or pose
      sq += err.squaredNorm();
      const Eigen::Matrix3d R_truth = sim_cfg.tools[k].q_tracker_tool.toRotationMatrix();
      EXPECT_LT((T.block<3, 3>(0, 0) - R_truth).cwiseAbs().maxCoeff(), 1e-6);
      EXPECT_NEAR(s.marker_rms_mm, 0.12, 1e-6);
    }
    mean_err /= 100.0;
    const double rms = std::sqrt(sq / 100.0);
    EXPECT_LT(mean_err.norm(), 0.1);   // unbiased within the noise
    EXPECT_GT(rms, 0.15);              // the 0.25 mm RMS noise is really there ...
    EXPECT_LT(rms, 0.35);              // ... and nothing larger
  }
}

std::unique_ptr<NdiClient> tcp_client(std::uint16_t port) {
  return std::make_unique<NdiClient>([port] { return std::make_unique<TcpStream>("127.0.0.1", port, 200); }, client_config());
}

TEST(NdiDevice, PtyInitialisesAndTracks100Frames) {
  const NdiSimulatorConfig cfg = two_tools();
  auto sim = NdiSimulator::open_pty(cfg);
  const std::string path = sim->slave_path();
  NdiClient client([path] { return std::make_unique<SerialPort>(path, 9600); }, client_config());
  client.start();
  expect_tracks_truth(client, cfg);
  EXPECT_EQ(client.state(), NdiState::Tracking);
  const NdiClientStats st = client.stats();
  EXPECT_EQ(st.sessions, 1u);
  EXPECT_EQ(st.crc_errors + st.timeouts + st.other_errors + st.lost_contact, 0u) << client.last_error();
  client.stop();
  EXPECT_EQ(client.state(), NdiState::Stopped);
}

TEST(NdiDevice, TcpInitialisesAndTracks100Frames) {
  const NdiSimulatorConfig cfg = two_tools();
  auto sim = NdiSimulator::listen_tcp(cfg);
  ASSERT_NE(sim->tcp_port(), 0);
  auto client = tcp_client(sim->tcp_port());
  client->start();
  expect_tracks_truth(*client, cfg);
  const NdiClientStats st = client->stats();
  EXPECT_EQ(st.sessions, 1u);
  EXPECT_EQ(st.crc_errors + st.timeouts + st.other_errors + st.lost_contact, 0u) << client->last_error();
}

TEST(NdiDevice, CrcCorruptionIsCountedAndTrackingResumes) {
  auto sim = NdiSimulator::listen_tcp(two_tools());
  auto client = tcp_client(sim->tcp_port());
  client->start();
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= 5; }));
  sim->corrupt_next_crcs(2);  // fewer than max_consecutive_errors: no lost contact
  ASSERT_TRUE(wait_until([&] { return client->stats().crc_errors >= 2; }));
  const std::uint64_t frames = client->stats().frames;
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= frames + 10; }));
  const NdiClientStats st = client->stats();
  EXPECT_EQ(st.crc_errors, 2u);
  EXPECT_EQ(st.lost_contact, 0u);
  EXPECT_EQ(st.sessions, 1u);
  EXPECT_NE(client->last_error().find("CRC"), std::string::npos) << client->last_error();
}

TEST(NdiDevice, RepeatedCrcErrorsMeanLostContactThenReinitialise) {
  auto sim = NdiSimulator::listen_tcp(two_tools());
  auto client = tcp_client(sim->tcp_port());
  client->start();
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= 5; }));
  sim->corrupt_next_crcs(3);
  ASSERT_TRUE(wait_until([&] { return client->stats().lost_contact >= 1; }));
  ASSERT_TRUE(wait_until([&] { return client->stats().sessions >= 2 && client->state() == NdiState::Tracking; }));
  const std::uint64_t frames = client->stats().frames;
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= frames + 5; }));
  EXPECT_EQ(client->stats().crc_errors, 3u);
}

TEST(NdiDevice, StalledReplyIsATimeoutAndTrackingResumes) {
  auto sim = NdiSimulator::listen_tcp(two_tools());
  auto client = tcp_client(sim->tcp_port());
  client->start();
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= 5; }));
  sim->drop_next_replies(1);
  ASSERT_TRUE(wait_until([&] { return client->stats().timeouts >= 1; }));
  const std::uint64_t frames = client->stats().frames;
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= frames + 5; }));
  EXPECT_EQ(client->stats().timeouts, 1u);
  EXPECT_EQ(client->stats().lost_contact, 0u);
}

TEST(NdiDevice, OutOfVolumeFlagReachesSampleStatus) {
  auto sim = NdiSimulator::open_pty(two_tools());
  const std::string path = sim->slave_path();
  NdiClient client([path] { return std::make_unique<SerialPort>(path); }, client_config());
  client.start();
  ASSERT_TRUE(wait_until([&] { return client.stats().frames >= 3; }));
  sim->set_out_of_volume(0x0B, true);
  const std::uint32_t after = sim->frame_number() + 1;  // every BX from here on carries the flag
  bool seen_oov = false, pointer_ok_after = false, any_reference_ok_after = false;
  wait_until([&] {
    TrackerSample s;
    while (client.samples().try_pop(s)) {
      if (s.device_frame <= after) continue;
      if (s.name() == "reference") (s.status == ToolStatus::OutOfVolume ? seen_oov : any_reference_ok_after) = true;
      if (s.name() == "pointer" && s.status == ToolStatus::Ok) pointer_ok_after = true;
    }
    return seen_oov && pointer_ok_after && sim->frame_number() > after + 20;
  });
  EXPECT_TRUE(seen_oov);
  EXPECT_TRUE(pointer_ok_after);
  EXPECT_FALSE(any_reference_ok_after);
}

TEST(NdiDevice, PtyUnplugIsReportedAsLostContact) {
  auto sim = NdiSimulator::open_pty(two_tools());
  const std::string path = sim->slave_path();
  NdiClient client([path] { return std::make_unique<SerialPort>(path); }, client_config());
  client.start();
  ASSERT_TRUE(wait_until([&] { return client.stats().frames >= 5; }));
  sim->unplug();
  ASSERT_TRUE(wait_until([&] { return client.state() == NdiState::LostContact; }));
  EXPECT_GE(client.stats().lost_contact, 1u);
  EXPECT_NE(client.last_error().find("lost contact"), std::string::npos) << client.last_error();
  client.stop();  // must not hang while the device is gone
  EXPECT_EQ(client.state(), NdiState::Stopped);
}

TEST(NdiDevice, TcpUnplugIsLostContactAndReconnectsWhenListeningAgain) {
  auto sim = NdiSimulator::listen_tcp(two_tools());
  auto client = tcp_client(sim->tcp_port());
  client->start();
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= 5; }));
  sim->unplug();
  ASSERT_TRUE(wait_until([&] { return client->state() == NdiState::LostContact; }));
  EXPECT_EQ(client->stats().lost_contact, 1u);
  std::this_thread::sleep_for(50ms);  // reconnection attempts are refused meanwhile
  EXPECT_EQ(client->state(), NdiState::LostContact);
  EXPECT_EQ(client->stats().sessions, 1u);
  sim->replug();
  ASSERT_TRUE(wait_until([&] { return client->state() == NdiState::Tracking && client->stats().sessions == 2; }));
  const std::uint64_t frames = client->stats().frames;
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= frames + 5; }));
}

TEST(NdiDevice, OpenErrorsNameTheDevice) {
  try {
    SerialPort port("/nonexistent/ttyNDI");
    FAIL() << "no exception";
  } catch (const og::IoError& e) {
    EXPECT_EQ(e.path(), "/nonexistent/ttyNDI");
  }
  auto sim = NdiSimulator::listen_tcp(two_tools());
  const std::uint16_t port = sim->tcp_port();
  sim.reset();  // nobody listens there now
  try {
    TcpStream s("127.0.0.1", port, 200);
    FAIL() << "no exception";
  } catch (const og::IoError& e) {
    EXPECT_EQ(e.path(), std::string("127.0.0.1:").append(std::to_string(port)));
  }
}

// ---- passive tools, frame rate, missing, partial replies ----

// A passive tool on handle 0x0C with its own motion (different from both wired tools).
SimTool passive_tool() {
  SimTool p;
  p.handle = 0x0C;
  p.center_mm = {40, 60, -1450};
  p.amplitude_mm = 15;
  p.period_frames = 70;
  return p;
}

// `n` pseudo-random bytes whose last byte is non-zero (so no trailing zero looks like padding).
std::string rom_bytes(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::string b(n, '\0');
  for (char& c : b) c = static_cast<char>(rng() & 0xFF);
  b.back() = '\x5A';
  return b;
}

TEST(NdiDevice, PassiveRomIsWrittenAndTrackedUnderItsNameOverPty) {
  og::test::TempFolder dir;
  const std::string rom = rom_bytes(200, 3);  // 4 PVWR chunks, the last one zero-padded
  const std::string path = dir.file("maxilla.rom");
  og::test::write_bytes(path, rom);
  NdiSimulatorConfig cfg = two_tools();
  cfg.passive_tools = {passive_tool()};
  auto sim = NdiSimulator::open_pty(cfg);
  const std::string tty = sim->slave_path();
  NdiClientConfig cc = client_config();
  cc.rom_files = {{"maxilla", path}};
  NdiClient client([tty] { return std::make_unique<SerialPort>(tty); }, cc);
  client.start();
  const auto got = collect(client, 50, 3);
  EXPECT_EQ(sim->rom_image(0x0C), std::vector<std::uint8_t>(rom.begin(), rom.end()));
  EXPECT_TRUE(sim->rom_image(0x0A).empty());
  ASSERT_TRUE(got.count("maxilla")) << client.last_error();
  ASSERT_TRUE(got.count("pointer"));
  ASSERT_TRUE(got.count("reference"));
  EXPECT_EQ(got.size(), 3u);
  const std::vector<TrackerSample>& v = got.at("maxilla");
  ASSERT_GE(v.size(), 50u);
  for (std::size_t i = 0; i < 50; ++i) {
    EXPECT_EQ(v[i].status, ToolStatus::Ok);
    const Eigen::Vector3d p = v[i].T_tracker_tool_matrix().block<3, 1>(0, 3);
    EXPECT_LT((p - truth_mm(cfg.passive_tools[0], v[i].device_frame)).norm(), 1.2) << "frame " << v[i].device_frame;
  }
  // The wired tools keep their names and motions.
  const TrackerSample& w = got.at("pointer").front();
  EXPECT_LT((w.T_tracker_tool_matrix().block<3, 1>(0, 3) - truth_mm(cfg.tools[0], w.device_frame)).norm(), 1.2);
  EXPECT_EQ(client.stats().sessions, 1u);
}

TEST(NdiDevice, MissingRomFileIsAnErrorNamingIt) {
  og::test::TempFolder dir;
  const std::string path = dir.file("no_such_tool.rom");
  NdiSimulatorConfig cfg = two_tools();
  cfg.passive_tools = {passive_tool()};
  auto sim = NdiSimulator::listen_tcp(cfg);
  const std::uint16_t port = sim->tcp_port();
  NdiClientConfig cc = client_config();
  cc.rom_files = {{"maxilla", path}};
  NdiClient client([port] { return std::make_unique<TcpStream>("127.0.0.1", port, 200); }, cc);
  client.start();
  ASSERT_TRUE(wait_until([&] { return !client.last_error().empty(); }));
  EXPECT_NE(client.last_error().find(path), std::string::npos) << client.last_error();
  EXPECT_NE(client.state(), NdiState::Tracking);
  EXPECT_EQ(client.stats().sessions, 0u);
  EXPECT_EQ(client.stats().frames, 0u);
}

TEST(NdiDevice, OversizedRomAndDeviceRefusalNameToolAndFile) {
  og::test::TempFolder dir;
  const std::string big = dir.file("big.rom");
  og::test::write_bytes(big, rom_bytes(1025, 1));
  {
    auto sim = NdiSimulator::listen_tcp(two_tools());
    const std::uint16_t port = sim->tcp_port();
    NdiClientConfig cc = client_config();
    cc.rom_files = {{"maxilla", big}};
    NdiClient client([port] { return std::make_unique<TcpStream>("127.0.0.1", port, 200); }, cc);
    client.start();
    ASSERT_TRUE(wait_until([&] { return !client.last_error().empty(); }));
    const std::string e = client.last_error();
    EXPECT_NE(e.find(big), std::string::npos) << e;
    EXPECT_NE(e.find("1024"), std::string::npos) << e;
    EXPECT_NE(e.find("maxilla"), std::string::npos) << e;
  }
  // A device without passive handles refuses PHRQ (ERROR2E): the message names tool and file.
  const std::string ok = dir.file("ok.rom");
  og::test::write_bytes(ok, rom_bytes(64, 2));
  auto sim = NdiSimulator::listen_tcp(two_tools());
  const std::uint16_t port = sim->tcp_port();
  NdiClientConfig cc = client_config();
  cc.rom_files = {{"splint", ok}};
  NdiClient client([port] { return std::make_unique<TcpStream>("127.0.0.1", port, 200); }, cc);
  client.start();
  ASSERT_TRUE(wait_until([&] { return !client.last_error().empty(); }));
  const std::string e = client.last_error();
  EXPECT_NE(e.find("splint"), std::string::npos) << e;
  EXPECT_NE(e.find(ok), std::string::npos) << e;
  EXPECT_NE(e.find("PHRQ"), std::string::npos) << e;
  EXPECT_NE(e.find("all port handles have been allocated"), std::string::npos) << e;
  EXPECT_EQ(client.stats().sessions, 0u);
}

TEST(NdiDevice, FrameRateRepeatsFramesButTheClientPushesEachOnce) {
  NdiSimulatorConfig cfg = two_tools();
  cfg.frame_rate_hz = 100.0;  // polled far faster over loopback TCP: most BX replies repeat a frame
  auto sim = NdiSimulator::listen_tcp(cfg);
  const std::uint16_t port = sim->tcp_port();
  NdiClientConfig cc = client_config();
  cc.nominal_frame_rate_hz = 100.0;
  NdiClient client([port] { return std::make_unique<TcpStream>("127.0.0.1", port, 200); }, cc);
  client.start();
  const auto got = collect(client, 30);
  client.stop();
  for (const char* name : {"pointer", "reference"}) {
    SCOPED_TRACE(name);
    ASSERT_TRUE(got.count(name));
    const std::vector<TrackerSample>& v = got.at(name);
    ASSERT_GE(v.size(), 30u);
    for (std::size_t i = 1; i < v.size(); ++i) EXPECT_GT(v[i].device_frame, v[i - 1].device_frame) << i;
    for (const TrackerSample& s : v) EXPECT_DOUBLE_EQ(s.device_time_s, static_cast<double>(s.device_frame) / 100.0);
  }
  const NdiClientStats st = client.stats();
  // Decoded replies outnumber the distinct frames (duplicates happened) and were not pushed.
  EXPECT_GT(st.frames, static_cast<std::uint64_t>(sim->frame_number()));
  EXPECT_LE(st.samples, 2u * static_cast<std::uint64_t>(sim->frame_number()));
  EXPECT_EQ(st.dropped, 0u);
}

TEST(NdiDevice, MissingHandleGivesMissingSamples) {
  auto sim = NdiSimulator::listen_tcp(two_tools());
  auto client = tcp_client(sim->tcp_port());
  client->start();
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= 3; }));
  sim->set_missing(0x0A, true);
  const std::uint32_t after = sim->frame_number() + 1;
  bool missing_seen = false, reference_ok = false, back_ok = false;
  wait_until([&] {
    TrackerSample s;
    while (client->samples().try_pop(s)) {
      if (s.device_frame <= after) continue;
      const std::string name(s.name());
      if (name == "pointer" && s.status == ToolStatus::Missing) missing_seen = true;
      if (name == "pointer" && !missing_seen) ADD_FAILURE() << "pointer not missing at frame " << s.device_frame;
      if (name == "reference" && s.status == ToolStatus::Ok) reference_ok = true;
    }
    return missing_seen && reference_ok;
  });
  EXPECT_TRUE(missing_seen);
  EXPECT_TRUE(reference_ok);
  sim->set_missing(0x0A, false);
  const std::uint32_t back = sim->frame_number() + 1;
  wait_until([&] {
    TrackerSample s;
    while (client->samples().try_pop(s))
      if (std::string(s.name()) == "pointer" && s.device_frame > back && s.status == ToolStatus::Ok) back_ok = true;
    return back_ok;
  });
  EXPECT_TRUE(back_ok);
}

TEST(NdiDevice, PartialReplyIsCountedAndTrackingResumes) {
  auto sim = NdiSimulator::listen_tcp(two_tools());
  auto client = tcp_client(sim->tcp_port());
  client->start();
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= 5; }));
  sim->truncate_next_replies(1);
  ASSERT_TRUE(wait_until([&] { return client->stats().timeouts + client->stats().other_errors >= 1; }));
  const std::uint64_t frames = client->stats().frames;
  ASSERT_TRUE(wait_until([&] { return client->stats().frames >= frames + 10; }));
  const NdiClientStats st = client->stats();
  EXPECT_EQ(st.timeouts + st.other_errors, 1u);
  EXPECT_EQ(st.lost_contact, 0u);
  EXPECT_EQ(st.sessions, 1u);
}

// The benchmark's pipeline (bench/guide_pipeline.h), 20000 frames, not timed: nothing dropped and
// every maxilla frame evaluated exactly once, in order, with a valid reading.
TEST(NdiGuide, TwentyThousandFramesEndToEndDeliveredOnceInOrder) {
  og::bench::GuideRunOptions o;
  o.frames = 20'000;
  // Delivery, not timing, is checked here: on a loaded CI machine the consumer may be descheduled
  // for longer than the benchmark's 50 ms ring wait or the guide's 100 ms staleness limit.
  o.full_ring_wait_ms = 5'000;
  o.max_age_ns = 60'000'000'000;
  const og::bench::GuideRunResult r = og::bench::run_guide(o);
  EXPECT_EQ(r.client.dropped, 0u);
  EXPECT_EQ(r.evaluations, 20'000u);
  EXPECT_EQ(r.last_frame, 20'000u);
  EXPECT_EQ(r.out_of_order, 0u);
  EXPECT_EQ(r.head_out_of_order, 0u);
  EXPECT_EQ(r.valid_readings, 20'000u) << r.first_invalid_reason;
  EXPECT_EQ(r.client.crc_errors + r.client.timeouts + r.client.other_errors + r.client.lost_contact, 0u);
  EXPECT_EQ(r.latency_ns.size(), 20'000u);
  // The maxilla glides towards a pose that is not the plan: the discrepancy is non-trivial.
  EXPECT_GT(r.max_discrepancy_mm, 1.0);
}

}  // namespace
