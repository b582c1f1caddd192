// Navigate mode's setup panel (tracker, tools, roles, plan, registration, the two capture touches
// and the hold-still progress, the measurement, thresholds), drawn from the NavController's state
// and returning actions. Every number comes from NavState::guidance (nav::GuidanceSession). The
// banner, the tables over the 3D view and the 3D scene: ui_nav_overlay.cpp.
#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "ui_nav.h"
#include "ui_nav_common.h"
#include "ui_theme.h"
#include "ui_widgets.h"

namespace og::app {
using namespace ui;
namespace {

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



// The last hold's outcome, wrapped, when it belongs to this section.
void hold_note(const NavState& n, bool here) {
  if (!here || n.hold_note.text.empty() || n.hold) return;
  ImGui::PushStyleColor(ImGuiCol_Text, n.hold_note.ok ? kGreen : kOrange);
  text_wrapped_whole(numbers_whole(n.hold_note.text));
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
  // The steps: Tracker, Registration, Capture, Guide; the outcome of the last action under the bar.
  static const char* const kCaptions[kNavStepCount] = {"Tracker", "Regist.", "Capture", "Guide"};
  const char* names[kNavStepCount];
  for (int i = 0; i < kNavStepCount; ++i) names[i] = nav_step_name(NavStep(i));
  const auto done = nav_steps_done(n);
  const NavStep next_step = suggested_nav_step(done);
  if (const auto go = step_bar(kCaptions, names, kNavStepCount, done.data(), int(n.step), int(next_step), s,
                               static_cast<ImFont*>(small_font()), static_cast<ImFont*>(big_font())))
    out.push_back(a::SetStep{NavStep(*go)});
  message_box(n.message, ImVec4(0.85f, 0.90f, 0.95f, 1.0f));
  ImGui::Separator();
  ImGui::BeginChild("##navstep", ImVec2(0, 0), false);
  const NavStep step = n.step;
  const float w2 = button_width(2);  // inside the step's region (its scroll bar narrows it)

  if (step == NavStep::Tracker) {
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
          if (big_selectable("(none)", v.empty(), bh)) out.push_back(a::SetRole{r, ""});
          for (const nav::ToolRow& t : n.tools)
            if (big_selectable(t.name.c_str(), v == t.name, bh)) out.push_back(a::SetRole{r, t.name});
          ImGui::EndCombo();
        }
        ImGui::PopID();
      }
    }

  }  // Tracker

  if (step == NavStep::Registration) {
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
          if (big_selectable(sg.name.c_str(), sg.name == g.segment(), bh)) out.push_back(a::SelectSegment{sg.name});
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

  }  // Registration

  if (step == NavStep::Capture) {
    section("Capture");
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
          if (big_selectable(kWindowNames[i], i == current, bh)) out.push_back(a::SetHoldWindow{double(kWindows_s[i])});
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

  }  // Capture

  if (step == NavStep::Guide) {
    if (!g.chain()) disabled_wrapped("Guidance starts once both captures are made (step 3).");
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
  }  // Guide

  if (next_step_button(next_step != step && done[size_t(step)], nav_step_name(next_step), bh)) out.push_back(a::SetStep{next_step});
  ImGui::EndChild();
  return out;
}

}  // namespace og::app
