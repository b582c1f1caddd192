// parse_source_spec, open_source and ReplaySource (navigation/tracker_source.h, replay_source.h).
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>

#include "engine/error.h"
#include "engine/file_io.h"
#include "navigation/recording.h"
#include "navigation/replay_source.h"
#include "navigation/tracker_source.h"

namespace {

using og::nav::parse_source_spec;
using og::nav::SourceSpec;

std::string error_of(const std::string& text) {
  try {
    parse_source_spec(text);
  } catch (const og::ArgumentError& e) {
    return e.what();
  }
  return "";
}

TEST(SourceSpec, AcceptsEveryForm) {
  SourceSpec s = parse_source_spec("ndi-serial:/dev/ttyUSB0");
  EXPECT_EQ(s.kind, SourceSpec::Kind::NdiSerial);
  EXPECT_EQ(s.path, "/dev/ttyUSB0");
  s = parse_source_spec("ndi-tcp:192.168.1.10");
  EXPECT_EQ(s.kind, SourceSpec::Kind::NdiTcp);
  EXPECT_EQ(s.host, "192.168.1.10");
  EXPECT_EQ(s.port, 8765);
  s = parse_source_spec("ndi-tcp:vega.local:9000");
  EXPECT_EQ(s.host, "vega.local");
  EXPECT_EQ(s.port, 9000);
  s = parse_source_spec("igtl:localhost");
  EXPECT_EQ(s.kind, SourceSpec::Kind::Igtl);
  EXPECT_EQ(s.host, "localhost");
  EXPECT_EQ(s.port, 18944);
  s = parse_source_spec("igtl:127.0.0.1:1");
  EXPECT_EQ(s.port, 1);
  s = parse_source_spec("igtl:[::1]:65535");
  EXPECT_EQ(s.host, "::1");
  EXPECT_EQ(s.port, 65535);
  s = parse_source_spec("igtl:[fe80::1]");
  EXPECT_EQ(s.host, "fe80::1");
  EXPECT_EQ(s.port, 18944);
  s = parse_source_spec("replay:rec/a:b.jsonl");
  EXPECT_EQ(s.kind, SourceSpec::Kind::Replay);
  EXPECT_EQ(s.path, "rec/a:b.jsonl");
}

TEST(SourceSpec, EveryErrorNamesTheText) {
  const struct {
    const char* text;
    const char* problem;
  } cases[] = {
      {"", "no scheme"},
      {"/dev/ttyUSB0", "no scheme"},
      {"serial:/dev/ttyUSB0", "unknown scheme 'serial'"},
      {"ndi-serial:", "empty device path"},
      {"replay:", "empty recording path"},
      {"ndi-tcp:", "empty host"},
      {"ndi-tcp::8765", "empty host"},
      {"igtl:host:", "port '' is not a number in 1..65535"},
      {"igtl:host:0", "port '0' is not a number in 1..65535"},
      {"igtl:host:65536", "port '65536' is not a number in 1..65535"},
      {"igtl:host:12ab", "port '12ab' is not a number in 1..65535"},
      {"igtl:host:-1", "port '-1' is not a number in 1..65535"},
      {"ndi-tcp:fe80::1:8765", "an IPv6 host needs brackets"},
      {"igtl:[::1", "unterminated '['"},
      {"igtl:[::1]x", "expected ':PORT' after ']'"},
  };
  for (const auto& c : cases) {
    const std::string e = error_of(c.text);
    EXPECT_NE(e.find(std::string("source '") + c.text + "'"), std::string::npos) << c.text << " -> " << e;
    EXPECT_NE(e.find(c.problem), std::string::npos) << c.text << " -> " << e;
    EXPECT_NE(e.find("accepted: ndi-serial:DEVICE"), std::string::npos) << e;
  }
}

TEST(OpenSource, DescriptionsAndErrors) {
  og::nav::SourceOptions o;
  auto ndi = og::nav::open_source(parse_source_spec("ndi-tcp:127.0.0.1:9"), o);
  EXPECT_EQ(ndi->description(), "ndi-tcp:127.0.0.1:9");
  EXPECT_EQ(ndi->state(), og::nav::SourceState::Idle);
  auto serial = og::nav::open_source(parse_source_spec("ndi-serial:/dev/does-not-exist"), o);
  EXPECT_EQ(serial->description(), "ndi-serial:/dev/does-not-exist");
  // An absent device shows as lost contact naming it (opened on the I/O thread).
  serial->start();
  for (int i = 0; i < 200 && serial->last_error().empty(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_NE(serial->last_error().find("/dev/does-not-exist"), std::string::npos) << serial->last_error();
  serial->stop();
  EXPECT_THROW(og::nav::open_source(parse_source_spec("replay:/no/such/recording.jsonl"), o), og::IoError);
  o.rom_files = {{"probe", "/no/such/probe.rom"}};
  try {
    og::nav::open_source(parse_source_spec("ndi-tcp:127.0.0.1"), o);
    ADD_FAILURE() << "no error";
  } catch (const og::IoError& e) {
    EXPECT_NE(std::string(e.what()).find("/no/such/probe.rom"), std::string::npos) << e.what();
  }
  try {
    og::nav::open_source(parse_source_spec("igtl:127.0.0.1"), o);
    ADD_FAILURE() << "no error";
  } catch (const og::ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("only apply to NDI"), std::string::npos) << e.what();
  }
}

// A recording of `n` samples of two tools, host times 1 ms apart.
std::string make_recording(const std::string& name, int n) {
  const std::string path = (std::filesystem::path(::testing::TempDir()) / name).string();
  // The lines written in one go (RecordingWriter syncs each line, which is slow for thousands).
  std::string text = "{\"format\":\"orthoguide-tracker-recording\",\"version\":1,\"source\":\"test\"}\n";
  for (int i = 0; i < n; ++i) {
    og::nav::TrackerSample s;
    s.set_tool_name(i % 2 ? "b" : "a");
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m(0, 3) = 0.1 * i + 1.0 / 3.0;
    m(2, 3) = -1500.0 - 1e-7 * i;
    s.set_T_tracker_tool(m);
    s.device_frame = static_cast<std::uint64_t>(i / 2 + 1);
    s.device_time_s = i * 0.0005;
    s.host_time_ns = 1'000'000'000 + std::int64_t{i} * 1'000'000;
    s.status = og::nav::ToolStatus::Ok;
    text += og::nav::recording_line(s) + "\n";
  }
  og::write_file_atomic(path, text);
  return path;
}

TEST(ReplaySource, AsFastAsPossibleNeverDropsAndKeepsEverythingButHostTime) {
  // More samples than the ring holds, and a consumer that starts late: nothing may be dropped.
  const int n = 3000;
  const std::string path = make_recording("replay_fast.jsonl", n);
  const og::nav::Recording rec = og::nav::read_recording(path);
  og::nav::ReplayOptions o;
  o.pace = og::nav::ReplayPace::AsFastAsPossible;
  og::nav::ReplaySource src(path, o);
  EXPECT_EQ(src.description(), "replay:" + path);
  const std::int64_t t_start = og::nav::host_now_ns();
  src.start();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::vector<og::nav::TrackerSample> got;
  og::nav::TrackerSample s;
  for (int spin = 0; spin < 20000 && static_cast<int>(got.size()) < n; ++spin) {
    while (src.samples().try_pop(s)) got.push_back(s);
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  ASSERT_EQ(static_cast<int>(got.size()), n);
  for (int i = 0; i < 100 && src.state() != og::nav::SourceState::Finished; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(src.state(), og::nav::SourceState::Finished);
  EXPECT_EQ(src.source_stats().dropped, 0u);
  EXPECT_EQ(src.samples().dropped(), 0u);
  for (int i = 0; i < n; ++i) {
    const auto& r = rec.samples[static_cast<std::size_t>(i)];
    const auto& g = got[static_cast<std::size_t>(i)];
    EXPECT_EQ(g.name(), r.name());
    EXPECT_EQ(0, std::memcmp(g.T_tracker_tool.data(), r.T_tracker_tool.data(), sizeof(double) * 16)) << i;
    EXPECT_EQ(g.device_frame, r.device_frame);
    EXPECT_EQ(g.device_time_s, r.device_time_s);
    EXPECT_EQ(g.status, r.status);
    EXPECT_GE(g.host_time_ns, t_start);  // re-stamped on this host's clock
  }
}

TEST(ReplaySource, RecordedPaceFiltersToolsAndCanKeepHostTimes) {
  const std::string path = make_recording("replay_paced.jsonl", 60);  // 59 ms of recording
  og::nav::ReplayOptions o;
  o.pace = og::nav::ReplayPace::Recorded;
  o.tool_names = {"b"};
  o.restamp_host_time = false;
  og::nav::ReplaySource src(path, o);
  const auto t0 = std::chrono::steady_clock::now();
  src.start();
  while (src.state() != og::nav::SourceState::Finished &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5))
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  // Tool "b" runs from 1 ms to 59 ms of the recording: the pace makes the replay last at least
  // 58 ms (a lower bound only: sleeping never ends early).
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(58));
  og::nav::TrackerSample s;
  int count = 0;
  while (src.samples().try_pop(s)) {
    EXPECT_EQ(s.name(), "b");
    EXPECT_EQ(s.host_time_ns, 1'000'000'000 + (2 * count + 1) * 1'000'000);
    ++count;
  }
  EXPECT_EQ(count, 30);
  src.stop();
  EXPECT_EQ(src.state(), og::nav::SourceState::Finished);
}

TEST(ReplaySource, StopEndsALongReplay) {
  const std::string path = make_recording("replay_stop.jsonl", 4000);  // 4 s at recorded pace
  og::nav::ReplaySource src(path, {});
  src.start();
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  src.stop();  // returns: the replay checks the flag within its sleeps
  EXPECT_EQ(src.state(), og::nav::SourceState::Stopped);
  EXPECT_LT(src.source_stats().samples, 4000u);
}

}  // namespace
