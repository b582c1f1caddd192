// The frame around the views: mode switcher, status bar, job progress, help overlay, shortcuts.
#include <imgui.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "keys.h"
#include "session.h"
#include "ui_theme.h"
#include "ui_widgets.h"

namespace og::app {
namespace {

struct Shortcut {
  const char* keys;
  const char* action;
};
constexpr Shortcut kShortcuts[] = {
    {"1 / 2 / 3", "Plan / NHP / Navigate mode"},
    {"F", "frontal view"},
    {"L / R", "lateral left / right view"},
    {"T / B", "top / bottom view"},
    {"P", "posterior view"},
    {"Home or 0", "fit the skull in the view"},
    {"V", "fit the view to the selected segment (where it is planned to be)"},
    {"+ / -", "zoom in / out"},
    {"arrows", "orbit; with Shift: pan"},
    {"W", "next slice window (bone, soft tissue, brain, wide)"},
    {"E", "extract the surface at the threshold in the Plan panel"},
    {"N", "place the chosen landmark: the next click on the bone or a slice"},
    {"M", "move the chosen landmark: the next click on the bone or a slice"},
    {"Delete", "delete the chosen landmark (undo brings it back)"},
    {"C", "preview the cutting plane typed in the Plan panel"},
    {"Page Up / Page Down", "move the typed cutting plane 1 mm along its normal"},
    {"Shift C", "cutting plane through the next three clicks on the bone"},
    {"U", "cutting curve: clicks on the bone add points"},
    {"Enter / Backspace", "cut along the curve (view direction) / clear its points"},
    {"G / Shift G", "select the next / previous segment"},
    {"Shift [ / ]", "selected segment less / more opaque"},
    {"Alt + arrows", "move the selected segment 1 mm: Left/Right along x (patient right), Up/Down along z"},
    {"Alt + Page Up / Down", "move the selected segment 1 mm along y (anterior / posterior); with Shift: 0.5 mm"},
    {"K", "show / hide the red collision lines"},
    {"D / Enter / A / Delete", "NHP mode: detect the markers / solve / apply to the case / delete the selected photo marker"},
    {"Enter in a field", "name the selected segment, join it into the typed one, import the mesh or the landmark "
                         "file, rename the landmark, open the typed case (never a cut)"},
    {"X", "cut with the typed cutting plane"},
    {"Ctrl Page Up / Down", "the previous / next step (Plan: 1 Case ... 7 Export; NHP: 1 Photo ... 4 Apply; Navigate: 1 Tracker ... 4 Guide)"},
    {"Ctrl S / Ctrl E", "save the plan / export the case (Plan mode)"},
    {"I", "import the mesh file typed in the Plan panel as a segment"},
    {"O", "leave the head holder the Plan panel found out of the bone"},
    {"Ctrl Z / Ctrl Y", "undo / redo the last plan operation"},
    {"[ / ]", "bone less / more opaque"},
    {"S", "show / hide the slice views"},
    {"Ctrl + and Ctrl -", "UI scale"},
    {"H or F1", "this help"},
    {"Esc", "close help; stop the click tool (place, move, 3 points, curve)"},
    {"Ctrl Q", "quit"},
    {"mouse", "left drag orbit, right or middle drag pan, wheel zoom, click to pick"},
    {"touch", "one finger orbits; on-screen buttons zoom and pan"},
};

bool pressed(int key) { return ImGui::IsKeyPressed(key, false); }
bool pressed_repeat(int key) { return ImGui::IsKeyPressed(key, true); }
// Ctrl PgUp / Ctrl PgDn on a step bar of `count` steps with `open` open: the step to open, if any.
std::optional<int> step_key(int open, int count) {
  const int to = pressed(keys::kPageDown) ? open + 1 : pressed(keys::kPageUp) ? open - 1 : open;
  if (to == open || to < 0 || to >= count) return std::nullopt;
  return to;
}

}  // namespace

void Session::handle_shortcuts() {
  const ImGuiIO& io = ImGui::GetIO();
  if (io.WantTextInput) return;  // typing into a field
  const bool ctrl = io.KeyCtrl, shift = io.KeyShift;
  if (ctrl && pressed('Q')) state_.quit_requested = true;
  if (ctrl && !state_.job.running() && pressed('Z')) shift ? plan_apply(plan_action::Redo{}) : plan_apply(plan_action::Undo{});
  if (ctrl && !state_.job.running() && pressed('Y')) plan_apply(plan_action::Redo{});
  if (ctrl && (pressed(keys::kEqual) || pressed(keys::kKpAdd))) state_.ui.scale = std::min(2.5f, state_.ui.scale + 0.25f);
  if (ctrl && (pressed(keys::kMinus) || pressed(keys::kKpSubtract))) state_.ui.scale = std::max(0.75f, state_.ui.scale - 0.25f);
  if (ctrl && state_.mode == Mode::Plan) {
    if (const auto to = step_key(int(plan_.state().step), kPlanStepCount)) {
      PlanFields f = plan_.state();
      f.step = PlanStep(*to);
      plan_apply(plan_action::SetFields{f});
    }
    if (pressed('S')) plan_apply(plan_action::Save{});
    if (pressed('E') && !state_.job.running()) plan_apply(plan_action::ExportCase{});
  }
  if (ctrl && state_.mode == Mode::Navigate)
    if (const auto to = step_key(int(nav_.state().step), kNavStepCount))
      nav_.apply(nav_action::SetStep{NavStep(*to)}, plan_.state().result.get());
  if (ctrl && state_.mode == Mode::Nhp)
    if (const auto to = step_key(int(nhp_.state().step), kNhpStepCount)) nhp_apply(nhp_action::SetStep{NhpStep(*to)});
  if (ctrl) return;
  if (pressed('1')) state_.mode = Mode::Plan;
  if (pressed('2')) state_.mode = Mode::Nhp;
  if (pressed('3')) state_.mode = Mode::Navigate;
  if (pressed('H') || pressed(keys::kF1)) state_.ui.show_help = !state_.ui.show_help;
  if (pressed(keys::kEscape)) {
    state_.ui.show_help = false;
    plan_apply(plan_action::CancelTool{});
  }
  if (pressed('S')) state_.ui.show_slices = !state_.ui.show_slices;
  if (pressed('W')) {
    state_.view.window_preset = (state_.view.window_preset + 1) % int(std::size(kWindowPresets));
    const WindowLevel& wl = kWindowPresets[size_t(state_.view.window_preset)];
    for (auto& s : state_.view.slices) {
      s.window_hu = wl.window_hu;
      s.level_hu = wl.level_hu;
    }
  }
  if (io.KeyAlt) {
    // Alt: the selected segment's nudges (anatomical axes; Shift for half steps).
    const float step = shift ? 0.5f : 1.0f;
    if (!state_.job.running()) {
      if (pressed_repeat(keys::kRight)) plan_apply(plan_action::Nudge{0, step});
      if (pressed_repeat(keys::kLeft)) plan_apply(plan_action::Nudge{0, -step});
      if (pressed_repeat(keys::kPageUp)) plan_apply(plan_action::Nudge{1, step});
      if (pressed_repeat(keys::kPageDown)) plan_apply(plan_action::Nudge{1, -step});
      if (pressed_repeat(keys::kUp)) plan_apply(plan_action::Nudge{2, step});
      if (pressed_repeat(keys::kDown)) plan_apply(plan_action::Nudge{2, -step});
    }
    return;
  }
  if (pressed('C') && !shift) plan_apply(plan_action::TogglePreview{});
  if (pressed('K')) plan_apply(plan_action::ToggleCollisionLines{});
  if (pressed_repeat(keys::kPageUp)) plan_apply(plan_action::NudgePlane{1.0f, 0, 0, true});
  if (pressed_repeat(keys::kPageDown)) plan_apply(plan_action::NudgePlane{-1.0f, 0, 0, true});
  if (state_.mode == Mode::Nhp) {
    // NHP mode: detect, solve, apply, delete the selected photo marker.
    if (pressed('D') && !state_.job.running()) nhp_apply(nhp_action::Detect{});
    if ((pressed(keys::kEnter) || pressed(keys::kKpEnter)) && !state_.job.running()) nhp_apply(nhp_action::Solve{});
    if (pressed('A') && nhp_.state().solution && !state_.job.running()) nhp_apply(nhp_action::ApplyToCase{});
    if (pressed(keys::kDelete)) nhp_apply(nhp_action::DeleteSelected{});
  } else {
    plan_shortcuts(shift);
  }
  if (pressed('E') && state_.case_data.volume && !state_.job.running()) extract_surface(state_.ui.iso_field_hu);
  const float d_opacity = pressed_repeat(keys::kLeftBracket) ? -0.1f : pressed_repeat(keys::kRightBracket) ? 0.1f : 0.0f;
  if (d_opacity != 0) {
    const PlanState& p = plan_.state();
    const int sel = p.selected_segment;
    if (shift && sel >= 0 && size_t(sel) < p.segment_opacity.size())
      plan_apply(plan_action::SetSegmentOpacity{sel, p.segment_opacity[size_t(sel)] + d_opacity});
    else
      state_.view.bone_opacity = std::clamp(state_.view.bone_opacity + d_opacity, 0.1f, 1.0f);
  }
  if (!state_.case_data.bone) return;
  if (pressed('F')) set_standard_view(StandardView::Frontal);
  if (pressed('L')) set_standard_view(StandardView::LateralLeft);
  if (pressed('R')) set_standard_view(StandardView::LateralRight);
  if (pressed('T')) set_standard_view(StandardView::Top);
  if (pressed('B')) set_standard_view(StandardView::Bottom);
  if (pressed('P')) set_standard_view(StandardView::Posterior);
  if (pressed(keys::kHome) || pressed('0')) fit_view();
  if (pressed('V')) focus_selected();
  if (pressed_repeat(keys::kEqual) || pressed_repeat(keys::kKpAdd)) state_.view.camera.zoom(0.85f);
  if (pressed_repeat(keys::kMinus) || pressed_repeat(keys::kKpSubtract)) state_.view.camera.zoom(1.0f / 0.85f);
  const float step = 30.0f;
  const float dx = pressed_repeat(keys::kRight) ? step : pressed_repeat(keys::kLeft) ? -step : 0.0f;
  const float dy = pressed_repeat(keys::kDown) ? step : pressed_repeat(keys::kUp) ? -step : 0.0f;
  if (dx != 0 || dy != 0) {
    if (shift) state_.view.camera.pan(dx, dy, float(std::max(1, view3d_.height())));
    else state_.view.camera.orbit(dx, dy, 0.3f);
  }
}

// The Plan panel's tools (no Ctrl, not typing).
void Session::plan_shortcuts(bool shift) {
  namespace act = plan_action;
  const PlanState& p = plan_.state();
  const bool idle = state_.case_data.volume && !state_.job.running(), has_bone = state_.case_data.bone != nullptr;
  const std::string chosen(plan::standard_landmarks()[size_t(p.landmark_choice)].name);
  if (pressed('N') && has_bone) plan_apply(act::ToggleTool{PlanState::Tool::PlaceLandmark});
  if (pressed('M') && has_bone) plan_apply(act::MoveLandmark{chosen});
  if (pressed('C') && shift && has_bone) plan_apply(act::ToggleTool{PlanState::Tool::PlanePoints});
  if (pressed('U') && has_bone) plan_apply(act::ToggleTool{PlanState::Tool::Curve});
  if ((pressed(keys::kEnter) || pressed(keys::kKpEnter)) && idle && !p.curve_points.empty())
    plan_apply(act::CutCurve{state_.view.camera.forward()});
  if (pressed(keys::kBackspace)) plan_apply(act::ClearCurve{});
  if (pressed('X') && idle) plan_apply(act::CutPlane{});
  if (pressed(keys::kDelete) && idle) {
    if (p.result && p.result->landmarks.find(chosen)) plan_apply(act::RemoveLandmark{chosen});
    else plan_.state().message = chosen + " is not placed.";
  }
  if (pressed('G')) plan_apply(act::SelectStep{shift ? -1 : 1});
  if (pressed('I') && idle) plan_apply(act::ImportSegment{});
  if (pressed('O') && idle && p.result && !p.result->holder_found.empty()) plan_apply(act::RemoveHolder{});
}

void Session::draw_top_bar(float x, float y, float w, float h) {
  ImGui::SetNextWindowPos(ImVec2(x, y));
  ImGui::SetNextWindowSize(ImVec2(w, h));
  ImGui::PushStyleColor(ImGuiCol_WindowBg, ImVec4(0.06f, 0.07f, 0.09f, 1.0f));
  if (ImGui::Begin("##topbar", nullptr, kFixedPanel)) {
    const float s = state_.ui.scale, bh = h - 2 * ImGui::GetStyle().WindowPadding.y;
    if (big_font()) ImGui::PushFont(static_cast<ImFont*>(big_font()));
    ImGui::SetCursorPosY((h - ImGui::GetTextLineHeight()) * 0.5f);
    ImGui::TextUnformatted("OrthoGuide");
    if (big_font()) ImGui::PopFont();
    ImGui::SameLine(0, 40 * s);
    const struct {
      Mode mode;
      const char* label;
    } modes[] = {{Mode::Plan, "Plan  [1]"}, {Mode::Nhp, "NHP  [2]"}, {Mode::Navigate, "Navigate  [3]"}};
    ImGui::SetCursorPosY(ImGui::GetStyle().WindowPadding.y);
    for (const auto& m : modes) {
      const bool active = state_.mode == m.mode;
      ImGui::PushStyleColor(ImGuiCol_Button, active ? ImVec4(0.18f, 0.46f, 0.72f, 1.0f) : ImVec4(0.17f, 0.20f, 0.25f, 1.0f));
      if (ImGui::Button(m.label, ImVec2(170 * s, bh))) state_.mode = m.mode;
      ImGui::PopStyleColor();
      ImGui::SameLine();
    }
    const float right_w = 3 * (64 * s) + 2 * ImGui::GetStyle().ItemSpacing.x;
    if (demo_) {
      // DEMO - SIMULATED TRACKER on every screen while the demo runs, between the modes and the
      // buttons on the right; its tooltip says what is simulated and how to leave it.
      const float x0 = ImGui::GetCursorPosX() + 16 * s, x1 = w - right_w - ImGui::GetStyle().WindowPadding.x - 16 * s;
      const char* line1 = "DEMO";
      const char* line2 = "SIMULATED TRACKER";
      const float tw = std::max(ImGui::CalcTextSize(line1).x, ImGui::CalcTextSize(line2).x) + 24 * s;
      if (x1 - x0 > ImGui::CalcTextSize(line1).x + 24 * s) {
        const float bw = std::min(tw, x1 - x0);
        ImGui::SameLine(x0);
        const ImVec2 p = ImGui::GetCursorScreenPos();
        ImGui::InvisibleButton("##demo", ImVec2(bw, bh));
        ImDrawList* dl = ImGui::GetWindowDrawList();
        const ImU32 fill = demo_->failed() ? IM_COL32(200, 70, 60, 255) : IM_COL32(235, 150, 40, 255);
        dl->AddRectFilled(p, ImVec2(p.x + bw, p.y + bh), fill, 6 * s);
        const float lh = ImGui::GetTextLineHeight();
        const bool two = tw <= x1 - x0;
        const float y0 = p.y + (bh - (two ? 2 * lh : lh)) * 0.5f;
        dl->AddText(ImVec2(p.x + (bw - ImGui::CalcTextSize(line1).x) * 0.5f, y0), IM_COL32(20, 20, 20, 255), line1);
        if (two) dl->AddText(ImVec2(p.x + (bw - ImGui::CalcTextSize(line2).x) * 0.5f, y0 + lh), IM_COL32(20, 20, 20, 255), line2);
        if (ImGui::IsItemHovered())
          ImGui::SetTooltip("%s\n\n%s\nOpen a case (Plan, step 1) to leave it.", demo_->message().c_str(),
                            ui::wrap_at_spaces(ImGui::GetFont(), ImGui::GetFontSize(), demo_->what_is_simulated(), 700 * s).c_str());
      }
    }
    ImGui::SameLine(w - right_w - ImGui::GetStyle().WindowPadding.x);
    if (ImGui::Button("A-", ImVec2(64 * s, bh))) state_.ui.scale = std::max(0.75f, state_.ui.scale - 0.25f);
    ImGui::SameLine();
    if (ImGui::Button("A+", ImVec2(64 * s, bh))) state_.ui.scale = std::min(2.5f, state_.ui.scale + 0.25f);
    ImGui::SameLine();
    if (ImGui::Button("?", ImVec2(64 * s, bh))) state_.ui.show_help = !state_.ui.show_help;
  }
  ImGui::End();
  ImGui::PopStyleColor();
}

void Session::draw_status_bar(float x, float y, float w, float h) {
  ImGui::SetNextWindowPos(ImVec2(x, y));
  ImGui::SetNextWindowSize(ImVec2(w, h));
  ImGui::PushStyleVar(ImGuiStyleVar_WindowPadding, ImVec2(12 * state_.ui.scale, 6 * state_.ui.scale));
  ImGui::PushStyleColor(ImGuiCol_WindowBg, ImVec4(0.06f, 0.07f, 0.09f, 1.0f));
  if (ImGui::Begin("##status", nullptr, kFixedPanel)) {
    const CaseData& c = state_.case_data;
    const std::string name = c.path.empty() ? "no case" : std::filesystem::path(c.path).filename().string();
    ImGui::Text("Case: %s", name.c_str());
    ImGui::SameLine(0, 30 * state_.ui.scale);
    ImGui::TextUnformatted("Units: mm");
    ImGui::SameLine(0, 30 * state_.ui.scale);
    if (plan_.state().result && plan_.state().result->frame.source == "nhp")
      ImGui::TextUnformatted("Frame: CT (patient LPS); moves in NHP axes");
    else
      ImGui::TextUnformatted("Frame: CT (patient LPS)");
    ImGui::SameLine(0, 30 * state_.ui.scale);
    const nav::GuidanceSession& g = nav_.state().guidance;
    ImGui::TextDisabled("Tracker: %s%s", g.source() ? g.source_state().c_str() : g.any_sample() ? "test samples" : "not connected",
                        demo_ && g.source() ? " (DEMO: simulated)" : "");
    if (!c.error.empty()) {
      ImGui::SameLine(0, 30 * state_.ui.scale);
      ImGui::TextColored(ImVec4(1.0f, 0.45f, 0.4f, 1.0f), "Error: %s", c.error.c_str());
    } else if (demo_ && !demo_->ready()) {
      ImGui::SameLine(0, 30 * state_.ui.scale);
      if (demo_->failed()) ImGui::TextColored(ImVec4(1.0f, 0.45f, 0.4f, 1.0f), "%s", demo_->message().c_str());
      else ImGui::TextUnformatted(demo_->message().c_str());
    } else if (!state_.status_message.empty()) {
      ImGui::SameLine(0, 30 * state_.ui.scale);
      ImGui::TextUnformatted(state_.status_message.c_str());
    }
  }
  ImGui::End();
  ImGui::PopStyleColor();
  ImGui::PopStyleVar();
}

void Session::draw_job_overlay(float x, float y, float w, float h) {
  const float s = state_.ui.scale, bw = std::min(520 * s, w * 0.8f), bh = 110 * s;
  ImGui::SetNextWindowPos(ImVec2(x + (w - bw) * 0.5f, y + (h - bh) * 0.5f));
  ImGui::SetNextWindowSize(ImVec2(bw, bh));
  ImGui::SetNextWindowBgAlpha(0.92f);
  if (ImGui::Begin("##job", nullptr, kFixedPanel & ~ImGuiWindowFlags_NoBringToFrontOnFocus)) {
    ImGui::TextUnformatted(state_.job.label.c_str());
    const float f = state_.job.progress ? state_.job.progress->get() : 0.0f;
    char buf[32];
    std::snprintf(buf, sizeof buf, "%d%%", int(f * 100.0f + 0.5f));
    ImGui::ProgressBar(f, ImVec2(-1, 36 * s), buf);
  }
  ImGui::End();
}

void Session::draw_help() {
  const ImGuiIO& io = ImGui::GetIO();
  const float s = state_.ui.scale, w = std::min(760 * s, io.DisplaySize.x * 0.9f);
  ImGui::SetNextWindowPos(ImVec2(io.DisplaySize.x * 0.5f, io.DisplaySize.y * 0.5f), ImGuiCond_Always, ImVec2(0.5f, 0.5f));
  // A fixed size (not auto-resized: wrapped text in an auto-sized window wraps at one character).
  ImGui::SetNextWindowSize(ImVec2(w, io.DisplaySize.y * 0.88f), ImGuiCond_Always);
  ImGui::SetNextWindowBgAlpha(1.0f);
  if (ImGui::Begin("Keyboard and touch", nullptr, ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoMove |
                                                      ImGuiWindowFlags_NoCollapse | ImGuiWindowFlags_NoSavedSettings)) {
    if (ImGui::Button("Close  [Esc]", ImVec2(200 * s, 52 * s))) state_.ui.show_help = false;
    if (ImGui::BeginTable("##keys", 2, ImGuiTableFlags_RowBg | ImGuiTableFlags_SizingStretchProp)) {
      ImGui::TableSetupColumn("keys", ImGuiTableColumnFlags_WidthFixed, 240 * s);
      ImGui::TableSetupColumn("what", ImGuiTableColumnFlags_WidthStretch);
      for (const Shortcut& k : kShortcuts) {
        ImGui::TableNextRow();
        ImGui::TableNextColumn();
        ImGui::TextColored(ImVec4(0.55f, 0.8f, 1.0f, 1.0f), "%s", k.keys);
        ImGui::TableNextColumn();
        ImGui::TextWrapped("%s", k.action);
      }
      ImGui::EndTable();
    }
  }
  ImGui::End();
}

}  // namespace og::app
