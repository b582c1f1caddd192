#include "engine/process.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>

#include "engine/error.h"

extern char** environ;

namespace og {

std::string ProcessResult::describe(double timeout_s) const {
  if (cancelled) return "cancelled";
  if (timed_out) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "did not finish within %.0f s", timeout_s);
    return buf;
  }
  if (signal != 0) return std::string("killed by SIG") + (sigabbrev_np(signal) ? sigabbrev_np(signal) : "?");
  return "exit status " + std::to_string(exit_code);
}

ProcessResult run_process(const std::vector<std::string>& argv, double timeout_s, const std::atomic<bool>* cancel) {
  if (argv.empty() || argv[0].empty()) throw ArgumentError("run_process: no program given");
  if (!(timeout_s > 0)) throw ArgumentError("run_process: the timeout must be positive");
  if (::access(argv[0].c_str(), X_OK) != 0) throw IoError(argv[0], std::string("cannot run it: ") + std::strerror(errno));
  int pipe_fd[2];
  if (::pipe2(pipe_fd, O_CLOEXEC) != 0) throw IoError(argv[0], std::string("no pipe for its output: ") + std::strerror(errno));
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, pipe_fd[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, pipe_fd[1], STDERR_FILENO);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0].c_str(), &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(pipe_fd[1]);
  if (rc != 0) {
    ::close(pipe_fd[0]);
    throw IoError(argv[0], std::string("cannot start it: ") + std::strerror(rc));
  }
  ProcessResult r;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  bool open = true;
  char buf[4096];
  auto kill_child = [&] {
    ::kill(pid, SIGKILL);
    open = false;
  };
  while (open) {
    if (cancel && cancel->load()) {
      r.cancelled = true;
      kill_child();
      break;
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      r.timed_out = true;
      kill_child();
      break;
    }
    pollfd p{pipe_fd[0], POLLIN, 0};
    const int n = ::poll(&p, 1, int(std::min<long long>(left, 100)));
    if (n < 0 && errno != EINTR) break;
    if (n <= 0) continue;
    const ssize_t got = ::read(pipe_fd[0], buf, sizeof buf);
    if (got > 0) {
      r.output.append(buf, size_t(got));
      constexpr size_t kKeep = 64 * 1024;
      if (r.output.size() > 2 * kKeep) r.output.erase(0, r.output.size() - kKeep);
    } else if (got == 0 || errno != EINTR) {
      open = false;  // the child closed its output (it ended, or closed it itself)
    }
  }
  ::close(pipe_fd[0]);
  int status = 0;
  // The child closed its output; it may still run (a child that closes stdout and hangs): wait for
  // it until the deadline too.
  while (true) {
    const pid_t w = ::waitpid(pid, &status, r.timed_out || r.cancelled ? 0 : WNOHANG);
    if (w == pid) break;
    if (w < 0 && errno != EINTR) return r;
    if (w == 0) {
      if (std::chrono::steady_clock::now() >= deadline) {
        r.timed_out = true;
        ::kill(pid, SIGKILL);
      } else if (cancel && cancel->load()) {
        r.cancelled = true;
        ::kill(pid, SIGKILL);
      } else {
        ::usleep(10000);
      }
    }
  }
  if (r.output.size() > 64 * 1024) r.output.erase(0, r.output.size() - 64 * 1024);
  if (WIFEXITED(status) && !r.timed_out && !r.cancelled) r.exit_code = WEXITSTATUS(status);
  else if (WIFSIGNALED(status) && !r.timed_out && !r.cancelled) r.signal = WTERMSIG(status);
  return r;
}

std::string self_executable() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : p.string();
}

}  // namespace og
