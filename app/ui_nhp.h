#pragma once
// NHP mode's panel (ui_nhp.cpp): drawn from the controller's state, it returns what the operator
// asked for; the Session hands the actions to the NhpController.
#include <vector>

#include "nhp_controller.h"

namespace og::app {

/// What the panel needs besides the state.
struct NhpPanelView {
  float scale = 1.0f;         ///< the UI scale (touch targets grow with it)
  bool busy = false;          ///< a job is running (the job buttons are disabled)
  bool have_volume = false;   ///< the CT is loaded
  bool have_cursor = false;   ///< the slices have a cursor (a CT marker can be added there)
  bool case_in_nhp = false;   ///< the plan's frame is the NHP's
};

/// Draws the panel (inside the side panel's window) and returns the actions of this frame.
std::vector<NhpAction> draw_nhp_panel(const NhpState& n, const NhpPanelView& view);

}  // namespace og::app
