#include <gtest/gtest.h>

#include <atomic>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "engine/parallel.h"

TEST(ParallelFor, VisitsEveryIndexExactlyOnce) {
  for (int threads : {1, 2, 3}) {
    std::vector<std::atomic<int>> seen(1001);
    og::parallel_for(1001, 7, threads, [&](long b, long e) {
      for (long i = b; i < e; ++i) seen[size_t(i)]++;
    });
    for (auto& s : seen) ASSERT_EQ(s.load(), 1);
  }
}

TEST(ParallelFor, RethrowsTheWorkersException) {
  EXPECT_THROW(og::parallel_for(100, 1, 2, [](long b, long) {
                 if (b == 50) throw std::runtime_error("boom");
               }),
               std::runtime_error);
}
