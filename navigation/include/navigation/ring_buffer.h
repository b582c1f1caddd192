#pragma once
// Lock-free single-producer / single-consumer ring (the tracker thread pushes, the UI/navigation
// thread pops), and the consumer-side table of the newest sample per tool.
//
// Memory ordering. Indices run free (never wrapped; slot = index & (N - 1)), so the ring holds N
// elements (capacity() == N, not N - 1): empty when tail == head, full when tail - head == N.
//  * Producer: writes the slot, then tail_.store(release). The consumer's tail_.load(acquire)
//    therefore sees the slot's contents complete.
//  * Consumer: copies the slot out, then head_.store(release). The producer's head_.load(acquire)
//    therefore never lets it overwrite a slot the consumer is still reading.
//  * Each side reads its own index relaxed (only it writes it) and caches the other side's index,
//    re-reading it (acquire) only when the cached value says full/empty.
// head_, tail_ and the two caches sit on separate 64-byte cache lines (no false sharing).
// Exactly one thread may call the producer functions and one the consumer functions.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>
#include <type_traits>
#include <vector>

#include "navigation/tracker_sample.h"

namespace og::nav {

/// Cache-line size assumed for padding (x86-64 and most ARM64 cores).
inline constexpr std::size_t kCacheLineBytes = 64;

/// Bounded lock-free SPSC queue of N (a power of two) trivially copyable T.
template <typename T, std::size_t N>
class SpscRing {
  static_assert(N >= 2 && (N & (N - 1)) == 0, "SpscRing: N must be a power of two >= 2");
  static_assert(std::is_trivially_copyable_v<T>, "SpscRing: T must be trivially copyable");

 public:
  /// Elements the ring holds when full (N: free-running indices need no empty slot).
  static constexpr std::size_t capacity() noexcept { return N; }

  /// Producer: appends `value`; never blocks. Returns false (and counts a drop) when full.
  bool try_push(const T& value) noexcept {
    const std::size_t tail = tail_.load(std::memory_order_relaxed);
    if (tail - head_cache_ == N) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail - head_cache_ == N) {
        dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        return false;
      }
    }
    slots_[tail & (N - 1)] = value;
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  /// Consumer: moves the oldest element into `out`. Returns false when empty (`out` untouched).
  bool try_pop(T& out) noexcept {
    const std::size_t head = head_.load(std::memory_order_relaxed);
    if (head == tail_cache_) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (head == tail_cache_) return false;
    }
    out = slots_[head & (N - 1)];
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  /// Consumer: the oldest element, or nullopt when empty.
  std::optional<T> try_pop() noexcept {
    T out{};
    if (!try_pop(out)) return std::nullopt;
    return out;
  }

  /// Number of failed try_push calls so far (any thread; relaxed, may lag by a few).
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }

  /// Elements queued now (exact when both sides are idle; a snapshot otherwise).
  std::size_t size_approx() const noexcept {
    const std::size_t head = head_.load(std::memory_order_acquire);
    const std::size_t tail = tail_.load(std::memory_order_acquire);
    return tail - head;
  }

 private:
  alignas(kCacheLineBytes) std::atomic<std::size_t> head_{0};  // next to pop; written by consumer
  alignas(kCacheLineBytes) std::size_t tail_cache_ = 0;         // consumer's copy of tail_
  alignas(kCacheLineBytes) std::atomic<std::size_t> tail_{0};   // next to push; written by producer
  alignas(kCacheLineBytes) std::size_t head_cache_ = 0;         // producer's copy of head_
  std::atomic<std::uint64_t> dropped_{0};                       // written by producer only
  alignas(kCacheLineBytes) std::array<T, N> slots_{};
};

/// A tool's newest sample and its age.
struct ToolReading {
  /// The newest sample of the tool.
  TrackerSample sample;
  /// now_ns - sample.host_time_ns (negative if `now` precedes the sample).
  std::int64_t age_ns = 0;
};

/// Consumer-side table: the newest sample per tool name (newest = largest host_time_ns; on a tie
/// the later update wins). No allocation once every tool has been seen. The guidance session keeps
/// one, fed as it pops its source's ring sample by sample (GuidanceSession::poll).
class LatestPerTool {
 public:
  /// Keeps `sample` if its tool is new or it is not older than the one held.
  void update(const TrackerSample& sample);

  /// The newest sample of `tool` with its age at `now_ns`, or nullopt if never seen.
  std::optional<ToolReading> find(std::string_view tool, std::int64_t now_ns) const;

  /// Every tool's newest sample with its age at `now_ns`, sorted by tool name.
  std::vector<ToolReading> all(std::int64_t now_ns) const;

  /// Number of distinct tools seen.
  std::size_t size() const noexcept { return latest_.size(); }

  /// Forgets every tool.
  void clear() noexcept { latest_.clear(); }

 private:
  std::vector<TrackerSample> latest_;  // one per tool, in order of first sight (few tools: linear search)
};

}  // namespace og::nav
