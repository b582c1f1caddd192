#pragma once
// Helpers for the headless UI tests.
#include <chrono>
#include <thread>

#include "gui.h"
#include "session.h"

namespace og::test {

/// Builds frames until the session's background jobs are done (bounded by time, not by a frame
/// count: an idle frame costs microseconds, a job on a loaded CI machine seconds), then one more.
inline void settle(og::app::HeadlessUi& ui, og::app::Session& session, int width = 1280, int height = 800) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  while (session.busy() && std::chrono::steady_clock::now() < deadline) {
    ui.frame(session, width, height);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ui.frame(session, width, height);
}

}  // namespace og::test
