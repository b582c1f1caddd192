#pragma once
// Plan mode's panel steps (ui_plan.cpp: landmarks, templates, cutting plane and curve,
// segments, import, export, plan file and history; ui_move.cpp: the Move panel, the movement table, collisions), drawn
// from the PlanController's state; they return what the operator asked for. The Session draws the
// case, surface and view sections around them and hands the actions to the controller.
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "plan_controller.h"

namespace og::app {

/// What the panel needs besides the state.
struct PlanPanelView {
  float scale = 1.0f;                        ///< the UI scale (touch targets grow with it)
  bool busy = false;                         ///< a job is running
  bool can_edit = false;                     ///< a case is loaded and no job runs: operations can be added
  bool have_bone = false;                    ///< the bone surface exists (the click tools need it)
  std::optional<Eigen::Vector3f> cursor_mm;  ///< the slice cursor ("At cursor")
  Eigen::Vector3f camera_forward{0, 0, 1};   ///< the view direction (the curve cuts along it)
};

/// The offer to recover an autosave newer than the saved plan (the panel's top).
std::vector<PlanAction> draw_plan_recovery(const PlanState& p, const PlanPanelView& view);
/// The open step's sections (p.step; the Case step's are the Session's: it owns the CT and the
/// bone surface). A changed field comes first, as one SetFields action, so that the actions after it
/// read the new values.
std::vector<PlanAction> draw_plan_step(const PlanState& p, const PlanPanelView& view);

// ui_move.cpp, drawn inside draw_plan_editing: the Move panel, the landmark movement table and the
// collision list.
void draw_move_section(const PlanState& p, PlanFields& f, const PlanPanelView& view, std::vector<PlanAction>& out);
void draw_movement_table(const PlanState& p, PlanFields& f, const PlanPanelView& view, std::vector<PlanAction>& out);
void draw_collision_section(const PlanState& p, PlanFields& f);

}  // namespace og::app
