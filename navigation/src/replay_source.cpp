#include "navigation/replay_source.h"

#include <algorithm>
#include <chrono>

namespace og::nav {

ReplaySource::ReplaySource(const std::string& path, ReplayOptions options)
    : path_(path), options_(std::move(options)), recording_(read_recording(path)) {
  for (const TrackerSample& s : recording_.samples) {
    if (options_.tool_names.empty() ||
        std::find(options_.tool_names.begin(), options_.tool_names.end(), s.name()) != options_.tool_names.end())
      selected_.push_back(s);
  }
}

ReplaySource::~ReplaySource() { stop(); }

void ReplaySource::start() {
  if (thread_.joinable()) return;
  stop_.store(false);
  state_.store(SourceState::Connecting);
  thread_ = std::thread([this] { run(); });
}

void ReplaySource::stop() {
  if (!thread_.joinable()) return;
  stop_.store(true);
  thread_.join();
  if (state_.load() != SourceState::Finished) state_.store(SourceState::Stopped);
}

void ReplaySource::run() {
  const bool wait_for_space = options_.pace == ReplayPace::AsFastAsPossible;
  const auto sink = [this, wait_for_space](const TrackerSample& recorded) {
    TrackerSample s = recorded;
    if (wait_for_space) {
      // Only this thread pushes, so once there is room the push below cannot fail.
      while (ring_.size_approx() >= SampleRing::capacity() && !stop_.load())
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      if (stop_.load()) return;
    }
    if (options_.restamp_host_time) s.host_time_ns = host_now_ns();
    if (ring_.try_push(s)) {
      samples_.fetch_add(1);
      state_.store(SourceState::Tracking);
    } else {
      dropped_.fetch_add(1);
    }
  };
  replay(selected_, options_.pace, sink, &stop_);
  if (!stop_.load()) state_.store(SourceState::Finished);
}

SourceStats ReplaySource::source_stats() const {
  SourceStats st;
  st.samples = samples_.load();
  st.frames = st.samples + dropped_.load();
  st.dropped = dropped_.load();
  st.sessions = 1;
  return st;
}

std::string ReplaySource::last_error() const { return ""; }

}  // namespace og::nav
