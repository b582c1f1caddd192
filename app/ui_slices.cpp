// The three slice views (axial, coronal, sagittal), linked to the 3D cursor.
#include <imgui.h>

#include <cstdio>

#include "session.h"
#include "ui_theme.h"

namespace og::app {
namespace {

struct Edge {
  const char* left;
  const char* right;
  const char* top;
  const char* bottom;
  const char* title;
};
// Radiological for axial/coronal (patient right on screen left), cephalometric for sagittal.
constexpr Edge kEdges[3] = {{"R", "L", "A", "P", "Axial"}, {"R", "L", "S", "I", "Coronal"}, {"P", "A", "S", "I", "Sagittal"}};

}  // namespace

void Session::draw_slices(float x, float y, float w, float h) {
  ImGui::SetNextWindowPos(ImVec2(x, y));
  ImGui::SetNextWindowSize(ImVec2(w, h));
  ImGui::PushStyleVar(ImGuiStyleVar_WindowPadding, ImVec2(4, 4));
  ImGui::PushStyleVar(ImGuiStyleVar_ItemSpacing, ImVec2(4, 4));
  if (ImGui::Begin("##slices", nullptr, kFixedView)) {
    const ImGuiIO& io = ImGui::GetIO();
    const float header = ImGui::GetTextLineHeightWithSpacing();
    const float cell_h = (ImGui::GetContentRegionAvail().y - 2 * 4) / 3.0f;
    for (int v = 0; v < 3; ++v) {
      SliceView& sv = state_.view.slices[size_t(v)];
      const Eigen::Vector3f n = sv.normal();
      const bool nhp = !sv.frame.isIdentity(1e-6f);
      ImGui::Text("%s%s  %.1f mm", kEdges[v].title, nhp ? " (NHP)" : "", sv.center_mm.dot(n.cwiseAbs()));
      const ImVec2 p0 = ImGui::GetCursorScreenPos();
      const ImVec2 size(ImGui::GetContentRegionAvail().x, std::max(10.0f, cell_h - header));
      sv.width_px = size.x;
      sv.height_px = size.y;
      gfx::RenderTarget& target = slice_targets_[size_t(v)];
      target.resize(int(size.x * io.DisplayFramebufferScale.x), int(size.y * io.DisplayFramebufferScale.y));
      const SliceDrawn now{sv, target.width(), target.height(), volume_generation_};
      if (slices_drawn_[size_t(v)] != now) {
        renderer_.render_slice(target, sv);
        ++render_counts_.slices;
        slices_drawn_[size_t(v)] = now;
      }
      ImGui::PushID(v);
      ImGui::InvisibleButton("##slice", size);
      ImGui::PopID();
      ImDrawList* dl = ImGui::GetWindowDrawList();
      dl->AddImage(reinterpret_cast<ImTextureID>(static_cast<intptr_t>(target.texture())), p0, ImVec2(p0.x + size.x, p0.y + size.y),
                   ImVec2(0, 1), ImVec2(1, 0));
      // Cursor crosshair.
      if (state_.view.cursor_mm) {
        const Eigen::Vector2f c = sv.to_pixel(*state_.view.cursor_mm);
        const ImU32 col = IM_COL32(255, 210, 60, 200);
        dl->AddLine(ImVec2(p0.x, p0.y + c.y()), ImVec2(p0.x + size.x, p0.y + c.y()), col, 1.0f);
        dl->AddLine(ImVec2(p0.x + c.x(), p0.y), ImVec2(p0.x + c.x(), p0.y + size.y), col, 1.0f);
      }
      const ImU32 tc = IM_COL32(255, 220, 120, 255);
      const float fh = ImGui::GetFontSize();
      dl->AddText(ImVec2(p0.x + 4, p0.y + size.y * 0.5f - fh * 0.5f), tc, kEdges[v].left);
      dl->AddText(ImVec2(p0.x + size.x - fh, p0.y + size.y * 0.5f - fh * 0.5f), tc, kEdges[v].right);
      dl->AddText(ImVec2(p0.x + size.x * 0.5f - fh * 0.3f, p0.y + 2), tc, kEdges[v].top);
      dl->AddText(ImVec2(p0.x + size.x * 0.5f - fh * 0.3f, p0.y + size.y - fh - 2), tc, kEdges[v].bottom);
      char wl[48];
      std::snprintf(wl, sizeof wl, "W %.0f L %.0f", sv.window_hu, sv.level_hu);
      dl->AddText(ImVec2(p0.x + 4, p0.y + 2), IM_COL32(200, 200, 200, 255), wl);

      // Click sets the cursor (in plane); the wheel steps the slice along its normal by one voxel.
      if (ImGui::IsItemHovered()) {
        if (ImGui::IsMouseClicked(ImGuiMouseButton_Left)) {
          const Eigen::Vector3f at = sv.to_world(io.MousePos.x - p0.x, io.MousePos.y - p0.y);
          set_cursor(at);
          plan_apply(plan_action::Click{at, false});  // places or moves a landmark when that tool is on
        }
        if (io.MouseWheel != 0.0f && state_.case_data.volume) {
          const Eigen::Vector3d sp = state_.case_data.volume->spacing_mm;
          const float step = float(std::abs(n.x()) * sp.x() + std::abs(n.y()) * sp.y() + std::abs(n.z()) * sp.z());
          Eigen::Vector3f c = state_.view.cursor_mm.value_or(sv.center_mm);
          c += n * (io.MouseWheel > 0 ? step : -step);
          set_cursor(c);
        }
      }
    }
  }
  ImGui::End();
  ImGui::PopStyleVar(2);
}

}  // namespace og::app
