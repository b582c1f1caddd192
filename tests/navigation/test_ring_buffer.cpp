// SpscRing and LatestPerTool: single-thread FIFO against std::deque, two-thread stress (order, sum,
// drop accounting), newest-per-tool against a brute-force scan.
//
// ThreadSanitizer: configure a separate build with
//   cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo
//     -DCMAKE_CXX_FLAGS=-fsanitize=thread -DCMAKE_EXE_LINKER_FLAGS=-fsanitize=thread   (one line)
//   ninja -C build-tsan og_navigation_tests
//   build-tsan/tests/og_navigation_tests --gtest_filter='SpscRing*:LatestPerTool*:TrackerSample*'
// or, without rebuilding engine/planning (this file needs only the ring):
//   g++ -std=c++20 -O1 -g -fsanitize=thread -Inavigation/include -I/usr/include/eigen3
//     tests/navigation/test_ring_buffer.cpp navigation/src/ring_buffer.cpp -lgtest_main -lgtest
//     -o /tmp/ring_tsan && /tmp/ring_tsan   (one line)
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <thread>

#include "navigation/ring_buffer.h"
#include "navigation/tracker_sample.h"

namespace {

using og::nav::LatestPerTool;
using og::nav::SpscRing;
using og::nav::ToolStatus;
using og::nav::TrackerSample;

TEST(TrackerSample, NameTruncatesAndTransformRoundTrips) {
  TrackerSample s;
  s.set_tool_name("pointer");
  EXPECT_EQ(s.name(), "pointer");
  const std::string long_name(40, 'x');
  s.set_tool_name(long_name);
  EXPECT_EQ(s.name(), std::string(31, 'x'));
  EXPECT_EQ(s.tool_name[31], '\0');

  // Row-major: element (r, c) at index 4r + c. Reference transform built by Eigen.
  const Eigen::Isometry3d T =
      Eigen::Translation3d(10.0, -20.0, 30.0) * Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized());
  s.set_T_tracker_tool(T.matrix());
  EXPECT_DOUBLE_EQ(s.T_tracker_tool[3], 10.0);
  EXPECT_DOUBLE_EQ(s.T_tracker_tool[7], -20.0);
  EXPECT_DOUBLE_EQ(s.T_tracker_tool[11], 30.0);
  EXPECT_DOUBLE_EQ(s.T_tracker_tool[1], T.matrix()(0, 1));
  EXPECT_DOUBLE_EQ(s.T_tracker_tool[4], T.matrix()(1, 0));
  EXPECT_TRUE(s.T_tracker_tool_matrix().isApprox(T.matrix(), 0.0));
  EXPECT_TRUE(TrackerSample{}.T_tracker_tool_matrix().isIdentity(0.0));
}

TEST(SpscRing, FullAndEmptySingleThread) {
  SpscRing<int, 8> ring;
  static_assert(SpscRing<int, 8>::capacity() == 8);
  int v = -1;
  EXPECT_FALSE(ring.try_pop(v));
  EXPECT_EQ(v, -1);
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(ring.try_push(i)) << i;
  EXPECT_EQ(ring.size_approx(), 8u);
  EXPECT_FALSE(ring.try_push(100));
  EXPECT_FALSE(ring.try_push(101));
  EXPECT_EQ(ring.dropped(), 2u);
  for (int i = 0; i < 8; ++i) {
    ASSERT_TRUE(ring.try_pop(v));
    EXPECT_EQ(v, i);
  }
  EXPECT_FALSE(ring.try_pop().has_value());
  EXPECT_EQ(ring.size_approx(), 0u);
  EXPECT_TRUE(ring.try_push(7));
  EXPECT_EQ(ring.try_pop().value_or(-1), 7);
}

TEST(SpscRing, RandomOperationsMatchDeque) {
  // Random push/pop mix across many wrap-arounds; std::deque bounded at 16 is the reference.
  SpscRing<std::uint32_t, 16> ring;
  std::deque<std::uint32_t> ref;
  std::mt19937 rng(12345);
  std::uint32_t next = 0;
  std::uint64_t ref_drops = 0;
  for (int step = 0; step < 200000; ++step) {
    if (rng() % 100 < 55) {
      const bool ok = ring.try_push(next);
      const bool ref_ok = ref.size() < 16;
      ASSERT_EQ(ok, ref_ok) << step;
      if (ref_ok) ref.push_back(next);
      else ++ref_drops;
      ++next;
    } else {
      std::uint32_t v = 0;
      const bool ok = ring.try_pop(v);
      ASSERT_EQ(ok, !ref.empty()) << step;
      if (ok) {
        ASSERT_EQ(v, ref.front()) << step;
        ref.pop_front();
      }
    }
    ASSERT_EQ(ring.size_approx(), ref.size());
  }
  EXPECT_EQ(ring.dropped(), ref_drops);
  EXPECT_GT(ref_drops, 0u);  // the mix did reach "full"
}

constexpr std::uint64_t kStressCount = 5'000'000;

TEST(SpscRing, TwoThreadsRetryingProducerKeepsOrderAndSum) {
  auto ring = std::make_unique<SpscRing<std::uint64_t, 1024>>();
  std::thread producer([&] {
    for (std::uint64_t i = 1; i <= kStressCount; ++i) {
      while (!ring->try_push(i)) std::this_thread::yield();
    }
  });
  std::uint64_t sum = 0, count = 0, prev = 0, order_errors = 0;
  while (count < kStressCount) {
    std::uint64_t v = 0;
    if (!ring->try_pop(v)) {
      std::this_thread::yield();
      continue;
    }
    if (v != prev + 1) ++order_errors;
    prev = v;
    sum += v;
    ++count;
  }
  producer.join();
  EXPECT_EQ(order_errors, 0u);
  EXPECT_EQ(prev, kStressCount);
  EXPECT_EQ(sum, kStressCount * (kStressCount + 1) / 2);  // closed form
  std::uint64_t extra = 0;
  EXPECT_FALSE(ring->try_pop(extra));
}

TEST(SpscRing, TwoThreadsDroppingProducerAccountsForEverySample) {
  // Small ring and a slow-ish consumer so that drops really happen.
  auto ring = std::make_unique<SpscRing<std::uint64_t, 64>>();
  std::atomic<bool> done{false};
  std::uint64_t accepted = 0;
  std::uint64_t accepted_sum = 0;
  std::thread producer([&] {
    for (std::uint64_t i = 1; i <= kStressCount; ++i) {
      if (ring->try_push(i)) {
        ++accepted;
        accepted_sum += i;
      }
    }
    done.store(true, std::memory_order_release);
  });
  std::uint64_t popped = 0, sum = 0, prev = 0, order_errors = 0;
  for (;;) {
    const bool finished = done.load(std::memory_order_acquire);  // read before the last drain
    std::uint64_t v = 0;
    bool any = false;
    while (ring->try_pop(v)) {
      any = true;
      if (v <= prev) ++order_errors;  // strictly increasing subsequence
      prev = v;
      sum += v;
      ++popped;
    }
    if (finished && !any) break;
    if (!any) std::this_thread::yield();
  }
  producer.join();
  EXPECT_EQ(order_errors, 0u);
  EXPECT_EQ(popped + ring->dropped(), kStressCount);
  EXPECT_EQ(popped, accepted);
  EXPECT_EQ(sum, accepted_sum);
  RecordProperty("dropped", std::to_string(ring->dropped()));
}

TrackerSample make_sample(const std::string& tool, std::int64_t host_ns, std::uint64_t frame) {
  TrackerSample s;
  s.set_tool_name(tool);
  s.host_time_ns = host_ns;
  s.device_frame = frame;
  s.status = ToolStatus::Ok;
  return s;
}

TEST(LatestPerTool, KeepsNewestPerToolAgainstBruteForce) {
  const std::string tools[] = {"pointer", "reference_skull", "splint", "maxilla"};
  std::mt19937 rng(7);
  std::vector<TrackerSample> all;
  for (std::uint64_t f = 0; f < 3000; ++f) {
    // Host times jitter, so arrival order is not time order: an older sample must not win.
    const std::int64_t t = static_cast<std::int64_t>(f) * 1000 + static_cast<std::int64_t>(rng() % 5000);
    all.push_back(make_sample(tools[rng() % 3], t, f));  // "maxilla" never appears
  }
  auto ring = std::make_unique<SpscRing<TrackerSample, 256>>();
  LatestPerTool table;
  std::size_t next = 0, drained = 0;
  while (next < all.size()) {
    for (int k = 0; k < 100 && next < all.size(); ++k) ASSERT_TRUE(ring->try_push(all[next++]));
    for (TrackerSample s; ring->try_pop(s); ++drained) table.update(s);  // one "frame"
  }
  EXPECT_EQ(drained, all.size());
  EXPECT_EQ(table.size(), 3u);

  const std::int64_t now_ns = 5'000'000;
  std::map<std::string, TrackerSample> brute;
  for (const TrackerSample& s : all) {
    auto it = brute.find(std::string(s.name()));
    if (it == brute.end() || s.host_time_ns >= it->second.host_time_ns) brute[std::string(s.name())] = s;
  }
  for (const auto& [name, s] : brute) {
    const auto r = table.find(name, now_ns);
    ASSERT_TRUE(r.has_value()) << name;
    EXPECT_EQ(r->sample.device_frame, s.device_frame) << name;
    EXPECT_EQ(r->sample.host_time_ns, s.host_time_ns) << name;
    EXPECT_EQ(r->age_ns, now_ns - s.host_time_ns) << name;
  }
  EXPECT_FALSE(table.find("maxilla", now_ns).has_value());

  const auto every = table.all(now_ns);
  ASSERT_EQ(every.size(), 3u);
  EXPECT_EQ(every[0].sample.name(), "pointer");
  EXPECT_EQ(every[1].sample.name(), "reference_skull");
  EXPECT_EQ(every[2].sample.name(), "splint");

  table.clear();
  EXPECT_EQ(table.size(), 0u);
}

TEST(LatestPerTool, OlderSampleDoesNotReplaceNewer) {
  LatestPerTool table;
  table.update(make_sample("pointer", 2000, 2));
  table.update(make_sample("pointer", 1000, 1));
  ASSERT_TRUE(table.find("pointer", 2500).has_value());
  EXPECT_EQ(table.find("pointer", 2500)->sample.device_frame, 2u);
  EXPECT_EQ(table.find("pointer", 2500)->age_ns, 500);
  table.update(make_sample("pointer", 2000, 3));  // tie: later arrival wins
  EXPECT_EQ(table.find("pointer", 2500)->sample.device_frame, 3u);
}

}  // namespace
