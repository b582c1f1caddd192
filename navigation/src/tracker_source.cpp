#include "navigation/tracker_source.h"

namespace og::nav {

const char* state_name(SourceState state) noexcept {
  switch (state) {
    case SourceState::Idle: return "idle";
    case SourceState::Connecting: return "connecting";
    case SourceState::Tracking: return "tracking";
    case SourceState::LostContact: return "lost contact";
    case SourceState::Finished: return "finished";
    case SourceState::Stopped: return "stopped";
  }
  return "unknown";
}

}  // namespace og::nav
