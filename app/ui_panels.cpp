// The side panel: one section per mode, drawn from the session state.
#include <imgui.h>

#include <algorithm>
#include <cfloat>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>

#include "engine/isosurface.h"
#include "engine/paths.h"
#include "keys.h"
#include "session.h"
#include "ui_nav.h"
#include "ui_nhp.h"
#include "ui_plan.h"
#include "ui_theme.h"
#include "ui_widgets.h"

namespace og::app {
using namespace ui;

void Session::draw_side_panel(float x, float y, float w, float h) {
  ImGui::SetNextWindowPos(ImVec2(x, y));
  ImGui::SetNextWindowSize(ImVec2(w, h));
  if (ImGui::Begin("##side", nullptr, kFixedPanel)) {
    switch (state_.mode) {
      case Mode::Plan: draw_plan_panel(); break;
      case Mode::Nhp: {
        const NhpPanelView view{state_.ui.scale, state_.job.running(), state_.case_data.volume != nullptr,
                                state_.view.cursor_mm.has_value(),
                                plan_.state().result && plan_.state().result->frame.source == "nhp"};
        for (const NhpAction& a : draw_nhp_panel(nhp_.state(), view)) nhp_apply(a);
        break;
      }
      case Mode::Navigate: {
        for (const NavAction& a : draw_navigate_panel(nav_.state(), {state_.ui.scale, plan_.state().result != nullptr}))
          nav_.apply(a, plan_.state().result.get());
        break;
      }
    }
  }
  ImGui::End();
}

void Session::draw_plan_panel() {
  const float s = state_.ui.scale;
  const CaseData& c = state_.case_data;
  const PlanPanelView view{s,
                           state_.job.running(),
                           c.volume && !state_.job.running(),
                           c.bone != nullptr,
                           state_.view.cursor_mm,
                           state_.view.camera.forward()};
  // At the top, above the steps: the offer must be seen before any new work starts.
  std::vector<PlanAction> actions = draw_plan_recovery(plan_.state(), view);
  const auto done = plan_steps_done(plan_.state(), c.volume && c.bone);
  draw_plan_step_bar(done);
  const PlanState& p = plan_.state();
  // The outcome of the last action, under the step bar: seen whatever the step's scroll.
  message_box(c.error.empty() ? p.message : c.error, c.error.empty() ? ImVec4(0.85f, 0.90f, 0.95f, 1.0f) : ImVec4(1.0f, 0.55f, 0.45f, 1.0f));
  ImGui::Separator();
  ImGui::BeginChild("##planstep", ImVec2(0, 0), false);
  if (p.step == PlanStep::Case) draw_case_step();
  else for (PlanAction& a : draw_plan_step(p, view)) actions.push_back(std::move(a));
  // The next step, suggested where this one ends.
  const PlanStep next = suggested_plan_step(done);
  if (next_step_button(next != p.step && done[size_t(p.step)], plan_step_name(next), 52 * s)) {
    PlanFields f = p;
    f.step = next;
    actions.push_back(plan_action::SetFields{f});
  }
  ImGui::EndChild();
  for (const PlanAction& a : actions) plan_apply(a);
  plan_.state().scroll_to_move = false;  // once
}

// One button per step, a row across the panel (its number, a caption under it): the open one
// filled, the done ones with a green bar, the suggested next one outlined in amber. Below: the
// open step's name (green when done, amber when it is the one to do next) and the previous / next
// buttons (Ctrl PgUp / Ctrl PgDn).
void Session::draw_plan_step_bar(const std::array<bool, kPlanStepCount>& done) {
  static const char* const kCaptions[kPlanStepCount] = {"Case", "Landm.", "Cuts", "Segm.", "Moves", "Check", "Export"};
  const char* names[kPlanStepCount];
  for (int i = 0; i < kPlanStepCount; ++i) names[i] = plan_step_name(PlanStep(i));
  const PlanState& p = plan_.state();
  const auto go = step_bar(kCaptions, names, kPlanStepCount, done.data(), int(p.step), int(suggested_plan_step(done)), state_.ui.scale,
                           static_cast<ImFont*>(small_font()), static_cast<ImFont*>(big_font()));
  if (go) {
    PlanFields f = p;
    f.step = PlanStep(*go);
    plan_apply(plan_action::SetFields{f});
  }
}

// Step 1: the case (open one, its CT, the bone surface), the views and the slices.
void Session::draw_case_step() {
  const float s = state_.ui.scale, bh = 52 * s;
  const CaseData& c = state_.case_data;
  section("Case");
  if (c.path.empty()) {
    ImGui::TextWrapped("No case open.");
  } else {
    // Patient identifiers only when the user turned them on (AppState::show_identifiers).
    ImGui::TextWrapped("%s", case_summary_text(c, state_.show_identifiers).c_str());
    if (c.volume) {
      const Volume& v = *c.volume;
      ImGui::Text("%d x %d x %d voxels", v.dims[0], v.dims[1], v.dims[2]);
      ImGui::Text("%.3f x %.3f x %.3f mm", v.spacing_mm.x(), v.spacing_mm.y(), v.spacing_mm.z());
      if (!v.modality.empty()) ImGui::Text("Modality %s", v.modality.c_str());
    }
    ImGui::Checkbox("show patient identifiers", &state_.show_identifiers);
  }
  // Another case: a DICOM folder, an .inv3 or a NIfTI file, typed or from the recent ones. The
  // plan and NHP frame stay with each case (its autosave).
  const bool busy = state_.job.running();
  bool open = text_field("##openpath", "DICOM folder, .inv3 or .nii(.gz)", state_.ui.open_path, button_width(1), bh);
  if (busy) ImGui::BeginDisabled();
  open |= ImGui::Button("Open case", ImVec2(button_width(1), bh));
  if (busy) ImGui::EndDisabled();
  if (open && !busy && !state_.ui.open_path.empty()) open_case(volume_path_of(state_.ui.open_path));
  const bool other_recent = std::any_of(recent_cases_.begin(), recent_cases_.end(), [&](const std::string& r) { return r != c.path; });
  if (other_recent) {
    ImGui::TextDisabled("Recent cases");
    int shown = 0;
    for (const std::string& r : recent_cases_) {
      if (shown == 5) break;
      if (r == c.path) continue;
      ++shown;
      const std::string name = std::filesystem::path(r).filename().string();
      ImGui::PushID(r.c_str());
      ImGui::PushStyleVar(ImGuiStyleVar_ButtonTextAlign, ImVec2(0.0f, 0.5f));
      if (busy) ImGui::BeginDisabled();
      if (ImGui::Button((name.empty() ? r : name).c_str(), ImVec2(button_width(1), bh))) open_case(r);
      if (busy) ImGui::EndDisabled();
      ImGui::PopStyleVar();
      ImGui::PopID();
    }
  }

  section("Bone surface");
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::InputFloat("threshold HU", &state_.ui.iso_field_hu, 0, 0, "%.0f");
  const bool can_extract = c.volume && !busy;
  if (!can_extract) ImGui::BeginDisabled();
  const float bw = button_width(3);
  if (ImGui::Button("Bone 226", ImVec2(bw, bh))) state_.ui.iso_field_hu = kIsoBoneHU;
  ImGui::SameLine();
  if (ImGui::Button("Skin -500", ImVec2(bw, bh))) state_.ui.iso_field_hu = kIsoSkinHU;
  ImGui::SameLine();
  if (ImGui::Button("Extract [E]", ImVec2(bw, bh))) extract_surface(state_.ui.iso_field_hu);
  if (!can_extract) ImGui::EndDisabled();
  if (c.bone) {
    const SurfaceStats& st = c.bone_stats;
    ImGui::Text("At %.0f HU: %zu triangles", c.bone_iso_hu, st.triangles);
    ImGui::Text("Area %.0f cm\xc2\xb2, volume %.1f cm\xc2\xb3", st.area_mm2 / 100.0, st.volume_mm3 / 1000.0);
    ImGui::Text("Watertight: %s, %zu parts", st.watertight ? "yes" : "NO", st.components);
    ImGui::SetNextItemWidth(button_width(1));
    ImGui::SliderFloat("##opacity", &state_.view.bone_opacity, 0.1f, 1.0f, "opacity %.1f  [ ]");
  }

  section("View");
  const bool has_bone = c.bone != nullptr;
  if (!has_bone) ImGui::BeginDisabled();
  const float vw = button_width(3);
  if (ImGui::Button("Front [F]", ImVec2(vw, bh))) set_standard_view(StandardView::Frontal);
  ImGui::SameLine();
  if (ImGui::Button("Left [L]", ImVec2(vw, bh))) set_standard_view(StandardView::LateralLeft);
  ImGui::SameLine();
  if (ImGui::Button("Right [R]", ImVec2(vw, bh))) set_standard_view(StandardView::LateralRight);
  if (ImGui::Button("Top [T]", ImVec2(vw, bh))) set_standard_view(StandardView::Top);
  ImGui::SameLine();
  if (ImGui::Button("Bottom [B]", ImVec2(vw, bh))) set_standard_view(StandardView::Bottom);
  ImGui::SameLine();
  if (ImGui::Button("Fit [0]", ImVec2(vw, bh))) fit_view();
  if (!has_bone) ImGui::EndDisabled();

  section("Cursor");
  if (state_.view.cursor_mm) {
    const Eigen::Vector3f& p = *state_.view.cursor_mm;
    ImGui::Text("x %.1f  y %.1f  z %.1f mm", p.x(), p.y(), p.z());
    if (c.volume) {
      const Eigen::Vector3d ijk = (c.volume->T_ct_ijk().inverse() * p.cast<double>().homogeneous()).head<3>();
      const int i = int(std::lround(ijk.x())), j = int(std::lround(ijk.y())), k = int(std::lround(ijk.z()));
      if (i >= 0 && j >= 0 && k >= 0 && i < c.volume->dims[0] && j < c.volume->dims[1] && k < c.volume->dims[2])
        ImGui::Text("%d HU at voxel %d, %d, %d", int(c.volume->at(i, j, k)), i, j, k);
    }
  } else {
    ImGui::TextDisabled("Click the bone or a slice to place it.");
  }
  section("Slice window");
  const float ww = button_width(2);
  for (int i = 0; i < int(std::size(kWindowPresets)); ++i) {
    if (i % 2) ImGui::SameLine();
    const bool active = state_.view.window_preset == i;
    if (active) ImGui::PushStyleColor(ImGuiCol_Button, ImVec4(0.18f, 0.46f, 0.72f, 1.0f));
    if (ImGui::Button(kWindowPresets[i].name, ImVec2(ww, bh))) {
      state_.view.window_preset = i;
      for (auto& sl : state_.view.slices) {
        sl.window_hu = kWindowPresets[i].window_hu;
        sl.level_hu = kWindowPresets[i].level_hu;
      }
    }
    if (active) ImGui::PopStyleColor();
  }
}

// The Plan, NHP and Navigate panels' own sections: ui_plan.cpp and ui_move.cpp, ui_nhp.cpp, ui_nav.cpp
// (free functions over their controllers' state).

}  // namespace og::app
