#pragma once
// Navigate mode's panel (ui_nav.cpp): drawn from the controller's state, it returns what the
// operator asked for; the Session hands the actions to the NavController.
#include <vector>

#include "nav_controller.h"

namespace og::app {

/// What the panel needs besides the state.
struct NavPanelView {
  float scale = 1.0f;      ///< the UI scale (touch targets grow with it)
  bool have_plan = false;  ///< Plan mode has a plan ("Use the current plan" is enabled)
};

/// Draws the panel (inside the side panel's window) and returns the actions of this frame.
std::vector<NavAction> draw_navigate_panel(const NavState& n, const NavPanelView& view);

}  // namespace og::app
