#pragma once
// Progress of a long job, written by the worker and read by whoever shows it (a terminal bar, the
// UI's progress bar). Lock-free; safe to read from any thread.
#include <atomic>

namespace og {

struct Progress {
  std::atomic<float> fraction{0.0f};   ///< 0..1
  std::atomic<bool> cancel{false};     ///< set by the reader to ask the worker to stop early

  void set(float f) { fraction.store(f, std::memory_order_relaxed); }
  float get() const { return fraction.load(std::memory_order_relaxed); }
};

}  // namespace og
