#pragma once
// Small background I/O for the window: listing USB adapters, reading the tool models, looking for
// an autosave. One thread, tasks in order; each task returns the closure that the UI thread runs
// with its result (through the Session's run queue), so no UI state is touched off the UI thread
// and no draw function waits on a file or a device.
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "engine/progress.h"

namespace og::app {

/// A task: runs off the UI thread, returns what the UI thread then runs.
using IoTask = std::function<std::function<void()>()>;
/// How a controller has I/O done: the window's BackgroundIo, or run_inline in tests.
using IoRunner = std::function<void(IoTask)>;

/// Runs the task and then its result, at once, on the calling thread (tests, headless tools).
inline void run_inline(IoTask task) {
  if (auto apply = task()) apply();
}

/// A long job (reading a photograph, finding markers, solving): runs on the Session's worker behind
/// a progress bar, returns what the UI thread then runs. Its errors go into its result.
using Job = std::function<std::function<void()>(Progress&)>;
/// How a controller has a job run: the Session's worker (one at a time, a new one cancels the
/// last), or run_job_inline in tests.
using JobRunner = std::function<void(const std::string& label, Job)>;

inline void run_job_inline(const std::string&, Job job) {
  Progress progress;
  if (auto apply = job(progress)) apply();
}

/// The window's background I/O thread.
class BackgroundIo {
 public:
  /// `post` hands a closure to the UI thread's run queue.
  explicit BackgroundIo(std::function<void(std::function<void()>)> post);
  /// Drops the tasks not started, waits for the running one, joins.
  ~BackgroundIo();
  BackgroundIo(const BackgroundIo&) = delete;
  BackgroundIo& operator=(const BackgroundIo&) = delete;
  /// Queues `task`.
  void run(IoTask task);
  /// No task waiting or running (its result may still be in the run queue).
  bool idle() const;
  /// This queue as an IoRunner.
  IoRunner runner() {
    return [this](IoTask t) { run(std::move(t)); };
  }

 private:
  std::function<void(std::function<void()>)> post_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<IoTask> tasks_;
  bool stop_ = false;
  bool running_ = false;
  std::thread thread_;
};

}  // namespace og::app
