// NHP mode, the UI side: the panel (photograph, camera, markers, result, apply), drawn from the
// NhpController's state and returning actions, and the photo view with the markers numbered and
// matched.
#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "session.h"
#include "ui_nhp.h"
#include "ui_theme.h"
#include "ui_widgets.h"

namespace og::app {
using namespace ui;

namespace {
void photo_step(const NhpState& n, const NhpPanelView& view, std::vector<NhpAction>& out);
void markers_step(const NhpState& n, const NhpPanelView& view, std::vector<NhpAction>& out);
void solve_step(const NhpState& n, const NhpPanelView& view, std::vector<NhpAction>& out);
void apply_step(const NhpState& n, const NhpPanelView& view, std::vector<NhpAction>& out);
}  // namespace

std::vector<NhpAction> draw_nhp_panel(const NhpState& n, const NhpPanelView& view) {
  namespace a = nhp_action;
  std::vector<NhpAction> out;
  const float s = view.scale, bh = 52 * s;
  // The steps: Photo, Markers, Solve, Apply; the outcome of the last action under the bar.
  static const char* const kCaptions[kNhpStepCount] = {"Photo", "Markers", "Solve", "Apply"};
  const char* names[kNhpStepCount];
  for (int i = 0; i < kNhpStepCount; ++i) names[i] = nhp_step_name(NhpStep(i));
  const auto done = nhp_steps_done(n, view.case_in_nhp);
  const NhpStep next = suggested_nhp_step(done);
  if (const auto go = step_bar(kCaptions, names, kNhpStepCount, done.data(), int(n.step), int(next), s,
                               static_cast<ImFont*>(small_font()), static_cast<ImFont*>(big_font())))
    out.push_back(a::SetStep{NhpStep(*go)});
  message_box(n.message, ImVec4(0.85f, 0.90f, 0.95f, 1.0f));
  ImGui::Separator();
  ImGui::BeginChild("##nhpstep", ImVec2(0, 0), false);
  switch (n.step) {
    case NhpStep::Photo: photo_step(n, view, out); break;
    case NhpStep::Markers: markers_step(n, view, out); break;
    case NhpStep::Solve: solve_step(n, view, out); break;
    case NhpStep::Apply: apply_step(n, view, out); break;
  }
  if (next_step_button(next != n.step && done[size_t(n.step)], nhp_step_name(next), bh)) out.push_back(a::SetStep{next});
  ImGui::EndChild();
  return out;
}

namespace {

namespace a = nhp_action;
using F = a::SetText::Field;
using Out = std::vector<NhpAction>;

void photo_step(const NhpState& n, const NhpPanelView& view, Out& out) {
  const float s = view.scale, bh = 52 * s;
  const bool idle = !view.busy;
  disabled_wrapped("From one photograph of the patient in NHP with ceramic markers, and the CT with the same markers (POSIT). "
                   "The CT with the markers is opened in Plan step 1.");

  section("Photograph");
  std::string photo_path = n.photo_path;
  bool go = text_field("##photo", "photo file (JPEG, PNG, TIFF)", photo_path, button_width(1), bh);
  if (photo_path != n.photo_path) out.push_back(a::SetText{F::PhotoPath, photo_path});
  if (!idle) ImGui::BeginDisabled();
  go |= ImGui::Button("Load photograph", ImVec2(button_width(1), bh));
  if (go && idle) out.push_back(a::LoadPhoto{});
  if (!idle) ImGui::EndDisabled();
  if (n.photo) ImGui::Text("%d x %d px", n.photo->width, n.photo->height);
  else ImGui::TextDisabled("none loaded");

  section("Camera (eq. 11)");
  const float w2 = button_width(2);
  a::SetLens lens{n.focal_mm, n.sensor_mm, n.f_px};
  ImGui::SetNextItemWidth(w2);
  bool lens_changed = ImGui::InputFloat("lens mm", &lens.focal_mm, 0, 0, "%.1f");
  ImGui::SetNextItemWidth(w2);
  lens_changed |= ImGui::InputFloat("sensor width mm", &lens.sensor_mm, 0, 0, "%.2f");
  ImGui::SetNextItemWidth(w2);
  lens_changed |= ImGui::InputFloat("or f px", &lens.f_px, 0, 0, "%.1f");
  if (lens_changed) out.push_back(lens);
  std::string camera_file = n.camera_file;
  const bool read_calibration = text_field("##camfile", "or a calibration: camera.json", camera_file, button_width(1), bh * 0.8f);
  if (camera_file != n.camera_file) out.push_back(a::SetText{F::CameraFile, camera_file});
  if (camera_file != n.calibration_from) {
    // Typed but not read yet: the file is read on Enter or this button, never while drawing.
    if (ImGui::Button(camera_file.empty() ? "Use the lens fields" : "Use this calibration", ImVec2(button_width(1), bh * 0.8f)) ||
        read_calibration)
      out.push_back(a::LoadCalibration{});
  } else if (read_calibration) {
    out.push_back(a::LoadCalibration{});
  }
  if (n.calibration) ImGui::TextWrapped("calibration: %s", n.calibration_from.c_str());
  if (n.photo) {
    if (n.camera) {
      ImGui::TextWrapped("f = %.2f px, principal point %.1f, %.1f px", n.camera->f_px, n.camera->cx_px, n.camera->cy_px);
    } else {
      ImGui::PushTextWrapPos(0.0f);
      ImGui::TextColored(ImVec4(1.0f, 0.45f, 0.40f, 1.0f), "%s", n.camera_problem.c_str());
      ImGui::PopTextWrapPos();
    }
  }

}

void markers_step(const NhpState& n, const NhpPanelView& view, Out& out) {
  const float s = view.scale, bh = 52 * s;
  const bool idle = !view.busy;
  section("Markers");
  // The CT spheres' diameter, when the box says it: the fits then place the centres better.
  float diameter = n.marker_diameter_mm;
  disabled_wrapped("The CT spheres' diameter, mm (0: each fit measures it)");
  ImGui::SetNextItemWidth(button_width(1));
  if (ImGui::InputFloat("##marker_diameter", &diameter, 0, 0, "%.2f", ImGuiInputTextFlags_EnterReturnsTrue) ||
      (ImGui::IsItemDeactivatedAfterEdit() && diameter != n.marker_diameter_mm))
    out.push_back(a::SetMarkerDiameter{diameter});
  if (!idle || !n.photo) ImGui::BeginDisabled();
  if (ImGui::Button("Detect markers [D]", ImVec2(button_width(1), bh))) out.push_back(a::Detect{});
  const float w3 = button_width(3);
  if (tool_button("Add", n.tool == NhpState::Tool::Add, ImVec2(w3, bh))) out.push_back(a::ToggleTool{NhpState::Tool::Add});
  ImGui::SameLine();
  const bool has_sel = n.selected_marker >= 0 && size_t(n.selected_marker) < n.photo_markers.size();
  if (!has_sel) ImGui::BeginDisabled();
  if (tool_button("Move", n.tool == NhpState::Tool::Move, ImVec2(w3, bh))) out.push_back(a::ToggleTool{NhpState::Tool::Move});
  ImGui::SameLine();
  if (ImGui::Button("Delete", ImVec2(w3, bh))) out.push_back(a::DeleteSelected{});
  if (!has_sel) ImGui::EndDisabled();
  if (!idle || !n.photo) ImGui::EndDisabled();
  ImGui::Text("%zu in the photograph, %zu in the CT", n.photo_markers.size(), n.ct_markers.size());
  if (!n.ct_markers.empty()) ImGui::TextDisabled("CT: x y z (mm), fit \xc3\x98 (mm), misfit");
  for (size_t i = 0; i < n.ct_markers.size() && i < 24; ++i) {
    const auto& m = n.ct_markers[i];
    ImGui::PushID(int(i));
    if (ImGui::SmallButton("x")) out.push_back(a::DeleteCtMarker{int(i)});
    ImGui::SameLine();
    if (m.diameter_mm > 0)
      ImGui::TextDisabled("CT %zu %.1f %.1f %.1f \xc3\x98%.2f %.0f%%", i + 1, m.centre_ct_mm.x(), m.centre_ct_mm.y(), m.centre_ct_mm.z(),
                          m.diameter_mm, 100.0 * m.fit_residual_fraction);
    else  // placed by hand, or not fitted
      ImGui::TextDisabled("CT %zu %.1f %.1f %.1f (not fitted)", i + 1, m.centre_ct_mm.x(), m.centre_ct_mm.y(), m.centre_ct_mm.z());
    ImGui::PopID();
  }
  if (!idle || !view.have_cursor) ImGui::BeginDisabled();
  if (ImGui::Button("Add CT marker at the slice cursor", ImVec2(button_width(1), bh * 0.8f))) out.push_back(a::AddCtMarkerAtCursor{});
  if (!idle || !view.have_cursor) ImGui::EndDisabled();
  // Manual pairing: the selected photo marker is which CT marker.
  if (has_sel && !n.ct_markers.empty()) {
    int partner = -1;
    for (const auto& pr : n.manual_pairs)
      if (pr.photo == n.selected_marker) partner = pr.ct;
    char cur[48];
    if (partner >= 0) std::snprintf(cur, sizeof cur, "photo %d = CT %d", n.selected_marker + 1, partner + 1);
    else std::snprintf(cur, sizeof cur, "photo %d = CT ?", n.selected_marker + 1);
    ImGui::SetNextItemWidth(button_width(1));
    if (ImGui::BeginCombo("##pair", cur)) {
      for (size_t i = 0; i < n.ct_markers.size(); ++i) {
        char b[24];
        std::snprintf(b, sizeof b, "CT %zu", i + 1);
        if (big_selectable(b, int(i) == partner, bh)) out.push_back(a::PairSelected{int(i)});
      }
      ImGui::EndCombo();
    }
  }
  bool use_pairs = n.use_manual_pairs;
  if (ImGui::Checkbox("use my pairing", &use_pairs)) out.push_back(a::UseManualPairs{use_pairs});
  if (!n.manual_pairs.empty()) {
    ImGui::SameLine();
    if (ImGui::SmallButton("clear")) out.push_back(a::ClearPairs{});
    ImGui::TextDisabled("%zu pairs set by hand", n.manual_pairs.size());
  }

}

void solve_step(const NhpState& n, const NhpPanelView& view, Out& out) {
  const float s = view.scale, bh = 52 * s;
  const bool idle = !view.busy;
  section("Head position (POSIT, refined)");
  const bool can_solve = idle && n.photo_markers.size() >= 4 && n.ct_markers.size() >= 4;
  if (!can_solve) ImGui::BeginDisabled();
  if (ImGui::Button("Solve [Enter]", ImVec2(button_width(1), bh))) out.push_back(a::Solve{});
  if (!can_solve) ImGui::EndDisabled();
  if (n.solution) {
    const auto& sol = *n.solution;
    ImGui::SetWindowFontScale(1.6f);
    ImGui::Text("roll  %+.2f\xc2\xb0", sol.angles.roll_deg);
    ImGui::Text("pitch %+.2f\xc2\xb0", sol.angles.pitch_deg);
    ImGui::Text("yaw   %+.2f\xc2\xb0", sol.angles.yaw_deg);
    ImGui::SetWindowFontScale(1.0f);
    ImGui::Text("SD %.2f / %.2f / %.2f\xc2\xb0", sol.refined.sd_roll_pitch_yaw_deg.x(), sol.refined.sd_roll_pitch_yaw_deg.y(),
                sol.refined.sd_roll_pitch_yaw_deg.z());
    if (sol.refined.sd_object_part_deg.norm() > 0)
      ImGui::TextDisabled("of which CT markers %.2f / %.2f / %.2f\xc2\xb0", sol.refined.sd_object_part_deg.x(),
                          sol.refined.sd_object_part_deg.y(), sol.refined.sd_object_part_deg.z());
    ImGui::TextWrapped("reprojection RMS %.2f px (POSIT %.2f px, %d iterations)", sol.refined.rms_px, sol.posit_rms_px,
                       sol.posit.iterations);
    for (size_t i = 0; i < sol.correspondence.pairs.size() && i < 16; ++i)
      ImGui::TextDisabled("photo %d = CT %d: %.2f px", sol.correspondence.pairs[i].photo + 1, sol.correspondence.pairs[i].ct + 1,
                          sol.refined.residuals_px[i]);
    if (sol.correspondence.ambiguous)
      ImGui::TextColored(ImVec4(1.0f, 0.45f, 0.40f, 1.0f), "Ambiguous pairing: check the numbers.");
  } else {
    ImGui::TextDisabled("not solved");
  }
}

void apply_step(const NhpState& n, const NhpPanelView& view, Out& out) {
  const float s = view.scale, bh = 52 * s;
  const bool idle = !view.busy;
  section("Apply to the case");
  if (n.solution) {
    const auto& sol = *n.solution;
    ImGui::Text("roll %+.2f\xc2\xb0  pitch %+.2f\xc2\xb0  yaw %+.2f\xc2\xb0", sol.angles.roll_deg, sol.angles.pitch_deg, sol.angles.yaw_deg);
    const float w = button_width(3);
    if (tool_button("Photo", n.view_photo, ImVec2(w, bh))) out.push_back(a::ShowPhoto{});
    ImGui::SameLine();
    if (tool_button("Before", !n.view_photo && !n.show_after, ImVec2(w, bh))) out.push_back(a::ShowSkull{false});
    ImGui::SameLine();
    if (tool_button("After", !n.view_photo && n.show_after, ImVec2(w, bh))) out.push_back(a::ShowSkull{true});
    if (!idle || !view.have_volume) ImGui::BeginDisabled();
    if (ImGui::Button("Apply to case [A]", ImVec2(button_width(1), bh))) out.push_back(a::ApplyToCase{});
    if (!idle || !view.have_volume) ImGui::EndDisabled();
  } else {
    ImGui::TextDisabled("Solve first (step 3).");
  }
  if (view.case_in_nhp) ImGui::TextWrapped("The case is in its natural head position.");
}

}  // namespace

void Session::draw_photo_view(float x, float y, float w, float h) {
  const NhpState& n = nhp_.state();
  ImGui::SetNextWindowPos(ImVec2(x, y));
  ImGui::SetNextWindowSize(ImVec2(w, h));
  ImGui::PushStyleVar(ImGuiStyleVar_WindowPadding, ImVec2(0, 0));
  if (ImGui::Begin("##photo", nullptr, kFixedView)) {
    if (photo_uploaded_ != n.photo.get()) {
      photo_texture_.upload(*n.photo);
      photo_uploaded_ = n.photo.get();
    }
    const ImVec2 p0 = ImGui::GetCursorScreenPos(), size = ImGui::GetContentRegionAvail();
    const float scale = std::min(size.x / float(n.photo->width), size.y / float(n.photo->height));
    const ImVec2 img(float(n.photo->width) * scale, float(n.photo->height) * scale);
    const ImVec2 o(p0.x + (size.x - img.x) * 0.5f, p0.y + (size.y - img.y) * 0.5f);
    ImDrawList* dl = ImGui::GetWindowDrawList();
    dl->AddImage(reinterpret_cast<ImTextureID>(static_cast<intptr_t>(photo_texture_.id())), o, ImVec2(o.x + img.x, o.y + img.y));
    auto to_screen = [&](const Eigen::Vector2d& px) { return ImVec2(o.x + float(px.x()) * scale, o.y + float(px.y()) * scale); };
    // Markers: numbered circles; matched ones green with their CT number and the projected CT
    // marker (residual drawn 50x so that sub-pixel errors show).
    const float sc = state_.ui.scale;
    const auto circle_radius = [&](const nhp::PhotoMarker& m) { return std::max(9.0f * sc, float(m.radius_px) * scale + 4.0f); };
    ui::LabelPlacer labels(o, ImVec2(o.x + img.x, o.y + img.y));
    for (const auto& m : n.photo_markers) {  // no label covers a marker
      const ImVec2 c = to_screen(m.centre_px);
      const float r = circle_radius(m);
      labels.reserve(ImVec2(c.x - r, c.y - r), ImVec2(c.x + r, c.y + r));
    }
    for (size_t i = 0; i < n.photo_markers.size(); ++i) {
      const auto& m = n.photo_markers[i];
      const ImVec2 c = to_screen(m.centre_px);
      int ct = -1;
      Eigen::Vector2d proj(0, 0);
      if (n.solution)
        for (const auto& pr : n.solution->correspondence.pairs)
          if (pr.photo == int(i)) {
            ct = pr.ct;
            if (n.camera && size_t(pr.ct) < n.ct_markers.size())
              proj = nhp::project_distorted(*n.camera, n.solution->refined.pose.apply(n.ct_markers[size_t(pr.ct)].centre_ct_mm));
          }
      const ImU32 col = ct >= 0 ? IM_COL32(80, 230, 120, 255) : IM_COL32(255, 210, 60, 255);
      const float r = circle_radius(m);
      dl->AddCircle(c, r, col, 24, int(i) == n.selected_marker ? 4.0f : 2.0f);
      char label[48];
      if (ct >= 0) std::snprintf(label, sizeof label, "%zu = CT %d", i + 1, ct + 1);
      else std::snprintf(label, sizeof label, "%zu", i + 1);
      const ImVec2 ts = ImGui::CalcTextSize(label), asked(c.x + r + 3, c.y - r - 3);
      const ImVec2 at = labels.place(asked, ImVec2(ts.x + 6, ts.y + 2));
      if (ui::LabelPlacer::moved(asked, at)) dl->AddLine(c, ImVec2(at.x - 3, at.y + 0.5f * ts.y), col, 1.5f);
      dl->AddRectFilled(ImVec2(at.x - 3, at.y - 1), ImVec2(at.x + ts.x + 3, at.y + ts.y + 1), IM_COL32(0, 0, 0, 170), 3.0f);
      dl->AddText(at, col, label);
      if (ct >= 0) {
        const Eigen::Vector2d d = (proj - m.centre_px) * 50.0;
        dl->AddLine(c, to_screen(m.centre_px + d), IM_COL32(255, 80, 80, 255), 2.0f);
      }
    }
    ImGui::InvisibleButton("##photocanvas", size);
    if (ImGui::IsItemHovered() && ImGui::IsMouseReleased(ImGuiMouseButton_Left)) {
      const ImVec2 mp = ImGui::GetIO().MousePos;
      const Eigen::Vector2d px((mp.x - o.x) / scale, (mp.y - o.y) / scale);
      if (px.x() >= 0 && px.y() >= 0 && px.x() < n.photo->width && px.y() < n.photo->height) nhp_apply(nhp_action::ClickPhoto{px});
    }
    const char* hint = n.tool == NhpState::Tool::Add    ? "Click where the marker is"
                       : n.tool == NhpState::Tool::Move ? "Click the marker's new place"
                       : n.solution                     ? "green: matched (photo = CT number); red: reprojection error x50"
                                                        : "click a marker to select it";
    dl->AddText(ImVec2(p0.x + 12 * sc, p0.y + size.y - 30 * sc), IM_COL32(230, 230, 230, 255), hint);
  }
  ImGui::End();
  ImGui::PopStyleVar();
}

}  // namespace og::app
