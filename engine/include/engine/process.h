#pragma once
// Running a program as a child process (fork + exec through posix_spawn: no state of this process
// is shared with it) with a deadline: its exit, its output, or why it gave none. For work done by
// another of our own commands (the demo's `orthoguide nhp simulate`) where a crash, a hang or a
// GPU context must not be this process's.
#include <atomic>
#include <string>
#include <vector>

namespace og {

/// How a child process ended.
struct ProcessResult {
  int exit_code = -1;      ///< its exit status (-1 when it did not exit: a signal or the deadline)
  int signal = 0;          ///< the signal that ended it (0 = none)
  bool timed_out = false;  ///< killed (SIGKILL) at the deadline
  bool cancelled = false;  ///< killed because `cancel` became true
  std::string output;      ///< stdout and stderr together (the last 64 KiB)
  bool ok() const { return exit_code == 0; }
  /// "exit status 3", "killed by SIGSEGV", "did not finish within 60 s", "cancelled".
  std::string describe(double timeout_s) const;
};

/// Runs argv[0] (a path, not searched in PATH) with argv, stdin from /dev/null, and waits until it
/// ends, `timeout_s` passes (it is killed) or *cancel becomes true (it is killed). Throws
/// og::IoError(argv[0], ...) when it cannot be started (no such file, not executable) and
/// og::ArgumentError for an empty argv or timeout_s <= 0.
ProcessResult run_process(const std::vector<std::string>& argv, double timeout_s,
                          const std::atomic<bool>* cancel = nullptr);

/// This process's executable (/proc/self/exe resolved); "" when it cannot be read.
std::string self_executable();

}  // namespace og
