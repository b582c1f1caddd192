// Plan mode's editing sections, drawn from the PlanController's state: each touch or key becomes
// a plan_action; the typed fields are edited in a copy that comes back as one SetFields.
#include <imgui.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "planning/holder.h"
#include "planning/landmarks.h"
#include "ui_plan.h"
#include "ui_widgets.h"

namespace og::app {
using namespace ui;
namespace a = plan_action;
namespace {

using Out = std::vector<PlanAction>;

void landmark_section(const PlanState& p, PlanFields& f, const PlanPanelView& v, Out& out) {
  const float s = v.scale, bh = 52 * s;
  const bool can_edit = v.can_edit;
  const auto& standard = plan::standard_landmarks();
  section("Landmarks");
  // The standard set, the placed ones ticked; placing one moves the choice on to the next unplaced.
  auto placed = [&](size_t i) { return p.result && p.result->landmarks.find(standard[i].name) != nullptr; };
  size_t n_placed = 0;
  for (size_t i = 0; i < standard.size(); ++i) n_placed += placed(i) ? 1 : 0;
  ImGui::Text("%zu of %zu standard landmarks placed", n_placed, standard.size());
  const std::string chosen(standard[size_t(f.landmark_choice)].name);
  {
    TallFrames tall(bh);
    ImGui::SetNextItemWidth(button_width(2));
    const std::string shown = (placed(size_t(f.landmark_choice)) ? "\xe2\x9c\x93 " : "   ") + chosen;
    if (ImGui::BeginCombo("##lmname", shown.c_str(), ImGuiComboFlags_HeightLargest)) {
      for (size_t i = 0; i < standard.size(); ++i) {
        const std::string row = (placed(i) ? "\xe2\x9c\x93 " : "   ") + std::string(standard[i].name);
        if (big_selectable(row.c_str(), int(i) == f.landmark_choice, bh)) f.landmark_choice = int(i);
      }
      ImGui::EndCombo();
    }
  }
  ImGui::SameLine();
  const bool can_click = can_edit && v.have_bone;
  if (!can_click) ImGui::BeginDisabled();
  const bool placing = p.tool == PlanState::Tool::PlaceLandmark;
  const std::string place = placing ? "Click: " + chosen : (placed(size_t(f.landmark_choice)) ? "Place again [N]" : "Place " + chosen + " [N]");
  if (tool_button(place.c_str(), placing, ImVec2(button_width(1), bh))) out.push_back(a::ToggleTool{PlanState::Tool::PlaceLandmark});
  disabled_wrapped(standard[size_t(f.landmark_choice)].description.data());
  if (placing) disabled_wrapped("Click the bone in the 3D view or a slice.");
  // Or typed: the position in the CT frame (LPS, mm); Enter or the button places it.
  {
    TallFrames tall(bh);
    ImGui::SetNextItemWidth(button_width(1) - 110 * s);
    ImGui::InputFloat3("##typedlm", f.typed_landmark_mm.data(), "%.1f");
    const bool enter = left_with_enter();
    ImGui::SameLine();
    if ((ImGui::Button("Place at", ImVec2(100 * s, bh)) || enter) && can_edit) out.push_back(a::PlaceTypedLandmark{});
  }
  if (p.result) {
    const float mw = 100 * s, sp = ImGui::GetStyle().ItemSpacing.x;
    for (const auto& l : p.result->landmarks.list()) {
      ImGui::PushID(l.name.c_str());
      {
        TallFrames tall(bh);
        ImGui::AlignTextToFramePadding();
      }
      ImGui::Text("%-5s %6.1f %6.1f %6.1f", l.name.c_str(), l.p_ct_mm.x(), l.p_ct_mm.y(), l.p_ct_mm.z());
      ImGui::SameLine(ImGui::GetWindowContentRegionMax().x - mw);
      const bool moving = p.tool == PlanState::Tool::MoveLandmark && p.moving_landmark == l.name;
      const bool is_chosen = l.name == chosen;
      if (tool_button(moving ? "Click..." : is_chosen ? "Move [M]" : "Move", moving, ImVec2(mw, bh))) out.push_back(a::MoveLandmark{l.name});
      // Second line: the new name, Rename (Enter in the field renames too) and Delete.
      const float fw = ImGui::GetContentRegionAvail().x - 2 * mw - 2 * sp;
      std::string typed;
      if (auto it = f.landmark_rename_fields.find(l.name); it != f.landmark_rename_fields.end()) typed = it->second;
      const std::string before = typed;
      bool rename = text_field("##rename", "new name", typed, fw, bh);
      if (typed != before) f.landmark_rename_fields[l.name] = typed;
      ImGui::SameLine();
      rename |= ImGui::Button("Rename", ImVec2(mw, bh));
      ImGui::SameLine();
      if (ImGui::Button("Delete", ImVec2(mw, bh))) out.push_back(a::RemoveLandmark{l.name});
      else if (rename) out.push_back(a::RenameLandmark{l.name});
      ImGui::PopID();
    }
  }
  if (!can_click) ImGui::EndDisabled();
  // Landmark files: 3D Slicer markups (.mrk.json) or CSV. Import is a plan operation; export
  // writes the current landmarks.
  if (!can_edit) ImGui::BeginDisabled();
  const bool enter = text_field("##lmfile", "landmark file: .mrk.json or .csv", f.landmarks_path, button_width(1), bh);
  const float w2 = button_width(2);
  if (ImGui::Button("Import landmarks", ImVec2(w2, bh)) || enter) out.push_back(a::ImportLandmarks{});
  if (!can_edit) ImGui::EndDisabled();
  ImGui::SameLine();
  const bool can_export = p.result && !p.result->landmarks.empty();
  if (!can_export) ImGui::BeginDisabled();
  if (ImGui::Button("Export landmarks", ImVec2(w2, bh))) out.push_back(a::ExportLandmarks{});
  if (!can_export) ImGui::EndDisabled();
}

void plane_section(const PlanState& p, PlanFields& f, const PlanPanelView& v, Out& out) {
  const float s = v.scale, bh = 52 * s;
  const bool can_edit = v.can_edit;
  section("Cutting plane");
  // Typing (and Enter) only sets the values: the cut is the button's, with the values shown.
  ImGui::SetNextItemWidth(button_width(1) - 90 * s);
  ImGui::InputFloat3("point mm", f.cut_point_mm.data(), "%.1f");
  ImGui::SetNextItemWidth(button_width(1) - 90 * s);
  ImGui::InputFloat3("normal", f.cut_normal.data(), "%.2f");
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::InputFloat("radius mm", &f.cut_radius_mm, 0, 0, "%.1f");
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::InputFloat("kerf mm", &f.cut_kerf_mm, 0, 0, "%.2f");
  ImGui::SetNextItemWidth(button_width(2));
  const bool first_cut = std::none_of(p.ops.begin(), p.ops.begin() + long(p.applied), [](const plan::Operation& o) {
    return std::holds_alternative<plan::OpThreshold>(o.op);
  });
  if (!first_cut) ImGui::BeginDisabled();
  ImGui::InputFloat("grid mm (0 = CT)", &f.resample_mm, 0, 0, "%.2f");
  if (!first_cut) ImGui::EndDisabled();
  // Nudging the typed plane: along its normal, and tilted about its two in-plane axes.
  const float w4 = button_width(4);
  const char* nudges[4] = {"-1 mm", "+1 mm", "tilt A", "tilt B"};
  for (int i = 0; i < 4; ++i) {
    if (i) ImGui::SameLine();
    if (ImGui::Button(nudges[i], ImVec2(w4, bh)))
      out.push_back(a::NudgePlane{i == 0 ? -1.0f : 1.0f, i == 2 ? 2.0f : 0.0f, i == 3 ? 2.0f : 0.0f, i < 2});
  }
  const float w2 = button_width(2);
  if (ImGui::Button("At cursor", ImVec2(w2, bh)) && v.cursor_mm)
    for (int k = 0; k < 3; ++k) f.cut_point_mm[size_t(k)] = (*v.cursor_mm)[k];
  ImGui::SameLine();
  const bool can_click = can_edit && v.have_bone;
  if (!can_click) ImGui::BeginDisabled();
  const bool picking = p.tool == PlanState::Tool::PlanePoints;
  char label[48];
  std::snprintf(label, sizeof label, picking ? "Click point %zu of 3" : "3 points [Shift C]", p.plane_points.size() + 1);
  if (tool_button(label, picking, ImVec2(w2, bh))) out.push_back(a::ToggleTool{PlanState::Tool::PlanePoints});
  if (!can_click) ImGui::EndDisabled();
  if (ImGui::Button(f.preview_cut ? "Hide [C]" : "Preview [C]", ImVec2(w2, bh))) f.preview_cut = !f.preview_cut;
  ImGui::SameLine();
  if (!can_edit) ImGui::BeginDisabled();
  if (ImGui::Button("Cut plane [X]", ImVec2(w2, bh))) out.push_back(a::CutPlane{});
  if (!can_edit) ImGui::EndDisabled();
}

void curve_section(const PlanState& p, PlanFields& f, const PlanPanelView& v, Out& out) {
  const float s = v.scale, bh = 52 * s;
  const bool can_edit = v.can_edit;
  section("Cutting curve");
  const float w2 = button_width(2);
  const bool can_click = can_edit && v.have_bone;
  if (!can_click) ImGui::BeginDisabled();
  const bool drawing = p.tool == PlanState::Tool::Curve;
  if (tool_button(drawing ? "Click the bone..." : "Curve [U]", drawing, ImVec2(w2, bh))) out.push_back(a::ToggleTool{PlanState::Tool::Curve});
  if (!can_click) ImGui::EndDisabled();
  ImGui::SameLine();
  if (ImGui::Button("Clear [Bksp]", ImVec2(w2, bh))) out.push_back(a::ClearCurve{});
  ImGui::Text("%zu points; cuts along the view direction", p.curve_points.size());
  ImGui::SetNextItemWidth(w2);
  ImGui::InputFloat("depth mm", &f.curve_depth_mm, 0, 0, "%.1f");
  ImGui::SetNextItemWidth(w2);
  ImGui::InputFloat("kerf mm##curve", &f.curve_kerf_mm, 0, 0, "%.2f");
  {
    TallFrames tall(bh);
    ImGui::Checkbox("closed", &f.curve_closed);
  }
  const bool ready = can_edit && p.curve_points.size() >= (f.curve_closed ? 3u : 2u);
  if (!ready) ImGui::BeginDisabled();
  if (ImGui::Button("Cut curve [Enter]", ImVec2(button_width(1), bh))) out.push_back(a::CutCurve{v.camera_forward});
  if (!ready) ImGui::EndDisabled();
}

// Templates: previewed from the landmarks placed so far (their cuts drawn in the 3D view), with
// kerf and extent to edit, then applied as ordinary cuts added to the history.
void template_section(const PlanState& p, PlanFields& f, const PlanPanelView& v, Out& out) {
  const float s = v.scale, bh = 52 * s;
  section("Templates");
  disabled_wrapped("From landmarks: Le Fort I needs U1, U6-L/R; mandible separation U1, L1; sagittal split Go and L6.");
  using K = plan::OpTemplate::Kind;
  const struct {
    const char* label;
    K kind;
  } kinds[] = {{"Le Fort I", K::LeFort1}, {"Mandible sep.", K::MandibleSeparation}, {"Sagittal split L", K::SagittalSplitL}, {"Sagittal split R", K::SagittalSplitR}};
  if (!v.can_edit) ImGui::BeginDisabled();
  const float w2 = button_width(2);
  for (int i = 0; i < 4; ++i) {
    if (i % 2) ImGui::SameLine();
    if (tool_button(kinds[i].label, p.template_preview == kinds[i].kind, ImVec2(w2, bh))) out.push_back(a::PreviewTemplate{kinds[i].kind});
  }
  if (p.template_preview) {
    const K k = *p.template_preview;
    const char* name = "";
    for (const auto& kd : kinds)
      if (kd.kind == k) name = kd.label;
    ImGui::SetNextItemWidth(w2);
    ImGui::InputFloat("kerf mm##tpl", &f.template_kerf_mm, 0, 0, "%.2f");
    if (k == K::LeFort1) {
      ImGui::SetNextItemWidth(w2);
      ImGui::InputFloat("height mm##tpl", &f.template_height_mm, 0, 0, "%.1f");
      disabled_wrapped("Height of the horizontal cut above the occlusal plane.");
    } else if (k == K::SagittalSplitL || k == K::SagittalSplitR) {
      ImGui::SetNextItemWidth(w2);
      ImGui::InputFloat("depth mm##tpl", &f.template_depth_mm, 0, 0, "%.1f");
      disabled_wrapped("How deep the split cut goes into the bone.");
    }
    if (!p.template_problem.empty()) {
      ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(1.0f, 0.55f, 0.45f, 1.0f));
      ImGui::TextWrapped("%s", p.template_problem.c_str());
      ImGui::PopStyleColor();
    } else {
      ImGui::TextWrapped("%zu cuts shown in orange in the 3D view.", p.template_cuts.size());
    }
    const bool ready = !p.template_cuts.empty();
    if (!ready) ImGui::BeginDisabled();
    const std::string apply = std::string("Apply ").append(name);
    if (ImGui::Button(apply.c_str(), ImVec2(button_width(1), bh))) out.push_back(a::ApplyTemplate{k});
    if (!ready) ImGui::EndDisabled();
  } else {
    disabled_wrapped("Touch a template to see its cuts before adding them.");
  }
  if (!v.can_edit) ImGui::EndDisabled();
}

void selected_segment(const PlanState& p, PlanFields& f, const PlanPanelView& v, Out& out) {
  const float s = v.scale, bh = 52 * s;
  const bool can_edit = v.can_edit;
  if (p.selected_segment < 0 || size_t(p.selected_segment) >= p.result->segments.size()) {
    ImGui::PushTextWrapPos(0.0f);
    ImGui::TextDisabled("Click a row (or G) to name, join or fade a segment.");
    ImGui::PopTextWrapPos();
    return;
  }
  const size_t i = size_t(p.selected_segment);
  ImGui::Text("Selected: %s  [G / Shift G]", p.result->segments[i].name.c_str());
  if (i < f.segment_opacity.size()) {
    TallFrames tall(bh);
    ImGui::SetNextItemWidth(button_width(1));
    ImGui::SliderFloat("##segop", &f.segment_opacity[i], 0.1f, 1.0f, "opacity %.1f  [Shift [ ]]");
  }
  const float w2 = button_width(2);
  if (!can_edit) ImGui::BeginDisabled();
  // The colour: the picker's value follows the case until it is edited; the release of an edit
  // (drag, picker or typed value) becomes a `color` operation.
  if (f.segment_color_for != int(i)) {
    const Eigen::Vector3f& c = p.result->segments[i].color;
    f.segment_color = {c.x(), c.y(), c.z()};
  }
  {
    TallFrames tall(bh);
    ImGui::SetNextItemWidth(button_width(1) - bh - ImGui::GetStyle().ItemInnerSpacing.x);
    if (ImGui::ColorEdit3("##segcolor", f.segment_color.data(), ImGuiColorEditFlags_Float)) f.segment_color_for = int(i);
  }
  const bool released = ImGui::IsItemDeactivatedAfterEdit() || (f.segment_color_for == int(i) && !ImGui::IsAnyItemActive());
  if (f.segment_color_for == int(i) && released) {
    f.segment_color_for = -1;
    out.push_back(a::ColorSelected{Eigen::Vector3f(f.segment_color.data())});
  }
  bool name = text_field("##segname", "new name", f.segment_name_field, w2, bh);
  ImGui::SameLine();
  name |= ImGui::Button("Name [Enter]", ImVec2(w2, bh));
  if (name) out.push_back(a::NameSelected{});
  bool join = text_field("##joininto", "into segment", f.join_into_field, w2, bh);
  ImGui::SameLine();
  join |= ImGui::Button("Join into [Enter]", ImVec2(w2, bh));
  if (join) out.push_back(a::JoinSelected{});
  if (!can_edit) ImGui::EndDisabled();
}

// The head holder (holder.h) the bone's threshold found: what it is, and the operation that
// leaves it out; once left out, what went.
void holder_section(const PlanState& p, const PlanPanelView& v, Out& out) {
  if (!p.result || p.result->holder_found.empty()) return;
  const auto& found = p.result->holder_found;
  if (holder_removed(p)) {
    double cm3 = 0;
    for (const auto& b : p.result->left_out) cm3 += b.volume_mm3 / 1000.0;
    char line[160];
    std::snprintf(line, sizeof line, "Head holder left out of the bone: %zu part%s, %.1f cm\xc2\xb3.", p.result->left_out.size(),
                  p.result->left_out.size() == 1 ? "" : "s", cm3);
    disabled_wrapped(line);
    return;
  }
  section("Head holder");
  std::string text = std::to_string(found.size()) + (found.size() == 1 ? " part looks" : " parts look") +
                     " like a head holder or table, not bone: at the scan's edge, " + plan::describe_value_test() + ".";
  for (const auto& b : found) {
    char line[160];
    std::snprintf(line, sizeof line, "\n  %.1f cm\xc2\xb3 at (%.0f, %.0f, %.0f) mm, %.0f HU", b.volume_mm3 / 1000.0,
                  b.centroid_mm.x(), b.centroid_mm.y(), b.centroid_mm.z(), double(b.dense_hu));
    text.append(line);
  }
  text_wrapped_whole(text);
  if (!v.can_edit) ImGui::BeginDisabled();
  if (ImGui::Button("Leave out the holder [O]", ImVec2(button_width(1), 52 * v.scale))) out.push_back(a::RemoveHolder{});
  if (!v.can_edit) ImGui::EndDisabled();
}

void segment_section(const PlanState& p, PlanFields& f, const PlanPanelView& v, Out& out) {
  const float s = v.scale, bh = 52 * s;
  section("Segments");
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::InputFloat("min fragment mm\xc2\xb3", &f.min_fragment_mm3, 0, 0, "%.0f");
  ImGui::Checkbox("merge small fragments", &f.merge_fragments);
  if (!v.can_edit) ImGui::BeginDisabled();
  if (ImGui::Button("Split into segments", ImVec2(button_width(1), bh))) out.push_back(a::Split{});
  if (!v.can_edit) ImGui::EndDisabled();
  // Under the button that made them (the holder's plates are segments until it is left out), so
  // that nothing above moves when it appears or goes.
  holder_section(p, v, out);
  if (!p.result) return;
  const size_t shown = std::min<size_t>(p.result->segments.size(), 12);
  for (size_t i = 0; i < shown; ++i) {
    const auto& seg = p.result->segments[i];
    ImGui::PushID(int(i));
    const ImVec4 col(seg.color.x(), seg.color.y(), seg.color.z(), 1.0f);
    ImGui::ColorButton("##c", col, ImGuiColorEditFlags_NoTooltip, ImVec2(28 * s, bh));
    ImGui::SameLine();
    if (i < f.segment_visible.size()) {
      TallFrames tall(bh);
      bool vis = f.segment_visible[i];
      if (ImGui::Checkbox("##v", &vis)) f.segment_visible[i] = vis;
    }
    ImGui::SameLine();
    char row[128];
    std::snprintf(row, sizeof row, "%s  %.1f cm\xc2\xb3", seg.name.c_str(), seg.volume_mm3 / 1000.0);
    ImGui::PushStyleVar(ImGuiStyleVar_ButtonTextAlign, ImVec2(0.0f, 0.5f));
    const bool clicked = tool_button(row, p.selected_segment == int(i), ImVec2(ImGui::GetContentRegionAvail().x, bh));
    ImGui::PopStyleVar();
    if (clicked) out.push_back(a::SelectSegment{int(i)});
    ImGui::PopID();
  }
  if (p.result->segments.size() > shown) ImGui::TextDisabled("+ %zu smaller segments (G selects them)", p.result->segments.size() - shown);
  selected_segment(p, f, v, out);
}

// The segment the Moves step acts on, chosen from a list of glove-sized rows (or G / Shift G).
void segment_chooser(const PlanState& p, const PlanPanelView& v, Out& out) {
  if (!p.result || p.result->segments.empty()) {
    disabled_wrapped("Split the bone into segments first (step 4).");
    return;
  }
  const float bh = 52 * v.scale;
  const auto& segs = p.result->segments;
  const bool has = p.selected_segment >= 0 && size_t(p.selected_segment) < segs.size();
  TallFrames tall(bh);
  ImGui::SetNextItemWidth(button_width(1));
  if (ImGui::BeginCombo("##movesegment", has ? segs[size_t(p.selected_segment)].name.c_str() : "choose the segment to move [G]",
                        ImGuiComboFlags_HeightLargest)) {
    for (size_t i = 0; i < segs.size(); ++i) {
      char row[128];
      std::snprintf(row, sizeof row, "%s  %.1f cm\xc2\xb3", segs[i].name.c_str(), segs[i].volume_mm3 / 1000.0);
      if (big_selectable(row, int(i) == p.selected_segment, bh)) out.push_back(a::SelectSegment{int(i)});
    }
    ImGui::EndCombo();
  }
}

void import_section(PlanFields& f, const PlanPanelView& v, Out& out) {
  const float s = v.scale, bh = 52 * s;
  section("Import segment");
  if (!v.can_edit) ImGui::BeginDisabled();
  bool go = text_field("##imppath", "mesh file: STL, PLY or OBJ (CT frame)", f.import_path, button_width(1), bh);
  const float w2 = button_width(2);
  go |= text_field("##impseg", "segment name", f.import_segment, w2, bh);
  ImGui::SameLine();
  go |= ImGui::Button("Import [I]", ImVec2(w2, bh));
  if (go) out.push_back(a::ImportSegment{});
  if (!v.can_edit) ImGui::EndDisabled();
}

void export_section(const PlanState& p, PlanFields& f, const PlanPanelView& v, Out& out) {
  const float s = v.scale, bh = 52 * s;
  section("Export the case");
  disabled_wrapped("Segments and planned positions as STL, the glTF scene, ITK transforms, landmarks (3D Slicer markups, CSV), "
                   "the movement table, the navigation plan and the plan script: what orthoguide plan run writes.");
  text_field("##exportdir", "folder", f.export_dir, button_width(1), bh);
  const bool can_export = p.result != nullptr && !v.busy;
  if (!can_export) ImGui::BeginDisabled();
  if (ImGui::Button("Export [Ctrl E]", ImVec2(button_width(1), bh))) out.push_back(a::ExportCase{});
  if (!can_export) ImGui::EndDisabled();

  section("Plan file");
  const float w2 = button_width(2);
  text_field("##script", "plan file", f.script_path, button_width(1), bh);
  if (ImGui::Button("Save plan [Ctrl S]", ImVec2(w2, bh))) out.push_back(a::Save{});
  ImGui::SameLine();
  if (!v.can_edit) ImGui::BeginDisabled();
  if (ImGui::Button("Load plan", ImVec2(w2, bh))) out.push_back(a::Load{});
  if (!v.can_edit) ImGui::EndDisabled();
  if (!p.autosave_error.empty()) ImGui::TextWrapped("%s", p.autosave_error.c_str());
}

void history_section(const PlanState& p, const PlanPanelView& v, Out& out) {
  const float s = v.scale, bh = 52 * s;
  section("History");
  const float w2 = button_width(2);
  if (p.applied == 0 || v.busy) ImGui::BeginDisabled();
  if (ImGui::Button("Undo [Ctrl Z]", ImVec2(w2, bh))) out.push_back(a::Undo{});
  if (p.applied == 0 || v.busy) ImGui::EndDisabled();
  ImGui::SameLine();
  const bool can_redo = p.applied < p.ops.size() && !v.busy;
  if (!can_redo) ImGui::BeginDisabled();
  if (ImGui::Button("Redo [Ctrl Y]", ImVec2(w2, bh))) out.push_back(a::Redo{});
  if (!can_redo) ImGui::EndDisabled();
  for (size_t i = 0; i < p.ops.size(); ++i) {
    const std::string t = short_script_line(plan::to_text(p.ops[i].op));
    if (i < p.applied) ImGui::TextWrapped("%zu  %s", i + 1, t.c_str());
    else ImGui::TextDisabled("%zu  %s (undone)", i + 1, t.c_str());
  }
}

}  // namespace

std::vector<PlanAction> draw_plan_recovery(const PlanState& p, const PlanPanelView& view) {
  Out out;
  if (!p.recover_ops) return out;  // an autosave newer than the saved plan: the work of a session that ended unsaved
  const float bh = 52 * view.scale;
  const float w2 = button_width(2);
  const std::string label = std::string("Recover unsaved plan (").append(std::to_string(*p.recover_ops))
                                .append(" operations, ").append(p.recover_time).append(")");
  if (ImGui::Button(label.c_str(), ImVec2(button_width(1), bh))) out.push_back(a::Recover{});
  if (ImGui::Button("Discard", ImVec2(w2, bh))) out.push_back(a::DiscardAutosave{});
  return out;
}

std::vector<PlanAction> draw_plan_step(const PlanState& p, const PlanPanelView& view) {
  Out out;
  PlanFields f = p;  // the typed values, edited here, handed back as one SetFields
  switch (p.step) {
    case PlanStep::Case: break;  // the Session's (the CT and its surface)
    case PlanStep::Landmarks: landmark_section(p, f, view, out); break;
    case PlanStep::Osteotomy:
      template_section(p, f, view, out);
      plane_section(p, f, view, out);
      curve_section(p, f, view, out);
      break;
    case PlanStep::Segments:
      segment_section(p, f, view, out);
      import_section(f, view, out);
      break;
    case PlanStep::Moves:
      segment_chooser(p, view, out);
      draw_move_section(p, f, view, out);
      break;
    case PlanStep::Check:
      draw_movement_table(p, f, view, out);
      draw_collision_section(p, f);
      if (p.result && std::none_of(p.result->segments.begin(), p.result->segments.end(), [](const plan::CaseSegment& c) { return c.moved(); }))
        disabled_wrapped("Nothing to check yet: move a segment first (Moves).");
      break;
    case PlanStep::Export:
      export_section(p, f, view, out);
      history_section(p, view, out);
      break;
  }
  if (!(f == static_cast<const PlanFields&>(p))) out.insert(out.begin(), a::SetFields{std::move(f)});
  return out;
}

}  // namespace og::app
