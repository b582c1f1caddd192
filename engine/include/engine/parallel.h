#pragma once
// Minimal fork-join parallelism: run fn(begin, end) over [0, n) in chunks on `threads` threads.
#include <functional>

namespace og {

/// Number of hardware threads (at least 1).
int hardware_threads();

/// Calls fn(begin, end) for consecutive chunks of [0, n) of at most `grain` items, on `threads`
/// threads (the caller's thread is one of them; threads <= 0 means hardware_threads()). Chunks are
/// handed out dynamically. Returns when all have run. The first exception thrown by fn is rethrown
/// here after every thread has stopped.
void parallel_for(long n, long grain, int threads, const std::function<void(long, long)>& fn);

}  // namespace og
