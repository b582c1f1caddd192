// Navigate mode over the 3D view: the state banner, the probe-collection card and the guidance
// table, and the tracked segment, points and tools in the 3D scene. Every number comes from
// NavState::guidance (nav::GuidanceSession) through the NavController.
#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "session.h"
#include "ui_nav_common.h"
#include "ui_theme.h"
#include "ui_widgets.h"

namespace og::app {
using namespace ui;

float Session::draw_nav_overlay(float x, float y, float w, float h, float& table_h_out) {
  table_h_out = 0;
  const NavState& n = nav_.state();
  const nav::GuidanceSession& g = n.guidance;
  const float s = state_.ui.scale;
  ImDrawList* dl = ImGui::GetWindowDrawList();
  ImFont* big = static_cast<ImFont*>(big_font());
  if (!big) big = ImGui::GetFont();
  const float fs = big->FontSize;
  // The state banner, the view's full width: red when not tracking, amber while holding still,
  // grey during setup.
  std::string banner;
  ImU32 banner_bg = 0;
  if (n.reading.navigating && !n.not_tracking.empty()) {
    banner = "NOT TRACKING - " + n.not_tracking;
    banner_bg = IM_COL32(200, 20, 20, 255);
  } else if (n.hold && n.hold->kind != nav::HoldKind::Measure) {
    char b[160];
    std::snprintf(b, sizeof b, "HOLD STILL - %s %.2f of %.2f s", n.hold->what.c_str(), n.hold->elapsed_s, n.hold->window_s);
    banner = b;
    banner_bg = IM_COL32(150, 110, 10, 255);
  } else if (!n.reading.navigating) {
    banner = std::string("NOT NAVIGATING - next: ").append(g.next_step());
    banner_bg = IM_COL32(60, 66, 80, 255);
  }
  if (!banner.empty()) {
    // Over the view and the slices, to the window's right edge (the foreground list: above the slices).
    ImDrawList* fg = ImGui::GetForegroundDrawList();
    const float right = ImGui::GetIO().DisplaySize.x;
    const float wrap = right - x - 24 * s;
    const ImVec2 ts = big->CalcTextSizeA(fs, wrap, wrap, banner.c_str());
    const float bottom = y + std::max(fs * 1.8f, ts.y + 16 * s);
    fg->AddRectFilled(ImVec2(x, y), ImVec2(right, bottom), banner_bg);
    fg->AddText(big, fs, ImVec2(x + 12 * s, y + (bottom - y - ts.y) * 0.5f), IM_COL32(255, 255, 255, 255), banner.c_str(), nullptr, wrap);
    // Collecting with the probe: the residual table, big and colour-coded.
    if (!n.reading.navigating && g.collection()) {
      const nav::ProbeCollection& c = *g.collection();
      const float pad = 12 * s, line = fs * 1.25f;
      const int per_row = 2;
      const float rows = std::ceil(float(c.ct.size()) / float(per_row)) + (c.predicted_tre_mm.empty() ? 0.0f : 1.0f);
      const float card_h = 2 * pad + fs * 1.3f + rows * line;
      const float cy0 = y + h - card_h;
      table_h_out = card_h;
      dl->AddRectFilled(ImVec2(x, cy0), ImVec2(x + w, y + h), IM_COL32(10, 12, 16, 235));
      char b[128];
      if (c.fit) std::snprintf(b, sizeof b, "Probe fiducials %zu of %zu   FRE %.2f mm", c.recorded(), c.ct.size(), c.fit->fit.fre_rms_mm);
      else std::snprintf(b, sizeof b, "Probe fiducials %zu of %zu   (FRE after 3)", c.recorded(), c.ct.size());
      dl->AddText(big, fs, ImVec2(x + pad, cy0 + pad), IM_COL32(235, 235, 235, 255), b);
      const bool recording = n.hold && n.hold->kind == nav::HoldKind::Fiducial;
      for (size_t i = 0; i < c.ct.size(); ++i) {
        const bool ex = c.ct[i].name == c.excluded;
        const auto res = c.residual_mm(i);
        if (res) std::snprintf(b, sizeof b, "%s %.2f mm%s", c.ct[i].name.c_str(), *res, ex ? " (excl.)" : "");
        else std::snprintf(b, sizeof b, "%s %s", c.ct[i].name.c_str(),
                           recording && int(i) == c.next() ? "recording..." : c.p_mm[i] ? "recorded" : "-");
        const ImU32 col = ex || !res ? u32(kGrey) : u32(tolerance_color(*res, n.thresholds_mm));
        const float cx = x + pad + float(i % per_row) * (w - 2 * pad) / float(per_row);
        dl->AddText(big, fs, ImVec2(cx, cy0 + pad + fs * 1.3f + float(i / per_row) * line), col, b);
      }
      if (!c.predicted_tre_mm.empty()) {
        std::string t = "predicted TRE:";
        for (const auto& [name, tre] : c.predicted_tre_mm) {
          std::snprintf(b, sizeof b, "  %s %.2f", name.c_str(), tre);
          t += b;
        }
        t += " mm";
        dl->AddText(ImVec2(x + pad, cy0 + pad + fs * 1.3f + (rows - 1) * line + (line - ImGui::GetFontSize()) * 0.5f),
                    IM_COL32(200, 200, 200, 255), t.c_str());
      }
    } else if (!n.reading.navigating && g.registration() &&
               (g.registration()->result.fre_rms_mm || !g.registration()->result.residuals.empty())) {
      // Before guidance: the registration's figures (they are not live numbers).
      const nav::RegistrationResult& r = g.registration()->result;
      const float pad = 12 * s, line = ImGui::GetFontSize() * 1.35f;
      const int per_row = 3;
      const float rows = std::ceil(float(r.residuals.size()) / float(per_row));
      const float card_h = 2 * pad + fs * 1.2f + rows * line;
      const float cy0 = y + h - card_h;
      table_h_out = card_h;
      dl->AddRectFilled(ImVec2(x, cy0), ImVec2(x + w, y + h), IM_COL32(10, 12, 16, 225));
      char b[96];
      if (r.fre_rms_mm) std::snprintf(b, sizeof b, "Registration: FRE %.2f mm", *r.fre_rms_mm);
      else std::snprintf(b, sizeof b, "Registration loaded");
      dl->AddText(big, fs, ImVec2(x + pad, cy0 + pad), IM_COL32(235, 235, 235, 255), b);
      for (size_t i = 0; i < r.residuals.size(); ++i) {
        std::snprintf(b, sizeof b, "%s  %.2f mm%s", r.residuals[i].name.c_str(), r.residuals[i].residual_mm, r.residuals[i].used ? "" : " (excl.)");
        const float cx = x + pad + float(i % per_row) * (w - 2 * pad) / float(per_row);
        dl->AddText(ImVec2(cx, cy0 + pad + fs * 1.2f + float(i / per_row) * line), IM_COL32(200, 200, 200, 255), b);
      }
    }
    return bottom;  // no number is shown unless it is current
  }
  if (!n.reading.valid()) return y;
  const nav::ChainReading& r = *n.reading.reading;
  // The guidance table: one row per point of interest, then the residual and the latency.
  const float row_h = fs * 1.15f, pad = 12 * s;
  const float rows = float(r.points.size()) + 1;
  const float table_h = row_h * rows + 3.9f * ImGui::GetFontSize() + 2 * pad + row_h;
  const float ty = y + h - table_h;
  table_h_out = table_h;
  dl->AddRectFilled(ImVec2(x, ty), ImVec2(x + w, y + h), IM_COL32(10, 12, 16, 225));
  const float col0 = x + pad, colw = (w - 2 * pad) / 5.2f;
  auto at = [&](int col) { return col0 + colw * (1.2f + float(col)); };
  float cy = ty + pad;
  const ImU32 head_col = IM_COL32(170, 190, 215, 255);
  dl->AddText(ImVec2(col0, cy), head_col, "landmark");
  const char* heads[] = {"dx R+", "dy A+", "dz S+", "3D mm"};
  for (int c = 0; c < 4; ++c) dl->AddText(ImVec2(at(c), cy), head_col, heads[c]);
  cy += ImGui::GetFontSize() * 1.3f;
  char b[64];
  for (const nav::PointDiscrepancy& p : r.points) {
    const ImU32 col = u32(tolerance_color(p.distance_mm, n.thresholds_mm));
    dl->AddText(big, fs, ImVec2(col0, cy), IM_COL32(235, 235, 235, 255), p.name.c_str());
    for (int c = 0; c < 3; ++c) {
      std::snprintf(b, sizeof b, "%+.1f", shown_1(p.delta_anat_mm[c]));
      dl->AddText(big, fs, ImVec2(at(c), cy), IM_COL32(235, 235, 235, 255), b);
    }
    std::snprintf(b, sizeof b, "%.1f", p.distance_mm);
    dl->AddRectFilled(ImVec2(at(3) - 6 * s, cy), ImVec2(x + w - pad, cy + row_h - 4 * s), col, 6 * s);
    dl->AddText(big, fs, ImVec2(at(3), cy), IM_COL32(0, 0, 0, 255), b);
    cy += row_h;
  }
  const nav::SegmentResidual& res = r.residual;
  std::snprintf(b, sizeof b, "residual %.1f mm  %.1f deg", res.translation_mm, res.rotation_deg);
  dl->AddText(big, fs, ImVec2(col0, cy), u32(tolerance_color(res.translation_mm, n.thresholds_mm)), b);
  cy += row_h;
  if (n.reading.latency_ns) {
    std::snprintf(b, sizeof b, "latency %.0f ms", double(*n.reading.latency_ns) * 1e-6);
    dl->AddText(big, fs * 0.7f, ImVec2(x + w - pad - big->CalcTextSizeA(fs * 0.7f, w, 0, b).x, cy + fs * 0.2f),
                IM_COL32(200, 200, 200, 255), b);
  }
  cy += row_h;
  char line[200];
  std::snprintf(line, sizeof line,
                "current - planned (anatomical frame); residual at the segment centre dx %+.1f dy %+.1f dz %+.1f mm. "
                "3D: green < %.2f <= yellow < %.2f <= orange < %.2f <= red",
                shown_1(res.translation_anat_mm.x()), shown_1(res.translation_anat_mm.y()), shown_1(res.translation_anat_mm.z()),
                double(n.thresholds_mm[0]),
                double(n.thresholds_mm[1]), double(n.thresholds_mm[2]));
  dl->AddText(ImGui::GetFont(), ImGui::GetFontSize(), ImVec2(col0, cy), IM_COL32(175, 175, 175, 255), line, nullptr, w - 2 * pad);
  return y;
}

void Session::add_nav_scene(gfx::Scene3D& scene) const {
  const NavState& n = nav_.state();
  const nav::GuidanceSession& g = n.guidance;
  const PlanState& plan = plan_.state();
  const bool valid = n.reading.valid();
  // Segments: the plan's surfaces (when navigating the current plan): the tracked one planned
  // (red, translucent) and current (white, only while tracking); the others where the CT has them.
  if (plan.result && g.plan() && n.plan_from == "the current plan") {
    for (size_t i = 0; i < segment_gpu_.size() && i < plan.result->segments.size(); ++i) {
      if (segment_gpu_[i] < 0) continue;
      const plan::CaseSegment& sg = plan.result->segments[i];
      if (sg.name == g.segment()) {
        scene.meshes.push_back({segment_gpu_[i], sg.T_plan_init.matrix().cast<float>(), Eigen::Vector4f(0.95f, 0.15f, 0.12f, 0.40f)});
        if (valid)
          scene.meshes.push_back({segment_gpu_[i], n.reading.reading->T_now_init.matrix().cast<float>(), Eigen::Vector4f(1, 1, 1, 1)});
      } else {
        const Eigen::Vector3f& c = sg.color;
        scene.meshes.push_back({segment_gpu_[i], Eigen::Matrix4f::Identity(), Eigen::Vector4f(c.x(), c.y(), c.z(), 0.35f)});
      }
    }
  }
  if (valid) {
    for (const nav::PointDiscrepancy& p : n.reading.reading->points) {
      const ImVec4 c = tolerance_color(p.distance_mm, n.thresholds_mm);
      scene.spheres.push_back({p.planned_ct_mm.cast<float>(), 1.4f, Eigen::Vector4f(0.95f, 0.15f, 0.12f, 1.0f)});
      scene.spheres.push_back({p.current_ct_mm.cast<float>(), 2.0f, Eigen::Vector4f(c.x, c.y, c.z, 1.0f)});
      char b[64];
      std::snprintf(b, sizeof b, "%s %.1f mm", p.name.c_str(), p.distance_mm);
      scene.labels.push_back({p.current_ct_mm.cast<float>(), b});
    }
  } else if (g.plan()) {
    for (const plan::PointOfInterest& p : g.plan()->points)
      if (p.segment == g.segment()) scene.spheres.push_back({p.planned_ct_mm.cast<float>(), 1.4f, Eigen::Vector4f(0.95f, 0.15f, 0.12f, 1.0f)});
  }
  // The tracked tools at their poses in the CT frame (the session's tool_in_ct: through the head
  // reference once the registration pose is captured, else through T_ct_tracker).
  const auto now = nav_.now_ns();
  for (size_t role = 0; role < nav::kRoleCount; ++role) {
    const std::string& tool = g.role(nav::Role(role));
    if (tool.empty() || nav_tool_gpu_[role] < 0) continue;
    const auto T_ct_tool = g.tool_in_ct(tool, now);
    if (!T_ct_tool) continue;
    // During guidance the probe is see-through: it often lies over the maxilla it points at.
    const float alpha = nav::Role(role) == nav::Role::Probe && g.chain() ? 0.3f : 1.0f;
    scene.meshes.push_back({nav_tool_gpu_[role], T_ct_tool->matrix().cast<float>(), Eigen::Vector4f(0.55f, 0.75f, 0.95f, alpha)});
  }
}

}  // namespace og::app
