// Tracker-sample recordings: bit-exact round trip, strict reading with the line and field named,
// a truncated last line tolerated, and replay as fast as possible and at recorded speed.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../engine/test_support.h"
#include "engine/error.h"
#include "engine/file_io.h"
#include "navigation/recording.h"

namespace {

using og::nav::ReplayPace;
using og::nav::ToolStatus;
using og::nav::TrackerSample;

// Samples with awkward doubles (random bits of full precision, subnormal, huge, negative zero).
std::vector<TrackerSample> awkward_samples(std::size_t n) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1000.0, 1000.0);
  std::vector<TrackerSample> v;
  const ToolStatus statuses[] = {ToolStatus::Ok, ToolStatus::Missing, ToolStatus::OutOfVolume,
                                 ToolStatus::PartiallyOutOfVolume, ToolStatus::Disabled};
  for (std::size_t i = 0; i < n; ++i) {
    TrackerSample s;
    s.set_tool_name(i % 2 ? "probe" : "reference \"ref\"\\1");
    for (auto& x : s.T_tracker_tool) x = u(rng) / 3.0;
    s.T_tracker_tool[15] = 1.0;
    s.device_frame = i == 0 ? std::numeric_limits<std::uint64_t>::max() : 1000 + i;
    s.device_time_s = 1.0 / 3.0 + static_cast<double>(i) * 0.016666666666666666;
    s.host_time_ns = i == 1 ? std::numeric_limits<std::int64_t>::min() : 123456789012345 + static_cast<std::int64_t>(i) * 16666667;
    s.status = statuses[i % 5];
    s.marker_rms_mm = u(rng) * 1e-3;
    v.push_back(s);
  }
  v[0].T_tracker_tool[3] = 4.9406564584124654e-324;  // subnormal
  v[0].T_tracker_tool[7] = -0.0;
  v[0].T_tracker_tool[11] = 1.7976931348623157e308;
  v[1].T_tracker_tool[0] = std::numeric_limits<double>::quiet_NaN();
  v[1].T_tracker_tool[1] = std::numeric_limits<double>::infinity();
  v[1].T_tracker_tool[2] = -std::numeric_limits<double>::infinity();
  return v;
}

void write_recording(const std::string& path, const std::vector<TrackerSample>& samples) {
  og::nav::RecordingWriter w(path, "unit test");
  for (const auto& s : samples) w.write(s);
  w.close();
}

std::string message_of(const std::string& path) {
  try {
    og::nav::read_recording(path);
  } catch (const og::IoError& e) {
    return e.what();
  }
  return "(no error)";
}

const std::string kHeader = R"({"format":"orthoguide-tracker-recording","version":1,"source":"x"})";
const std::string kGood =
    R"({"tool":"p","T":[1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1],"status":"ok","device_frame":1,"device_time_s":0.5,"host_time_ns":10,"rms_mm":0.1})";

}  // namespace

TEST(Recording, RoundTripIsBitExact) {
  og::test::TempFolder dir;
  const std::string path = (dir.path() / "rec.jsonl").string();
  const auto samples = awkward_samples(50);
  write_recording(path, samples);
  const auto r = og::nav::read_recording(path);
  EXPECT_EQ(r.source, "unit test");
  EXPECT_EQ(r.version, 1);
  EXPECT_FALSE(r.truncated_last_line);
  ASSERT_EQ(r.samples.size(), samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    // Whole-struct byte comparison: every double bit pattern (NaN payload aside), name padding, ints.
    TrackerSample a = samples[i], b = r.samples[i];
    if (i == 1) {
      EXPECT_TRUE(std::isnan(b.T_tracker_tool[0]));
      a.T_tracker_tool[0] = b.T_tracker_tool[0] = 0.0;
    }
    EXPECT_EQ(std::memcmp(&a.tool_name, &b.tool_name, sizeof a.tool_name), 0) << i;
    EXPECT_EQ(std::memcmp(a.T_tracker_tool.data(), b.T_tracker_tool.data(), sizeof(double) * 16), 0) << i;
    EXPECT_EQ(std::memcmp(&a.device_time_s, &b.device_time_s, sizeof(double)), 0) << i;
    EXPECT_EQ(std::memcmp(&a.marker_rms_mm, &b.marker_rms_mm, sizeof(double)), 0) << i;
    EXPECT_EQ(a.device_frame, b.device_frame);
    EXPECT_EQ(a.host_time_ns, b.host_time_ns);
    EXPECT_EQ(a.status, b.status);
  }
  EXPECT_TRUE(std::signbit(r.samples[0].T_tracker_tool[7]));
  // One header line plus one line per sample, each newline-terminated.
  const std::string text = og::read_whole_file(path);
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 51);
}

TEST(Recording, EachLineIsOnDiskBeforeTheNextWrite) {
  og::test::TempFolder dir;
  const std::string path = (dir.path() / "live.jsonl").string();
  og::nav::RecordingWriter w(path, "live");
  const auto samples = awkward_samples(3);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    w.write(samples[i]);
    // Read by a second reader while the writer is still open: no buffering in between.
    const auto r = og::nav::read_recording(path);
    EXPECT_EQ(r.samples.size(), i + 1);
    EXPECT_FALSE(r.truncated_last_line);
  }
  EXPECT_EQ(w.samples_written(), 3u);
  w.close();
  EXPECT_THROW(w.write(samples[0]), og::IoError);
}

TEST(Recording, MalformedLinesAreNamedByLineAndField) {
  og::test::TempFolder dir;
  const std::string path = (dir.path() / "bad.jsonl").string();
  struct Case {
    std::string line2;
    std::string expected;
  };
  auto with = [](const std::string& from, const std::string& to) {
    std::string s = kGood;
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  const std::vector<Case> cases = {
      {"{not json", "line 3: not valid JSON"},
      {with(R"("status":"ok")", R"("status":"lost")"), "line 3: field 'status' has unknown value 'lost'"},
      {with(R"("T":[1,0,)", R"("T":[0,)"), "line 3: field 'T' is not an array of 16 numbers"},
      {with(R"("T":[1,)", R"("T":["x",)"), "line 3: field 'T' is not a number"},
      {with(R"("device_frame":1)", R"("device_frame":-1)"), "line 3: field 'device_frame' is not a non-negative integer"},
      {with(R"("host_time_ns":10)", R"("host_time_ns":1.5)"), "line 3: field 'host_time_ns' is not an integer"},
      {with(R"(,"rms_mm":0.1)", ""), "line 3: missing field 'rms_mm'"},
      {with(R"("rms_mm":0.1)", R"("rms_mm":0.1,"extra":1)"), "line 3: unknown field 'extra'"},
      {with(R"("tool":"p")", R"("tool":"0123456789012345678901234567890123")"), "line 3: field 'tool' is longer than 31 bytes"},
      {"", "line 3: empty line"},
  };
  for (const auto& c : cases) {
    og::test::write_bytes(path, kHeader + "\n" + kGood + "\n" + c.line2 + "\n" + kGood + "\n");
    EXPECT_EQ(message_of(path), path + ": " + c.expected) << c.line2;
  }
  og::test::write_bytes(path, R"({"format":"other","version":1,"source":"x"})" "\n");
  EXPECT_EQ(message_of(path), path + ": line 1: field 'format' is not 'orthoguide-tracker-recording'");
  og::test::write_bytes(path, R"({"format":"orthoguide-tracker-recording","version":2,"source":"x"})" "\n");
  EXPECT_EQ(message_of(path), path + ": line 1: field 'version' is 2, newer than this program reads (1)");
  og::test::write_bytes(path, "");
  EXPECT_EQ(message_of(path), path + ": empty file (no header line)");
  // A bad line in the middle is an error even when it is unterminated... only at the end is it tolerated.
  og::test::write_bytes(path, kHeader + "\n" + kGood.substr(0, 20) + "\n" + kGood + "\n");
  EXPECT_EQ(message_of(path), path + ": line 2: not valid JSON");
}

TEST(Recording, TruncatedLastLineIsDroppedWithAFlag) {
  og::test::TempFolder dir;
  const std::string path = (dir.path() / "cut.jsonl").string();
  const auto samples = awkward_samples(4);
  write_recording(path, samples);
  std::string text = og::read_whole_file(path);
  // Cut inside the last line at every position: the first three samples always survive.
  const std::size_t last_start = text.rfind('\n', text.size() - 2) + 1;
  for (std::size_t cut = last_start + 1; cut < text.size() - 1; cut += 7) {
    og::test::write_bytes(path, text.substr(0, cut));
    const auto r = og::nav::read_recording(path);
    EXPECT_TRUE(r.truncated_last_line) << cut;
    EXPECT_EQ(r.samples.size(), 3u) << cut;
  }
  // Complete JSON but no newline (cut exactly before '\n'): kept, not flagged.
  og::test::write_bytes(path, text.substr(0, text.size() - 1));
  const auto r = og::nav::read_recording(path);
  EXPECT_FALSE(r.truncated_last_line);
  EXPECT_EQ(r.samples.size(), 4u);
  // A cut header is not tolerated (nothing would identify the file).
  og::test::write_bytes(path, kHeader.substr(0, 10));
  EXPECT_EQ(message_of(path), path + ": line 1: not valid JSON");
}

TEST(Recording, WriterReportsAnUncreatableFile) {
  og::test::TempFolder dir;
  const std::string path = (dir.path() / "no" / "such" / "rec.jsonl").string();
  try {
    og::nav::RecordingWriter w(path, "x");
    FAIL() << "no error";
  } catch (const og::IoError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": cannot create (No such file or directory)");
  }
}

TEST(Recording, ReplayAsFastAsPossibleDeliversAllInOrder) {
  const auto samples = awkward_samples(20);
  std::vector<TrackerSample> got;
  const std::size_t n = og::nav::replay(samples, ReplayPace::AsFastAsPossible, [&](const TrackerSample& s) { got.push_back(s); });
  EXPECT_EQ(n, 20u);
  ASSERT_EQ(got.size(), 20u);
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(std::memcmp(&got[i], &samples[i], sizeof(TrackerSample)), 0) << i;
  // Stop flag already set: nothing delivered.
  std::atomic<bool> stop{true};
  EXPECT_EQ(og::nav::replay(samples, ReplayPace::Recorded, [](const TrackerSample&) {}, &stop), 0u);
}

TEST(Recording, ReplayAtRecordedSpeedKeepsTheSpacing) {
  // 11 samples 20 ms apart: 200 ms recorded span.
  std::vector<TrackerSample> samples(11);
  for (std::size_t i = 0; i < samples.size(); ++i) samples[i].host_time_ns = 5'000'000'000 + static_cast<std::int64_t>(i) * 20'000'000;
  std::vector<std::int64_t> arrival_ns;
  const auto t0 = og::nav::host_now_ns();
  og::nav::replay(samples, ReplayPace::Recorded, [&](const TrackerSample&) { arrival_ns.push_back(og::nav::host_now_ns() - t0); });
  ASSERT_EQ(arrival_ns.size(), 11u);
  // Loose: never early (a sample is due 20 ms * i after the start), total at least 0.9 x span.
  for (std::size_t i = 0; i < arrival_ns.size(); ++i) EXPECT_GE(arrival_ns[i], static_cast<std::int64_t>(i) * 20'000'000 * 9 / 10) << i;
  EXPECT_GE(arrival_ns.back(), 200'000'000 * 9 / 10);
}

TEST(Recording, ReplayStopsWithinASleep) {
  std::vector<TrackerSample> samples(2);
  samples[1].host_time_ns = 60'000'000'000;  // one minute later
  std::atomic<bool> stop{false};
  std::size_t n = 0;
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    stop = true;
  });
  n = og::nav::replay(samples, ReplayPace::Recorded, [](const TrackerSample&) {}, &stop);
  stopper.join();
  EXPECT_EQ(n, 1u);  // returned without waiting for the minute (the test would time out otherwise)
}
