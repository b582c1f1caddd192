#pragma once
// Running third-party parsing that may crash in a child process. GDCM, built by Debian with its
// assertions on, aborts, segfaults or allocates gigabytes on some corrupt files (docs/bad-input.md);
// in a forked child such a file costs the child, and the caller gets an og::IoError naming the
// file instead of losing the process and the plan in memory.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>

namespace og {

/// What run_isolated does when the child does not return normally.
struct IsolationLimits {
  /// Address space the child may add to what the process maps already (RLIMIT_AS = mapped + this),
  /// bytes; 0 = no cap. Not applied in sanitizer builds, whose shadow memory reserves terabytes.
  std::size_t memory_bytes = 0;
  /// Put before the signal in the error, e.g. "the DICOM reader crashed on this data".
  std::string crash_message = "crashed";
};

/// Runs `work` in a child process (fork; the child ends with _exit, running no destructors or
/// atexit handlers) and returns the bytes `work` returned. Thrown in the child and rethrown here
/// with the same text: og::IoError (same path), og::ArgumentError; std::bad_alloc (the memory cap)
/// becomes IoError(subject, "out of memory ..."), any other exception IoError(subject, what()).
/// A child that dies by a signal or exits without a result: IoError(subject, crash_message + " (" +
/// signal name + ")"). Throws IoError(subject, ...) too when fork or the result file fails.
/// The caller must not hold locks another thread needs in the child (the child is single-threaded
/// until `work` starts threads of its own). Known hazard of fork without exec: a lock another
/// thread holds at the moment of fork stays held in the child. glibc's malloc is fork-safe; GCC
/// 12's ASan allocator is not: under ASan a child that allocates while another thread was starting
/// up can deadlock, and the parent then waits for ever (seen once, in Isolated.ACrash..., under
/// ASan). Fork plus exec of a helper would have no such hazard. Thread-safe: each call has its own child and result
/// file (an anonymous memory file, memfd).
std::string run_isolated(const std::string& subject, const std::function<std::string()>& work,
                         const IsolationLimits& limits = {});

/// Whether IsolationLimits::memory_bytes is applied in this build (it is not under sanitizers).
bool isolation_caps_memory();

/// The bytes a `work` returns, built field by field: length-prefixed texts, 64-bit numbers,
/// doubles, raw blocks; ResultReader reads them back in the same order (run_isolated's own message
/// to the parent is built the same way).
class ResultWriter {
 public:
  void text(const std::string& s);
  void number(std::uint64_t n);
  void real(double d);
  void raw(const void* p, std::size_t n);
  std::string take() { return std::move(out_); }

 private:
  std::string out_;
};

/// Reads what a ResultWriter wrote, from byte `at` of `in` (which must outlive it). Reading past
/// the end gives zeros / "" and makes ok() false for good.
class ResultReader {
 public:
  explicit ResultReader(const std::string& in, std::size_t at = 0) : in_(in), at_(at) {}
  std::string text();
  std::uint64_t number();
  double real();
  void raw(void* p, std::size_t n);
  bool ok() const { return ok_; }

 private:
  const std::string& in_;
  std::size_t at_;
  bool ok_ = true;
};

/// The largest address space a child should take on this machine: 3/4 of physical memory (so that
/// a hostile file cannot push the machine into the OOM killer), at least 1 GiB.
std::size_t default_isolation_memory_bytes();

}  // namespace og
