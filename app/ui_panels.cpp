// The side panel: one section per mode, drawn from the session state.
#include <imgui.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>

#include "engine/isosurface.h"
#include "keys.h"
#include "session.h"
#include "ui_nav.h"
#include "ui_nhp.h"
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
                                state_.plan.result && state_.plan.result->frame.source == "nhp"};
        for (const NhpAction& a : draw_nhp_panel(nhp_.state(), view)) nhp_apply(a);
        nhp_.state().scroll_to_result = false;  // once
        break;
      }
      case Mode::Navigate: {
        for (const NavAction& a : draw_navigate_panel(nav_.state(), {state_.ui.scale, state_.plan.result != nullptr}))
          nav_.apply(a, state_.plan.result.get());
        nav_.state().scroll_to_top = nav_.state().scroll_to_capture = false;  // once
        break;
      }
    }
  }
  ImGui::End();
}

void Session::draw_plan_panel() {
  const float s = state_.ui.scale, bh = 52 * s;
  const CaseData& c = state_.case_data;
  plan_check_autosave();  // once per case, when it has loaded
  section("Case");
  if (c.path.empty()) {
    ImGui::TextWrapped("No case open. Start orthoguide with a CT: a DICOM folder, .inv3 or .nii.");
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
  {
    // At the top, not under the history: the offer must be seen before any new work starts.
    PlanState& p = state_.plan;
    if (p.recover_ops) {  // an autosave newer than the saved plan: the work of a session that ended unsaved
      const float w2 = button_width(2);
      const std::string label = std::string("Recover unsaved plan (").append(std::to_string(*p.recover_ops))
                                    .append(" operations, ").append(p.recover_time).append(")");
      if (ImGui::Button(label.c_str(), ImVec2(button_width(1), bh))) plan_recover();
      if (ImGui::Button("Discard", ImVec2(w2, bh))) plan_discard_autosave();
    }
  }

  section("Bone surface");
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::InputFloat("threshold HU", &state_.ui.iso_field_hu, 0, 0, "%.0f");
  const bool can_extract = c.volume && !state_.job.running();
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

  draw_plan_editing();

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

void Session::draw_plan_editing() {
  const bool can_edit = state_.case_data.volume && !state_.job.running();
  draw_landmark_section(can_edit);
  draw_plane_section(can_edit);
  draw_curve_section(can_edit);
  draw_template_section(can_edit);
  draw_segment_section(can_edit);
  draw_move_section(can_edit);
  draw_movement_table();
  draw_collision_section();
  draw_import_section(can_edit);
  draw_history_section(can_edit);
}

void Session::draw_landmark_section(bool can_edit) {
  const float s = state_.ui.scale, bh = 52 * s;
  PlanState& p = state_.plan;
  const auto& standard = plan::standard_landmarks();
  section("Landmarks");
  std::vector<const char*> names;
  for (const auto& l : standard) names.push_back(l.name.data());
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::Combo("##lmname", &p.landmark_choice, names.data(), int(names.size()));
  ImGui::SameLine();
  const bool can_click = can_edit && state_.case_data.bone;
  if (!can_click) ImGui::BeginDisabled();
  const bool placing = p.tool == PlanState::Tool::PlaceLandmark;
  if (tool_button(placing ? "Click bone or slice" : "Place [N]", placing, ImVec2(button_width(1), bh)))
    plan_toggle_tool(PlanState::Tool::PlaceLandmark);
  disabled_wrapped(standard[size_t(p.landmark_choice)].description.data());
  // Or typed: the position in the CT frame (LPS, mm); Enter or the button places it.
  {
    TallFrames tall(bh);
    ImGui::SetNextItemWidth(button_width(1) - 110 * s);
    ImGui::InputFloat3("##typedlm", p.typed_landmark_mm.data(), "%.1f");
    const bool enter = left_with_enter();
    ImGui::SameLine();
    if ((ImGui::Button("Place at", ImVec2(100 * s, bh)) || enter) && can_edit) {
      plan::OpLandmark l;
      l.name = std::string(standard[size_t(p.landmark_choice)].name);
      l.p_mm = Eigen::Vector3f(p.typed_landmark_mm.data()).cast<double>();
      plan_push(l);
    }
  }
  if (p.result) {
    const float mw = 100 * s, sp = ImGui::GetStyle().ItemSpacing.x;
    std::string rename, remove;  // acted on after the loop (the list changes with the replay)
    for (const auto& l : p.result->landmarks.list()) {
      ImGui::PushID(l.name.c_str());
      {
        TallFrames tall(bh);
        ImGui::AlignTextToFramePadding();
      }
      ImGui::Text("%-5s %6.1f %6.1f %6.1f", l.name.c_str(), l.p_ct_mm.x(), l.p_ct_mm.y(), l.p_ct_mm.z());
      ImGui::SameLine(ImGui::GetWindowContentRegionMax().x - mw);
      const bool moving = p.tool == PlanState::Tool::MoveLandmark && p.moving_landmark == l.name;
      const bool chosen = l.name == standard[size_t(p.landmark_choice)].name;
      if (tool_button(moving ? "Click..." : chosen ? "Move [M]" : "Move", moving, ImVec2(mw, bh))) plan_move_landmark(l.name);
      // Second line: the new name, Rename (Enter in the field renames too) and Delete.
      const float fw = ImGui::GetContentRegionAvail().x - 2 * mw - 2 * sp;
      if (text_field("##rename", "new name", p.landmark_rename_fields[l.name], fw, bh)) rename = l.name;
      ImGui::SameLine();
      if (ImGui::Button("Rename", ImVec2(mw, bh))) rename = l.name;
      ImGui::SameLine();
      if (ImGui::Button("Delete", ImVec2(mw, bh))) remove = l.name;
      ImGui::PopID();
    }
    if (!remove.empty()) plan_remove_landmark(remove);
    else if (!rename.empty()) plan_rename_landmark(rename);
  }
  if (!can_click) ImGui::EndDisabled();
  // Landmark files: 3D Slicer markups (.mrk.json) or CSV. Import is a plan operation; export
  // writes the current landmarks.
  if (!can_edit) ImGui::BeginDisabled();
  const bool enter = text_field("##lmfile", "landmark file: .mrk.json or .csv", p.landmarks_path, button_width(1), bh);
  const float w2 = button_width(2);
  if (ImGui::Button("Import landmarks", ImVec2(w2, bh)) || enter) plan_import_landmarks();
  if (!can_edit) ImGui::EndDisabled();
  ImGui::SameLine();
  const bool can_export = p.result && !p.result->landmarks.empty();
  if (!can_export) ImGui::BeginDisabled();
  if (ImGui::Button("Export landmarks", ImVec2(w2, bh))) plan_export_landmarks();
  if (!can_export) ImGui::EndDisabled();
}

void Session::draw_plane_section(bool can_edit) {
  const float s = state_.ui.scale, bh = 52 * s;
  PlanState& p = state_.plan;
  section("Cutting plane");
  // Enter in any of these fields cuts, as the Cut button does.
  bool enter = false;
  ImGui::SetNextItemWidth(button_width(1) - 90 * s);
  ImGui::InputFloat3("point mm", p.cut_point_mm.data(), "%.1f");
  enter |= left_with_enter();
  ImGui::SetNextItemWidth(button_width(1) - 90 * s);
  ImGui::InputFloat3("normal", p.cut_normal.data(), "%.2f");
  enter |= left_with_enter();
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::InputFloat("radius mm", &p.cut_radius_mm, 0, 0, "%.1f");
  enter |= left_with_enter();
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::InputFloat("kerf mm", &p.cut_kerf_mm, 0, 0, "%.2f");
  enter |= left_with_enter();
  ImGui::SetNextItemWidth(button_width(2));
  const bool first_cut = std::none_of(p.ops.begin(), p.ops.begin() + long(p.applied), [](const plan::Operation& o) {
    return std::holds_alternative<plan::OpThreshold>(o.op);
  });
  if (!first_cut) ImGui::BeginDisabled();
  ImGui::InputFloat("grid mm (0 = CT)", &p.resample_mm, 0, 0, "%.2f");
  if (!first_cut) ImGui::EndDisabled();
  // Nudging the typed plane: along its normal, and tilted about its two in-plane axes.
  const float w4 = button_width(4);
  const char* nudges[4] = {"-1 mm", "+1 mm", "tilt A", "tilt B"};
  for (int i = 0; i < 4; ++i) {
    if (i) ImGui::SameLine();
    if (ImGui::Button(nudges[i], ImVec2(w4, bh))) nudge_plane(i == 0 ? -1.0f : 1.0f, i == 2 ? 2.0f : 0.0f, i == 3 ? 2.0f : 0.0f, i < 2);
  }
  const float w2 = button_width(2);
  if (ImGui::Button("At cursor", ImVec2(w2, bh)) && state_.view.cursor_mm)
    for (int a = 0; a < 3; ++a) p.cut_point_mm[size_t(a)] = (*state_.view.cursor_mm)[a];
  ImGui::SameLine();
  const bool can_click = can_edit && state_.case_data.bone;
  if (!can_click) ImGui::BeginDisabled();
  const bool picking = p.tool == PlanState::Tool::PlanePoints;
  char label[48];
  std::snprintf(label, sizeof label, picking ? "Click point %zu of 3" : "3 points [Shift C]", p.plane_points.size() + 1);
  if (tool_button(label, picking, ImVec2(w2, bh))) plan_toggle_tool(PlanState::Tool::PlanePoints);
  if (!can_click) ImGui::EndDisabled();
  if (ImGui::Button(p.preview_cut ? "Hide [C]" : "Preview [C]", ImVec2(w2, bh))) p.preview_cut = !p.preview_cut;
  ImGui::SameLine();
  if (!can_edit) ImGui::BeginDisabled();
  if (ImGui::Button("Cut [Enter]", ImVec2(w2, bh)) || (enter && can_edit)) plan_cut_plane();
  if (!can_edit) ImGui::EndDisabled();
}

void Session::draw_curve_section(bool can_edit) {
  const float s = state_.ui.scale, bh = 52 * s;
  PlanState& p = state_.plan;
  section("Cutting curve");
  const float w2 = button_width(2);
  const bool can_click = can_edit && state_.case_data.bone;
  if (!can_click) ImGui::BeginDisabled();
  const bool drawing = p.tool == PlanState::Tool::Curve;
  if (tool_button(drawing ? "Click the bone..." : "Curve [U]", drawing, ImVec2(w2, bh))) plan_toggle_tool(PlanState::Tool::Curve);
  if (!can_click) ImGui::EndDisabled();
  ImGui::SameLine();
  if (ImGui::Button("Clear [Bksp]", ImVec2(w2, bh))) p.curve_points.clear();
  ImGui::Text("%zu points; cuts along the view direction", p.curve_points.size());
  ImGui::SetNextItemWidth(w2);
  ImGui::InputFloat("depth mm", &p.curve_depth_mm, 0, 0, "%.1f");
  ImGui::SetNextItemWidth(w2);
  ImGui::InputFloat("kerf mm##curve", &p.curve_kerf_mm, 0, 0, "%.2f");
  {
    TallFrames tall(bh);
    ImGui::Checkbox("closed", &p.curve_closed);
  }
  const bool ready = can_edit && p.curve_points.size() >= (p.curve_closed ? 3u : 2u);
  if (!ready) ImGui::BeginDisabled();
  if (ImGui::Button("Cut curve [Enter]", ImVec2(button_width(1), bh))) plan_cut_curve();
  if (!ready) ImGui::EndDisabled();
}

// Templates expand, from the landmarks placed so far, into ordinary cuts added to the history.
void Session::draw_template_section(bool can_edit) {
  const float s = state_.ui.scale, bh = 52 * s;
  section("Templates");
  disabled_wrapped("Placed from landmarks: Le Fort I needs U1, U6-L/R; mandible separation U1, L1; sagittal split Go and L6.");
  const struct {
    const char* label;
    plan::OpTemplate::Kind kind;
  } kinds[] = {{"Le Fort I", plan::OpTemplate::Kind::LeFort1},
               {"Mandible sep.", plan::OpTemplate::Kind::MandibleSeparation},
               {"Sagittal split L", plan::OpTemplate::Kind::SagittalSplitL},
               {"Sagittal split R", plan::OpTemplate::Kind::SagittalSplitR}};
  if (!can_edit) ImGui::BeginDisabled();
  const float w2 = button_width(2);
  for (int i = 0; i < 4; ++i) {
    if (i % 2) ImGui::SameLine();
    if (ImGui::Button(kinds[i].label, ImVec2(w2, bh))) {
      plan::OpTemplate t;
      t.kind = kinds[i].kind;
      plan_apply_template(t);
    }
  }
  if (!can_edit) ImGui::EndDisabled();
}

void Session::draw_segment_section(bool can_edit) {
  const float s = state_.ui.scale, bh = 52 * s;
  PlanState& p = state_.plan;
  section("Segments");
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::InputFloat("min fragment mm\xc2\xb3", &p.min_fragment_mm3, 0, 0, "%.0f");
  ImGui::Checkbox("merge small fragments", &p.merge_fragments);
  if (!can_edit) ImGui::BeginDisabled();
  if (ImGui::Button("Split into segments", ImVec2(button_width(1), bh))) {
    plan::OpSplit sp;
    sp.min_fragment_mm3 = std::max(0.0f, p.min_fragment_mm3);
    sp.merge = p.merge_fragments;
    plan_push(sp);
  }
  if (!can_edit) ImGui::EndDisabled();
  if (!p.result) return;
  const size_t shown = std::min<size_t>(p.result->segments.size(), 12);
  for (size_t i = 0; i < shown; ++i) {
    const auto& seg = p.result->segments[i];
    ImGui::PushID(int(i));
    bool vis = p.segment_visible[i];
    const ImVec4 col(seg.color.x(), seg.color.y(), seg.color.z(), 1.0f);
    ImGui::ColorButton("##c", col, ImGuiColorEditFlags_NoTooltip, ImVec2(28 * s, bh));
    ImGui::SameLine();
    {
      TallFrames tall(bh);
      if (ImGui::Checkbox("##v", &vis)) p.segment_visible[i] = vis;
    }
    ImGui::SameLine();
    char row[128];
    std::snprintf(row, sizeof row, "%s  %.1f cm\xc2\xb3", seg.name.c_str(), seg.volume_mm3 / 1000.0);
    ImGui::PushStyleVar(ImGuiStyleVar_ButtonTextAlign, ImVec2(0.0f, 0.5f));
    const bool clicked = tool_button(row, p.selected_segment == int(i), ImVec2(ImGui::GetContentRegionAvail().x, bh));
    ImGui::PopStyleVar();
    if (clicked) {
      p.selected_segment = int(i);
      p.segment_name_field = seg.name;
    }
    ImGui::PopID();
  }
  if (p.result->segments.size() > shown) ImGui::TextDisabled("+ %zu smaller segments (G selects them)", p.result->segments.size() - shown);
  draw_selected_segment(can_edit);
}

void Session::draw_selected_segment(bool can_edit) {
  const float s = state_.ui.scale, bh = 52 * s;
  PlanState& p = state_.plan;
  if (p.selected_segment < 0 || size_t(p.selected_segment) >= p.result->segments.size()) {
    ImGui::PushTextWrapPos(0.0f);
    ImGui::TextDisabled("Click a row (or G) to name, join or fade a segment.");
    ImGui::PopTextWrapPos();
    return;
  }
  const size_t i = size_t(p.selected_segment);
  ImGui::Text("Selected: %s  [G / Shift G]", p.result->segments[i].name.c_str());
  {
    TallFrames tall(bh);
    ImGui::SetNextItemWidth(button_width(1));
    ImGui::SliderFloat("##segop", &p.segment_opacity[i], 0.1f, 1.0f, "opacity %.1f  [Shift [ ]]");
  }
  const float w2 = button_width(2);
  if (!can_edit) ImGui::BeginDisabled();
  // The colour: the picker's value follows the case until it is edited; the release of an edit
  // (drag, picker or typed value) becomes a `color` operation.
  if (p.segment_color_for != int(i)) {
    const Eigen::Vector3f& c = p.result->segments[i].color;
    p.segment_color = {c.x(), c.y(), c.z()};
  }
  {
    TallFrames tall(bh);
    ImGui::SetNextItemWidth(button_width(1) - bh - ImGui::GetStyle().ItemInnerSpacing.x);
    if (ImGui::ColorEdit3("##segcolor", p.segment_color.data(), ImGuiColorEditFlags_Float)) p.segment_color_for = int(i);
  }
  const bool released = ImGui::IsItemDeactivatedAfterEdit() || (p.segment_color_for == int(i) && !ImGui::IsAnyItemActive());
  if (p.segment_color_for == int(i) && released) {
    p.segment_color_for = -1;
    plan_color_selected(Eigen::Vector3f(p.segment_color.data()));
  }
  if (text_field("##segname", "new name", p.segment_name_field, w2, bh)) plan_name_selected();
  ImGui::SameLine();
  if (ImGui::Button("Name [Enter]", ImVec2(w2, bh))) plan_name_selected();
  if (text_field("##joininto", "into segment", p.join_into_field, w2, bh)) plan_join_selected();
  ImGui::SameLine();
  if (ImGui::Button("Join into [Enter]", ImVec2(w2, bh))) plan_join_selected();
  if (!can_edit) ImGui::EndDisabled();
}

void Session::draw_import_section(bool can_edit) {
  const float s = state_.ui.scale, bh = 52 * s;
  PlanState& p = state_.plan;
  section("Import segment");
  if (!can_edit) ImGui::BeginDisabled();
  bool go = text_field("##imppath", "mesh file: STL, PLY or OBJ (CT frame)", p.import_path, button_width(1), bh);
  const float w2 = button_width(2);
  go |= text_field("##impseg", "segment name", p.import_segment, w2, bh);
  ImGui::SameLine();
  go |= ImGui::Button("Import [I]", ImVec2(w2, bh));
  if (go) plan_import();
  if (!can_edit) ImGui::EndDisabled();
}

void Session::draw_history_section(bool can_edit) {
  const float s = state_.ui.scale, bh = 52 * s;
  PlanState& p = state_.plan;
  section("History");
  const float w2 = button_width(2);
  if (p.applied == 0 || state_.job.running()) ImGui::BeginDisabled();
  if (ImGui::Button("Undo [Ctrl Z]", ImVec2(w2, bh))) plan_undo();
  if (p.applied == 0 || state_.job.running()) ImGui::EndDisabled();
  ImGui::SameLine();
  const bool can_redo = p.applied < p.ops.size() && !state_.job.running();
  if (!can_redo) ImGui::BeginDisabled();
  if (ImGui::Button("Redo [Ctrl Y]", ImVec2(w2, bh))) plan_redo();
  if (!can_redo) ImGui::EndDisabled();
  for (size_t i = 0; i < p.ops.size(); ++i) {
    const std::string t = plan::to_text(p.ops[i].op);
    if (i < p.applied) ImGui::TextWrapped("%zu  %s", i + 1, t.c_str());
    else ImGui::TextDisabled("%zu  %s (undone)", i + 1, t.c_str());
  }
  text_field("##script", "plan file", p.script_path, button_width(1), bh);
  if (ImGui::Button("Save plan", ImVec2(w2, bh))) plan_save(p.script_path);
  ImGui::SameLine();
  if (!can_edit) ImGui::BeginDisabled();
  if (ImGui::Button("Load plan", ImVec2(w2, bh))) plan_load(p.script_path);
  if (!can_edit) ImGui::EndDisabled();
  if (!p.autosave_error.empty()) ImGui::TextWrapped("%s", p.autosave_error.c_str());
  if (!p.message.empty()) ImGui::TextWrapped("%s", p.message.c_str());
}

// draw_navigate_panel: ui_nav.cpp (a free function over the NavController's state).

}  // namespace og::app
