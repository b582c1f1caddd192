#pragma once
// What the three modes' step bars share that is not drawing (ui_widgets.h draws them).
#include <array>
#include <cstddef>

namespace og::app {

/// The step to do next: the first one not done, or the last one when every one is.
template <class Step, std::size_t N>
Step first_step_not_done(const std::array<bool, N>& done) {
  for (std::size_t i = 0; i < N; ++i)
    if (!done[i]) return Step(int(i));
  return Step(int(N) - 1);
}

}  // namespace og::app
