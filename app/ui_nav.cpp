// Navigate mode, the UI side: the setup panel (tracker, tools, roles, plan, registration, the two
// capture touches and the hold-still progress, the measurement, thresholds), the banner and the
// guidance table over the 3D view, and the tracked segment and points in the 3D scene. Every
// number comes from NavState::guidance (nav::GuidanceSession) through session_nav.cpp.
#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <string>

#include "session.h"
#include "ui_nav.h"
#include "ui_theme.h"
#include "ui_widgets.h"

namespace og::app {
using namespace ui;
namespace {

const ImVec4 kGreen(0.30f, 0.85f, 0.35f, 1.0f), kYellow(0.95f, 0.90f, 0.25f, 1.0f), kOrange(1.0f, 0.60f, 0.15f, 1.0f),
    kRed(1.0f, 0.30f, 0.25f, 1.0f), kGrey(0.65f, 0.65f, 0.65f, 1.0f);

// The surgeon's colour rule: green < t0 <= yellow < t1 <= orange < t2 <= red.
ImVec4 tolerance_color(double d_mm, const std::array<float, 3>& t) {
  if (d_mm < double(t[0])) return kGreen;
  if (d_mm < double(t[1])) return kYellow;
  if (d_mm < double(t[2])) return kOrange;
  return kRed;
}

// A tool whose status gives a pose but whose newest sample is not current has stopped updating.
bool stale(const nav::ToolRow& r) { return !r.problem.empty() && nav::status_gives_pose(r.status); }

const char* status_word(const nav::ToolRow& r) {
  if (stale(r)) return "not updating";
  switch (r.status) {
    case nav::ToolStatus::Ok: return "visible";
    case nav::ToolStatus::PartiallyOutOfVolume: return "edge of volume";
    case nav::ToolStatus::OutOfVolume: return "out of volume";
    case nav::ToolStatus::Disabled: return "disabled";
    case nav::ToolStatus::Missing: break;
  }
  return "missing";
}

ImVec4 status_color(const nav::ToolRow& r) {
  if (stale(r)) return kGrey;
  switch (r.status) {
    case nav::ToolStatus::Ok: return kGreen;
    case nav::ToolStatus::PartiallyOutOfVolume: return kYellow;
    case nav::ToolStatus::OutOfVolume: return kOrange;
    default: return kRed;
  }
}

const char* const kRoleNames[nav::kRoleCount] = {"Head reference", "Maxilla marker", "Probe", "Registration body"};

// The hold-still progress: "Hold still... 0.30 of 0.50 s", a bar, full width.
void hold_bar(const nav::HoldProgress& h, float width, float height) {
  char b[128];
  std::snprintf(b, sizeof b, "Hold still... %.2f of %.2f s (%zu frames)", h.elapsed_s, h.window_s, h.frames);
  ImGui::PushStyleColor(ImGuiCol_PlotHistogram, ImVec4(0.62f, 0.45f, 0.04f, 1.0f));  // amber: white text reads on it
  ImGui::ProgressBar(h.window_s > 0 ? float(std::min(1.0, h.elapsed_s / h.window_s)) : 1.0f, ImVec2(width, height), b);
  ImGui::PopStyleColor();
}

ImU32 u32(const ImVec4& c) { return ImGui::ColorConvertFloat4ToU32(c); }

// v rounded to the 0.1 mm shown, so that a value that rounds to zero reads "+0.0", never "-0.0".
double shown_1(double v) {
  const double r = std::round(v * 10.0) / 10.0;
  return r == 0.0 ? 0.0 : r;
}

// The last hold's outcome, wrapped, when it belongs to this section.
void hold_note(const NavState& n, bool here) {
  if (!here || n.hold_note.text.empty() || n.hold) return;
  ImGui::PushStyleColor(ImGuiCol_Text, n.hold_note.ok ? kGreen : kOrange);
  ImGui::TextWrapped("%s", n.hold_note.text.c_str());
  ImGui::PopStyleColor();
}

// A typed field: its text edited here becomes a SetText action.
void edit_field(std::vector<NavAction>& out, nav_action::SetText::Field field, const char* id, const char* hint,
                const std::string& value, float width, float height) {
  std::string v = value;
  text_field(id, hint, v, width, height);
  if (v != value) out.push_back(nav_action::SetText{field, std::move(v)});
}

}  // namespace

std::vector<NavAction> draw_navigate_panel(const NavState& n, const NavPanelView& view) {
  namespace a = nav_action;
  using F = a::SetText::Field;
  std::vector<NavAction> out;
  const float s = view.scale, bh = 52 * s;
  const nav::GuidanceSession& g = n.guidance;
  if (n.scroll_to_top) ImGui::SetScrollY(0);

  section("Tracker");
  for (const nav::UsbDevice& d : n.usb_devices) {
    const std::string label = std::string(d.tty.empty() ? "(no tty yet)" : d.tty.c_str()).append("  ").append(d.description);
    if (d.tty.empty()) ImGui::BeginDisabled();
    if (ImGui::Button(label.c_str(), ImVec2(button_width(1), bh))) out.push_back(a::SetText{F::Source, "ndi-serial:" + d.tty});
    if (d.tty.empty()) ImGui::EndDisabled();
  }
  if (!n.usb_message.empty()) ImGui::TextDisabled("%s", n.usb_message.c_str());
  if (ImGui::Button("Refresh USB devices", ImVec2(button_width(1), bh * 0.8f))) out.push_back(a::RefreshUsb{});
  edit_field(out, F::Source, "##navsrc", "ndi-tcp:HOST or ndi-serial:/dev/ttyUSB0", n.source_text, button_width(1), bh);
  edit_field(out, F::ToolNames, "##navtools", "tool names, PHSR order", n.tool_names_text, button_width(1), bh);
  const float w2 = button_width(2);
  if (ImGui::Button("Connect", ImVec2(w2, bh))) out.push_back(a::Connect{});
  ImGui::SameLine();
  if (ImGui::Button("Disconnect", ImVec2(w2, bh))) out.push_back(a::Disconnect{});
  if (!g.source() && g.any_sample()) ImGui::TextColored(kYellow, "Test samples (no device)");
  else if (!g.source()) ImGui::TextColored(kGrey, "Disconnected");
  else {
    const bool ok = g.source()->state() == nav::SourceState::Tracking && g.any_sample();
    ImGui::TextColored(ok ? kGreen : kOrange, "%s: %s", g.source()->description().c_str(), g.source_state().c_str());
    const std::string err = g.source()->last_error();
    if (g.source()->state() != nav::SourceState::Tracking && !err.empty()) {
      ImGui::PushTextWrapPos(0.0f);
      ImGui::TextColored(kOrange, "%s", err.c_str());
      ImGui::PopTextWrapPos();
    }
  }

  if (n.recording_folder.empty()) {
    if (ImGui::Button("Record session", ImVec2(button_width(1), bh))) out.push_back(a::StartRecording{});
    ImGui::TextDisabled(n.record_on_guidance ? "starts by itself when guidance starts" : "not recording");
  } else {
    ImGui::PushStyleColor(ImGuiCol_Button, ImVec4(0.65f, 0.12f, 0.10f, 1.0f));
    if (ImGui::Button("Stop recording", ImVec2(button_width(1), bh))) out.push_back(a::StopRecording{});
    ImGui::PopStyleColor();
    ImGui::PushTextWrapPos(0.0f);
    ImGui::TextColored(kRed, "REC %zu samples, %zu events -> %s", n.recorded_samples, n.recorded_events, n.recording_folder.c_str());
    ImGui::PopTextWrapPos();
  }

  section("Tools");
  if (n.tools.empty()) ImGui::TextDisabled("no tool seen");
  else if (ImGui::BeginTable("##navtools_t", 4, ImGuiTableFlags_SizingStretchProp)) {
    ImGui::TableSetupColumn("tool");
    ImGui::TableSetupColumn("state");
    ImGui::TableSetupColumn("Hz");
    ImGui::TableSetupColumn("age ms");
    ImGui::TableHeadersRow();
    for (const nav::ToolRow& r : n.tools) {
      ImGui::TableNextRow();
      ImGui::TableNextColumn();
      ImGui::TextUnformatted(r.name.c_str());
      ImGui::TableNextColumn();
      ImGui::TextColored(status_color(r), "%s", status_word(r));
      ImGui::TableNextColumn();
      if (r.rate_hz > 0) ImGui::Text("%.0f", r.rate_hz);
      else ImGui::TextDisabled("-");
      ImGui::TableNextColumn();
      ImGui::Text("%.0f", r.age_ms);
    }
    ImGui::EndTable();
  }

  section("Roles");
  {
    TallFrames tall(bh);
    for (size_t role = 0; role < nav::kRoleCount; ++role) {
      const nav::Role r = nav::Role(role);
      const std::string& v = g.role(r);
      ImGui::PushID(int(role));
      ImGui::SetNextItemWidth(button_width(2));
      if (ImGui::BeginCombo(kRoleNames[role], v.empty() ? "(none)" : v.c_str())) {
        if (ImGui::Selectable("(none)", v.empty())) out.push_back(a::SetRole{r, ""});
        for (const nav::ToolRow& t : n.tools)
          if (ImGui::Selectable(t.name.c_str(), v == t.name)) out.push_back(a::SetRole{r, t.name});
        ImGui::EndCombo();
      }
      ImGui::PopID();
    }
  }

  section("Plan");
  if (!view.have_plan) ImGui::BeginDisabled();
  if (ImGui::Button("Use the current plan", ImVec2(button_width(1), bh))) out.push_back(a::UseCurrentPlan{});
  if (!view.have_plan) ImGui::EndDisabled();
  edit_field(out, F::PlanPath, "##navplan", "navigation-plan.json", n.plan_path, button_width(1), bh);
  if (ImGui::Button("Load plan file", ImVec2(button_width(1), bh))) out.push_back(a::LoadPlan{});
  if (g.plan()) {
    ImGui::TextWrapped("Plan: %s", n.plan_from.c_str());
    TallFrames tall(bh);
    ImGui::SetNextItemWidth(button_width(2));
    if (ImGui::BeginCombo("tracked segment", g.segment().empty() ? "(choose)" : g.segment().c_str())) {
      for (const auto& sg : g.plan()->segments)
        if (ImGui::Selectable(sg.name.c_str(), sg.name == g.segment())) out.push_back(a::SelectSegment{sg.name});
      ImGui::EndCombo();
    }
  } else {
    ImGui::TextDisabled("no plan chosen");
  }

  section("Registration");
  edit_field(out, F::RegistrationPath, "##navreg", "registration.json (orthoguide register --out)", n.registration_path, button_width(1), bh);
  if (ImGui::Button("Load registration", ImVec2(button_width(1), bh))) out.push_back(a::LoadRegistration{});
  disabled_wrapped("Or, without probing: the registration body + CT fiducials.");
  edit_field(out, F::BodyPath, "##navbody", "registration-body.json (orthoguide regbody)", n.body_path, button_width(1), bh);
  edit_field(out, F::CtFiducialsPath, "##navctfid", "CT fiducials (name,x,y,z mm)", n.ct_fiducials_path, button_width(1), bh);
  if (ImGui::Button("Register body to CT", ImVec2(button_width(1), bh))) out.push_back(a::RegisterBody{});
  disabled_wrapped("Or collect the CT fiducials with the probe.");
  const auto& coll = g.collection();
  if (!coll) {
    edit_field(out, F::TipPath, "##navtip", "probe-tip.json (orthoguide pivot --out)", n.tip_path, button_width(1), bh);
    if (ImGui::Button("Collect with the probe", ImVec2(button_width(1), bh))) out.push_back(a::CollectStart{});
  } else {
    const nav::ProbeCollection& c = *coll;
    const int next = c.next();
    const bool recording = n.hold && n.hold->kind == nav::HoldKind::Fiducial;
    ImGui::Text("%zu of %zu recorded (%s)", c.recorded(), c.ct.size(), c.reference_tool.empty() ? "tracker frame" : c.reference_tool.c_str());
    ImGui::PushFont(static_cast<ImFont*>(big_font()));
    char label[96];
    if (recording) std::snprintf(label, sizeof label, "Recording %s (touch to cancel)", n.hold->what.c_str());
    else if (next >= 0) std::snprintf(label, sizeof label, "Record %s", c.ct[size_t(next)].name.c_str());
    else std::snprintf(label, sizeof label, "All recorded");
    if (next < 0 && !recording) ImGui::BeginDisabled();
    if (ImGui::Button(label, ImVec2(button_width(1), bh * 1.6f))) out.push_back(a::CollectRecord{});
    if (next < 0 && !recording) ImGui::EndDisabled();
    if (c.fit) ImGui::TextColored(tolerance_color(c.fit->fit.fre_rms_mm, n.thresholds_mm), "FRE %.2f mm", c.fit->fit.fre_rms_mm);
    ImGui::PopFont();
    if (recording) hold_bar(*n.hold, button_width(1), bh * 0.8f);
    hold_note(n, n.hold_note.kind == nav::HoldKind::Fiducial);
    // The residuals, big, one touch to exclude / include.
    for (size_t i = 0; i < c.ct.size(); ++i) {
      ImGui::PushID(int(i));
      const bool ex = c.ct[i].name == c.excluded;
      const auto res = c.residual_mm(i);
      char row[96];
      if (res) std::snprintf(row, sizeof row, "%-6s %5.2f mm%s", c.ct[i].name.c_str(), *res, ex ? "  excluded" : "");
      else std::snprintf(row, sizeof row, "%-6s %s", c.ct[i].name.c_str(), c.p_mm[i] ? "recorded" : "-");
      const ImVec4 col = ex ? kGrey : res ? tolerance_color(*res, n.thresholds_mm) : kGrey;
      ImGui::PushStyleColor(ImGuiCol_Text, col);
      ImGui::PushFont(static_cast<ImFont*>(big_font()));
      ImGui::TextUnformatted(row);
      ImGui::PopFont();
      ImGui::PopStyleColor();
      if (c.p_mm[i]) {
        ImGui::SameLine(button_width(1) - 130 * s + ImGui::GetStyle().WindowPadding.x);
        if (ImGui::Button(ex ? "include" : "exclude", ImVec2(130 * s, bh * 0.9f))) out.push_back(a::ToggleExclude{int(i)});
      }
      ImGui::PopID();
    }
    for (const auto& [name, tre] : c.predicted_tre_mm) ImGui::Text("  predicted TRE %-8s %.2f mm", name.c_str(), tre);
    if (!c.fit_problem.empty()) disabled_wrapped(c.fit_problem.c_str());
    const float w2c = button_width(2);
    if (!c.fit) ImGui::BeginDisabled();
    if (ImGui::Button("Accept", ImVec2(w2c, bh))) out.push_back(a::CollectAccept{});
    if (!c.fit) ImGui::EndDisabled();
    ImGui::SameLine();
    if (ImGui::Button("Redo", ImVec2(w2c, bh))) out.push_back(a::CollectRedo{});
  }
  if (const auto& reg = g.registration()) {
    ImGui::TextWrapped("%s (%s)", reg->from.c_str(), reg->marker_frame() ? "T_ct_maxR" : "T_ct_tracker");
    if (reg->result.fre_rms_mm) {
      ImGui::PushFont(static_cast<ImFont*>(big_font()));
      ImGui::Text("FRE %.2f mm", *reg->result.fre_rms_mm);
      ImGui::PopFont();
    }
    for (const nav::RegistrationResidual& r : reg->result.residuals)
      ImGui::TextColored(r.used ? tolerance_color(r.residual_mm, n.thresholds_mm) : kGrey, "  %-10s %6.2f mm%s", r.name.c_str(),
                         r.residual_mm, r.used ? "" : "  (excluded)");
    for (const auto& [name, tre] : reg->predicted_tre_mm) ImGui::Text("  predicted TRE %-8s %.2f mm", name.c_str(), tre);
  } else {
    ImGui::TextDisabled("none loaded");
  }

  section("Capture");
  if (n.scroll_to_capture) ImGui::SetScrollHereY(0.0f);
  {
    // The hold-still window: every capture, fiducial and measurement averages that long.
    static const float kWindows_s[] = {0.0f, 0.25f, 0.5f, 1.0f};
    static const char* const kWindowNames[] = {"one frame", "0.25 s", "0.5 s", "1 s"};
    const double window_s = double(g.options().hold.window_ns) * 1e-9;
    int current = 2;
    for (int i = 0; i < 4; ++i)
      if (std::fabs(double(kWindows_s[i]) - window_s) < 1e-6) current = i;
    TallFrames tall(bh);
    ImGui::SetNextItemWidth(button_width(2));
    if (ImGui::BeginCombo("hold still for", kWindowNames[current])) {
      for (int i = 0; i < 4; ++i)
        if (ImGui::Selectable(kWindowNames[i], i == current, 0, ImVec2(0, bh))) out.push_back(a::SetHoldWindow{double(kWindows_s[i])});
      ImGui::EndCombo();
    }
  }
  const bool capturing = n.hold && n.hold->kind != nav::HoldKind::Fiducial && n.hold->kind != nav::HoldKind::Measure;
  const bool can_reg = g.registration().has_value() && !n.hold;
  if (!can_reg) ImGui::BeginDisabled();
  if (ImGui::Button("Capture registration pose", ImVec2(button_width(1), bh))) out.push_back(a::CaptureRegistration{});
  if (!can_reg) ImGui::EndDisabled();
  disabled_wrapped("Registration splint on; head reference and registration marker visible.");
  if (capturing && n.hold->kind == nav::HoldKind::RegistrationPose) hold_bar(*n.hold, button_width(1), bh * 0.8f);
  ImGui::TextColored(g.registration_pose_captured() ? kGreen : kGrey,
                     g.registration_pose_captured() ? "registration pose: captured" : "registration pose: not yet");
  hold_note(n, n.hold_note.kind == nav::HoldKind::RegistrationPose || n.hold_note.kind == nav::HoldKind::BothCaptures);
  const bool can_init = g.registration_pose_captured() && g.plan().has_value() && !n.hold;
  if (!n.confirm_intermediate) {
    if (!can_init) ImGui::BeginDisabled();
    if (ImGui::Button("Capture initial maxilla", ImVec2(button_width(1), bh))) out.push_back(a::AskIntermediate{true});
    if (!can_init) ImGui::EndDisabled();
  } else {
    ImGui::PushStyleColor(ImGuiCol_Text, kYellow);
    ImGui::TextWrapped("Intermediate splint mounted, maxilla not yet moved?");
    ImGui::PopStyleColor();
    if (ImGui::Button("Yes, capture", ImVec2(w2, bh))) out.push_back(a::CaptureMaxilla{});
    ImGui::SameLine();
    if (ImGui::Button("Cancel", ImVec2(w2, bh))) out.push_back(a::AskIntermediate{false});
  }
  if (capturing && n.hold->kind == nav::HoldKind::InitialMaxilla) hold_bar(*n.hold, button_width(1), bh * 0.8f);
  ImGui::TextColored(g.initial_captured() ? kGreen : kGrey, g.initial_captured() ? "initial maxilla: captured" : "initial maxilla: not yet");
  hold_note(n, n.hold_note.kind == nav::HoldKind::InitialMaxilla);

  if (g.chain()) {
    section("Measure (averaged reading)");
    const bool measuring = n.hold && n.hold->kind == nav::HoldKind::Measure;
    if (measuring) ImGui::BeginDisabled();
    if (ImGui::Button("Measure: hold the maxilla still", ImVec2(button_width(1), bh))) out.push_back(a::Measure{});
    if (measuring) ImGui::EndDisabled();
    if (measuring) hold_bar(*n.hold, button_width(1), bh * 0.8f);
    hold_note(n, n.hold_note.kind == nav::HoldKind::Measure);
    if (const auto& m = g.last_measurement()) {
      ImGui::Text("%zu frames over %.2f s", m->frames, m->window_s);
      for (size_t i = 0; i < m->reading.points.size(); ++i) {
        const nav::PointDiscrepancy& p = m->reading.points[i];
        ImGui::PushFont(static_cast<ImFont*>(big_font()));
        ImGui::TextColored(tolerance_color(p.distance_mm, n.thresholds_mm), "%-6s %5.2f mm", p.name.c_str(), p.distance_mm);
        ImGui::PopFont();
        ImGui::SameLine();
        ImGui::TextDisabled("SD %.2f", m->point_sd_mm[i]);
      }
      ImGui::Text("residual %.2f mm  %.2f deg", m->reading.residual.translation_mm, m->reading.residual.rotation_deg);
    }
  }

  section("Tolerance colours (3D distance, mm)");
  const float w3 = button_width(3);
  for (int i = 0; i < 3; ++i) {
    if (i) ImGui::SameLine();
    ImGui::PushID(i);
    ImGui::SetNextItemWidth(w3);
    TallFrames tall(bh);
    float t = n.thresholds_mm[size_t(i)];
    if (ImGui::InputFloat("##thr", &t, 0, 0, "%.2f")) out.push_back(a::SetThreshold{i, t});
    ImGui::PopID();
  }
  ImGui::TextWrapped("green < %.2f <= yellow < %.2f <= orange < %.2f <= red", double(n.thresholds_mm[0]),
                     double(n.thresholds_mm[1]), double(n.thresholds_mm[2]));
  if (!n.message.empty()) ImGui::TextWrapped("%s", n.message.c_str());
  return out;
}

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

void Session::add_nav_scene(gfx::Scene3D& scene, std::string& key) const {
  const NavState& n = nav_.state();
  const nav::GuidanceSession& g = n.guidance;
  const PlanState& plan = state_.plan;
  auto put = [&key](const void* p, size_t sz) { key.append(static_cast<const char*>(p), sz); };
  key += "|nav";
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
    const Eigen::Matrix4d& T = n.reading.reading->T_now_init.matrix();
    put(T.data(), sizeof(double) * 16);
    for (const nav::PointDiscrepancy& p : n.reading.reading->points) {
      const ImVec4 c = tolerance_color(p.distance_mm, n.thresholds_mm);
      scene.spheres.push_back({p.planned_ct_mm.cast<float>(), 1.4f, Eigen::Vector4f(0.95f, 0.15f, 0.12f, 1.0f)});
      scene.spheres.push_back({p.current_ct_mm.cast<float>(), 2.0f, Eigen::Vector4f(c.x, c.y, c.z, 1.0f)});
      char b[64];
      std::snprintf(b, sizeof b, "%s %.1f mm", p.name.c_str(), p.distance_mm);
      scene.labels.push_back({p.current_ct_mm.cast<float>(), b});
      key += b;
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
    put(T_ct_tool->matrix().data(), sizeof(double) * 16);
    key += char('0' + role);
  }
  key += valid ? 'V' : 'v';
  key += n.plan_from + g.segment();
  put(n.thresholds_mm.data(), sizeof(float) * 3);
}

}  // namespace og::app
