// Navigate mode over the 3D view: the state banner, the probe-collection card and the guidance
// table, and the tracked segment, points and tools in the 3D scene. Every number comes from
// NavState::guidance (nav::GuidanceSession) through the NavController.
#include <imgui.h>

#include <algorithm>
#include <cctype>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <string>

#include "session.h"
#include "ui_nav_common.h"
#include "ui_theme.h"
#include "ui_widgets.h"

namespace og::app {
using namespace ui;


// The banner across the 3D view: red when not tracking, amber while holding still, grey during
// setup; "" when guiding. Its bottom (y when none).
float Session::draw_nav_banner(float x, float y, float w) {
  const NavState& n = nav_.state();
  const nav::GuidanceSession& g = n.guidance;
  const float s = state_.ui.scale;
  ImFont* big = static_cast<ImFont*>(big_font());
  if (!big) big = ImGui::GetFont();
  const float fs = big->FontSize;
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
  if (banner.empty()) return y;
  banner = wrap_at_spaces(big, fs, numbers_whole(banner), w - 24 * s);
  ImDrawList* fg = ImGui::GetForegroundDrawList();
  const ImVec2 ts = big->CalcTextSizeA(fs, FLT_MAX, 0.0f, banner.c_str());
  const float bottom = y + std::max(fs * 1.8f, ts.y + 16 * s);
  fg->AddRectFilled(ImVec2(x, y), ImVec2(x + w, bottom), banner_bg);
  fg->AddText(big, fs, ImVec2(x + 12 * s, y + (bottom - y - ts.y) * 0.5f), IM_COL32(255, 255, 255, 255), banner.c_str());
  return bottom;
}

// The right-hand column in Navigate mode: the guidance numbers (only while they are current), or
// before guidance the registration's figures or the probe collection's, beside the 3D view (which
// they never cover). The tool models' switch.
void Session::draw_guidance_panel(float x, float y, float w, float h) {  // NOLINT(readability-function-size)
  ImGui::SetNextWindowPos(ImVec2(x, y));
  ImGui::SetNextWindowSize(ImVec2(w, h));
  if (!ImGui::Begin("##guidance", nullptr, kFixedPanel)) {
    ImGui::End();
    return;
  }
  const NavState& n = nav_.state();
  const nav::GuidanceSession& g = n.guidance;
  const float s = state_.ui.scale;
  ImDrawList* dl = ImGui::GetWindowDrawList();
  ImFont* big = static_cast<ImFont*>(big_font());
  if (!big) big = ImGui::GetFont();
  const float fs = big->FontSize;
  char b[160];
  section("Guidance");
  const ImVec2 c0 = ImGui::GetCursorScreenPos();
  const float cx = c0.x, cw = ImGui::GetContentRegionAvail().x;
  float cy = c0.y;
  if (n.reading.valid()) {
    const nav::ChainReading& r = *n.reading.reading;
    // One row per point of interest: name, dx dy dz (anatomical), 3D distance on its colour.
    const float row_h = fs * 1.2f, colw = cw / 5.2f;
    auto at = [&](int col) { return cx + colw * (1.2f + float(col)); };
    const ImU32 head_col = IM_COL32(170, 190, 215, 255);
    dl->AddText(ImVec2(cx, cy), head_col, "point");
    const char* heads[] = {"dx R+", "dy A+", "dz S+", "3D mm"};
    for (int c = 0; c < 4; ++c) dl->AddText(ImVec2(at(c), cy), head_col, heads[c]);
    cy += ImGui::GetFontSize() * 1.3f;
    for (const nav::PointDiscrepancy& p : r.points) {
      const ImU32 col = u32(tolerance_color(p.distance_mm, n.thresholds_mm));
      dl->AddText(big, fs * 0.8f, ImVec2(cx, cy + fs * 0.1f), IM_COL32(235, 235, 235, 255), p.name.c_str());
      for (int c = 0; c < 3; ++c) {
        std::snprintf(b, sizeof b, "%+.1f", shown_1(p.delta_anat_mm[c]));
        dl->AddText(big, fs * 0.8f, ImVec2(at(c), cy + fs * 0.1f), IM_COL32(235, 235, 235, 255), b);
      }
      std::snprintf(b, sizeof b, "%.1f", p.distance_mm);
      dl->AddRectFilled(ImVec2(at(3) - 4 * s, cy), ImVec2(cx + cw, cy + row_h - 4 * s), col, 6 * s);
      dl->AddText(big, fs, ImVec2(at(3), cy), IM_COL32(0, 0, 0, 255), b);
      cy += row_h;
    }
    const nav::SegmentResidual& res = r.residual;
    cy += 0.3f * row_h;
    std::snprintf(b, sizeof b, "residual %.1f mm  %.1f deg", res.translation_mm, res.rotation_deg);
    dl->AddText(big, fs * 0.8f, ImVec2(cx, cy), u32(tolerance_color(res.translation_mm, n.thresholds_mm)), numbers_whole(b).c_str());
    cy += row_h;
    ImGui::SetCursorScreenPos(ImVec2(cx, cy));
    if (n.reading.latency_ns) ImGui::Text("latency %.0f ms", double(*n.reading.latency_ns) * 1e-6);
    ImGui::PushTextWrapPos(0.0f);
    ImGui::TextDisabled("current - planned, anatomical frame (mm); the residual at the segment centre dx %+.1f dy %+.1f dz %+.1f mm. "
                        "3D: green < %.2f <= yellow < %.2f <= orange < %.2f <= red",
                        shown_1(res.translation_anat_mm.x()), shown_1(res.translation_anat_mm.y()), shown_1(res.translation_anat_mm.z()),
                        double(n.thresholds_mm[0]), double(n.thresholds_mm[1]), double(n.thresholds_mm[2]));
    ImGui::PopTextWrapPos();
  } else {
    // No number unless it is current: the reason, then the figures of the setup.
    const bool lost = n.reading.navigating && !n.not_tracking.empty();
    ImGui::PushTextWrapPos(0.0f);
    if (big) ImGui::PushFont(big);
    ImGui::TextColored(lost ? ImVec4(1.0f, 0.35f, 0.3f, 1.0f) : ImVec4(0.75f, 0.78f, 0.85f, 1.0f), "%s", lost ? "NOT TRACKING" : "NOT NAVIGATING");
    if (big) ImGui::PopFont();
    text_wrapped_whole(numbers_whole(lost ? n.not_tracking : std::string("next: ").append(g.next_step())));
    ImGui::PopTextWrapPos();
    if (!n.reading.navigating && g.collection()) {
      // Collecting with the probe: the residuals, big and colour-coded, one fiducial a row.
      const nav::ProbeCollection& c = *g.collection();
      ImGui::Spacing();
      if (c.fit) std::snprintf(b, sizeof b, "Probe fiducials %zu of %zu, FRE %.2f mm", c.recorded(), c.ct.size(), c.fit->fit.fre_rms_mm);
      else std::snprintf(b, sizeof b, "Probe fiducials %zu of %zu (FRE after 3)", c.recorded(), c.ct.size());
      text_wrapped_whole(numbers_whole(b));
      const bool recording = n.hold && n.hold->kind == nav::HoldKind::Fiducial;
      if (big) ImGui::PushFont(big);
      for (size_t i = 0; i < c.ct.size(); ++i) {
        const bool ex = c.ct[i].name == c.excluded;
        const auto res = c.residual_mm(i);
        if (res) std::snprintf(b, sizeof b, "%s %.2f mm%s", c.ct[i].name.c_str(), *res, ex ? " (excl.)" : "");
        else std::snprintf(b, sizeof b, "%s %s", c.ct[i].name.c_str(), recording && int(i) == c.next() ? "recording..." : c.p_mm[i] ? "recorded" : "-");
        ImGui::TextColored(ex || !res ? kGrey : tolerance_color(*res, n.thresholds_mm), "%s", b);
      }
      if (big) ImGui::PopFont();
      if (!c.predicted_tre_mm.empty()) {
        std::string t = "predicted TRE:";
        for (const auto& [name, tre] : c.predicted_tre_mm) {
          std::snprintf(b, sizeof b, "  %s %.2f", name.c_str(), tre);
          t += b;
        }
        text_wrapped_whole(numbers_whole(t + " mm"));
      }
    } else if (!n.reading.navigating && g.registration() &&
               (g.registration()->result.fre_rms_mm || !g.registration()->result.residuals.empty())) {
      // The registration's figures (not live numbers).
      const nav::RegistrationResult& r = g.registration()->result;
      ImGui::Spacing();
      if (big) ImGui::PushFont(big);
      if (r.fre_rms_mm) ImGui::Text("FRE %.2f mm", *r.fre_rms_mm);
      else ImGui::Text("Registration loaded");
      if (big) ImGui::PopFont();
      if (ImGui::BeginTable("##regres", 2, ImGuiTableFlags_SizingStretchProp)) {
        for (const auto& res : r.residuals) {
          ImGui::TableNextColumn();
          ImGui::Text("%s  %.2f mm%s", res.name.c_str(), res.residual_mm, res.used ? "" : " (excl.)");
        }
        ImGui::EndTable();
      }
    }
  }
  ImGui::Spacing();
  ImGui::Separator();
  {
    TallFrames tall(52 * s);
    ImGui::Checkbox("show the tool models", &state_.ui.show_tool_models);
  }
  ImGui::End();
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
  for (size_t role = 0; role < nav::kRoleCount && state_.ui.show_tool_models; ++role) {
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
