// The side panel: one section per mode, drawn from the session state.
#include <imgui.h>

#include <cstdio>
#include <filesystem>

#include "engine/isosurface.h"
#include "session.h"
#include "ui_theme.h"

namespace og::app {
namespace {

void section(const char* title) {
  ImGui::Spacing();
  ImGui::TextColored(ImVec4(0.55f, 0.80f, 1.0f, 1.0f), "%s", title);
  ImGui::Separator();
}

// Big buttons in rows of `per_row`, full panel width.
float button_width(int per_row) {
  const float avail = ImGui::GetContentRegionAvail().x, sp = ImGui::GetStyle().ItemSpacing.x;
  return (avail - sp * float(per_row - 1)) / float(per_row);
}

}  // namespace

void Session::draw_side_panel(float x, float y, float w, float h) {
  ImGui::SetNextWindowPos(ImVec2(x, y));
  ImGui::SetNextWindowSize(ImVec2(w, h));
  if (ImGui::Begin("##side", nullptr, kFixedPanel)) {
    switch (state_.mode) {
      case Mode::Plan: draw_plan_panel(); break;
      case Mode::Nhp: draw_nhp_panel(); break;
      case Mode::Navigate: draw_navigate_panel(); break;
    }
  }
  ImGui::End();
}

void Session::draw_plan_panel() {
  const float s = state_.ui.scale, bh = 52 * s;
  const CaseData& c = state_.case_data;
  section("Case");
  if (c.path.empty()) {
    ImGui::TextWrapped("No case open. Start orthoguide with a CT: a DICOM folder, .inv3 or .nii.");
  } else {
    ImGui::TextWrapped("%s", std::filesystem::path(c.path).filename().string().c_str());
    if (c.volume) {
      const Volume& v = *c.volume;
      ImGui::Text("%d x %d x %d voxels", v.dims[0], v.dims[1], v.dims[2]);
      ImGui::Text("%.3f x %.3f x %.3f mm", v.spacing_mm.x(), v.spacing_mm.y(), v.spacing_mm.z());
      if (!v.modality.empty()) ImGui::Text("Modality %s", v.modality.c_str());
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
  const float s = state_.ui.scale, bh = 52 * s;
  PlanState& p = state_.plan;
  const bool can_edit = state_.case_data.volume && !state_.job.running();
  const auto& standard = plan::standard_landmarks();

  section("Landmarks");
  {
    std::vector<const char*> names;
    for (const auto& l : standard) names.push_back(l.name.data());
    ImGui::SetNextItemWidth(button_width(2));
    ImGui::Combo("##lmname", &p.landmark_choice, names.data(), int(names.size()));
    ImGui::SameLine();
    if (!can_edit) ImGui::BeginDisabled();
    if (ImGui::Button(p.placing_landmark ? "Click the bone..." : "Place [N]", ImVec2(button_width(1), bh))) p.placing_landmark = !p.placing_landmark;
    if (!can_edit) ImGui::EndDisabled();
    ImGui::TextDisabled("%s", standard[size_t(p.landmark_choice)].description.data());
    if (p.result) {
      for (const auto& l : p.result->landmarks.list())
        ImGui::Text("%-5s %6.1f %6.1f %6.1f  %s", l.name.c_str(), l.p_ct_mm.x(), l.p_ct_mm.y(), l.p_ct_mm.z(),
                    l.segment.empty() ? "" : l.segment.c_str());
    }
  }

  section("Cutting plane");
  ImGui::SetNextItemWidth(button_width(1));
  ImGui::InputFloat3("point mm", p.cut_point_mm.data(), "%.1f");
  ImGui::SetNextItemWidth(button_width(1));
  ImGui::InputFloat3("normal", p.cut_normal.data(), "%.2f");
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::InputFloat("radius mm", &p.cut_radius_mm, 0, 0, "%.1f");
  ImGui::SetNextItemWidth(button_width(2));
  ImGui::InputFloat("kerf mm", &p.cut_kerf_mm, 0, 0, "%.2f");
  const float w3 = button_width(3);
  if (ImGui::Button("At cursor", ImVec2(w3, bh)) && state_.view.cursor_mm)
    for (int a = 0; a < 3; ++a) p.cut_point_mm[size_t(a)] = (*state_.view.cursor_mm)[a];
  ImGui::SameLine();
  if (ImGui::Button(p.preview_cut ? "Hide [C]" : "Preview [C]", ImVec2(w3, bh))) p.preview_cut = !p.preview_cut;
  ImGui::SameLine();
  if (!can_edit) ImGui::BeginDisabled();
  if (ImGui::Button("Cut", ImVec2(w3, bh))) {
    plan::OpCutPlane c;
    c.name = "plane-" + std::to_string(p.applied + 1);
    c.point_mm = Eigen::Vector3f(p.cut_point_mm.data()).cast<double>();
    c.normal = Eigen::Vector3f(p.cut_normal.data()).cast<double>();
    c.radius_mm = p.cut_radius_mm;
    c.kerf_mm = p.cut_kerf_mm;
    if (c.normal.norm() < 1e-6 || !(c.radius_mm > 0) || !(c.kerf_mm > 0)) {
      p.message = "The cut needs a non-zero normal, a positive radius and kerf.";
    } else {
      p.preview_cut = false;
      plan_push(c);
    }
  }
  if (!can_edit) ImGui::EndDisabled();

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
  if (p.result) {
    for (size_t i = 0; i < p.result->segments.size() && i < 12; ++i) {
      const auto& seg = p.result->segments[i];
      ImGui::PushID(int(i));
      bool vis = p.segment_visible[i];
      const ImVec4 col(seg.color.x(), seg.color.y(), seg.color.z(), 1.0f);
      ImGui::ColorButton("##c", col, ImGuiColorEditFlags_NoTooltip, ImVec2(28 * s, 28 * s));
      ImGui::SameLine();
      if (ImGui::Checkbox("##v", &vis)) p.segment_visible[i] = vis;
      ImGui::SameLine();
      ImGui::Text("%s  %.1f cm\xc2\xb3", seg.name.c_str(), seg.volume_mm3 / 1000.0);
      ImGui::PopID();
    }
    if (p.result->segments.size() > 12) ImGui::TextDisabled("+ %zu smaller segments", p.result->segments.size() - 12);
  }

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
  ImGui::SetNextItemWidth(button_width(1));
  char path[512];
  std::snprintf(path, sizeof path, "%s", p.script_path.c_str());
  if (ImGui::InputText("##script", path, sizeof path)) p.script_path = path;
  if (ImGui::Button("Save plan", ImVec2(w2, bh))) plan_save(p.script_path);
  ImGui::SameLine();
  if (!can_edit) ImGui::BeginDisabled();
  if (ImGui::Button("Load plan", ImVec2(w2, bh))) plan_load(p.script_path);
  if (!can_edit) ImGui::EndDisabled();
  if (!p.message.empty()) ImGui::TextWrapped("%s", p.message.c_str());
}

void Session::draw_nhp_panel() {
  section("Natural head position");
  ImGui::TextWrapped(
      "Reorients the CT to the patient's natural head position from one photograph with markers (POSIT).");
  ImGui::Spacing();
  ImGui::TextDisabled("Photograph: none loaded");
  ImGui::TextDisabled("NHP frame: not set (the CT frame is used)");
  ImGui::Spacing();
  ImGui::TextWrapped("Photograph import, marker detection and the pose solver are not part of this build yet.");
  section("Camera");
  ImGui::TextDisabled("Focal length, sensor width: not set");
}

void Session::draw_navigate_panel() {
  section("Navigation");
  ImGui::TextWrapped("Tracks the maxilla with an optical tracker and shows each landmark's distance to its plan.");
  ImGui::Spacing();
  ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(1.0f, 0.75f, 0.35f, 1.0f));
  ImGui::TextWrapped("No tracker source: tracker drivers are not part of this build yet. No poses are shown.");
  ImGui::PopStyleColor();
  section("Plan");
  ImGui::TextDisabled("No plan loaded");
}

}  // namespace og::app
