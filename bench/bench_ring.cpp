// SpscRing<TrackerSample, 1024> between two threads: throughput (samples/s, producer retrying when
// full) and push->pop latency (producer stamps host_time_ns from steady_clock just before the
// push, consumer subtracts on pop), both saturated (latency includes queueing in a full ring) and
// paced (one sample every ~2 us, so the ring is nearly empty: the hand-over latency itself).
// A std::mutex + std::deque queue runs the same saturated loop as a baseline.
//   build/bench/og_bench_ring [samples, default 2000000]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "navigation/ring_buffer.h"
#include "navigation/tracker_sample.h"

namespace {

using og::nav::host_now_ns;
using og::nav::SpscRing;
using og::nav::TrackerSample;

/// The baseline: a locked deque bounded like the ring.
struct MutexQueue {
  std::mutex m;
  std::deque<TrackerSample> q;
  bool try_push(const TrackerSample& s) {
    std::lock_guard<std::mutex> lock(m);
    if (q.size() >= 1024) return false;
    q.push_back(s);
    return true;
  }
  bool try_pop(TrackerSample& s) {
    std::lock_guard<std::mutex> lock(m);
    if (q.empty()) return false;
    s = q.front();
    q.pop_front();
    return true;
  }
};

struct Result {
  double samples_per_s = 0.0;
  double p50_ns = 0.0, p99_ns = 0.0, max_ns = 0.0;
  std::uint64_t retries = 0;
};

template <typename Queue>
Result run(Queue& queue, std::size_t count, std::int64_t pace_ns) {
  std::vector<std::int64_t> latency_ns(count);
  std::uint64_t retries = 0;
  const std::int64_t t0 = host_now_ns();
  std::thread producer([&] {
    TrackerSample s;
    s.set_tool_name("pointer");
    std::int64_t next_ns = host_now_ns();
    for (std::size_t i = 0; i < count; ++i) {
      if (pace_ns > 0) {
        while (host_now_ns() < next_ns) {
        }
        next_ns += pace_ns;
      }
      s.device_frame = i;
      s.host_time_ns = host_now_ns();
      while (!queue.try_push(s)) {
        ++retries;
        std::this_thread::yield();
      }
    }
  });
  TrackerSample s;
  for (std::size_t n = 0; n < count;) {
    if (!queue.try_pop(s)) continue;
    latency_ns[n++] = host_now_ns() - s.host_time_ns;
  }
  const std::int64_t t1 = host_now_ns();
  producer.join();
  std::sort(latency_ns.begin(), latency_ns.end());
  Result r;
  r.samples_per_s = static_cast<double>(count) / (static_cast<double>(t1 - t0) * 1e-9);
  r.p50_ns = static_cast<double>(latency_ns[count / 2]);
  r.p99_ns = static_cast<double>(latency_ns[count * 99 / 100]);
  r.max_ns = static_cast<double>(latency_ns.back());
  r.retries = retries;
  return r;
}

void print(const char* what, const Result& r) {
  std::printf("%-34s %12.0f samples/s   latency p50 %9.0f ns  p99 %10.0f ns  max %11.0f ns  (full-retries %llu)\n",
              what, r.samples_per_s, r.p50_ns, r.p99_ns, r.max_ns, static_cast<unsigned long long>(r.retries));
}

}  // namespace

int main(int argc, char** argv) {
  const std::size_t count = argc > 1 ? static_cast<std::size_t>(std::strtoull(argv[1], nullptr, 10)) : 2'000'000;
  if (count == 0) return 2;
  std::printf("og_bench_ring: %zu TrackerSample (%zu bytes), %u hardware threads\n", count, sizeof(TrackerSample),
              std::thread::hardware_concurrency());
  {
    auto ring = std::make_unique<SpscRing<TrackerSample, 1024>>();
    print("SpscRing<1024> saturated", run(*ring, count, 0));
  }
  {
    auto ring = std::make_unique<SpscRing<TrackerSample, 1024>>();
    print("SpscRing<1024> paced 2 us", run(*ring, std::min<std::size_t>(count, 200'000), 2000));
  }
  {
    MutexQueue q;
    print("mutex+deque saturated (baseline)", run(q, count, 0));
  }
  {
    MutexQueue q;
    print("mutex+deque paced 2 us (baseline)", run(q, std::min<std::size_t>(count, 200'000), 2000));
  }
  return 0;
}
