#include "background.h"

namespace og::app {

BackgroundIo::BackgroundIo(std::function<void(std::function<void()>)> post) : post_(std::move(post)) {
  thread_ = std::thread([this] {
    for (;;) {
      IoTask task;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [this] { return stop_ || !tasks_.empty(); });
        if (stop_) return;
        task = std::move(tasks_.front());
        tasks_.pop_front();
        running_ = true;
      }
      std::function<void()> apply;
      try {
        apply = task();
      } catch (...) {  // a task reports its own errors through its result; nothing may escape the thread
      }
      if (apply) post_(std::move(apply));  // before running_ goes false: idle() then means "in the run queue"
      std::lock_guard<std::mutex> lock(mutex_);
      running_ = false;
    }
  });
}

BackgroundIo::~BackgroundIo() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    tasks_.clear();
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

bool BackgroundIo::idle() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return tasks_.empty() && !running_;
}

void BackgroundIo::run(IoTask task) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    tasks_.push_back(std::move(task));
  }
  wake_.notify_one();
}

}  // namespace og::app
