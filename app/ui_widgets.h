#pragma once
// Small widgets the Plan panel's files share: section titles, full-width button rows, tall touch
// targets, fields that act on Enter.
#include <imgui.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "keys.h"

namespace og::app::ui {

inline void section(const char* title) {
  ImGui::Spacing();
  ImGui::TextColored(ImVec4(0.55f, 0.80f, 1.0f, 1.0f), "%s", title);
  ImGui::Separator();
}

// Whether the field just drawn was left by pressing Enter. (Not ImGuiInputTextFlags_EnterReturnsTrue:
// in ImGui 1.86 that flag keeps a typed number out of the value until Enter, so a click on the
// button next to the field would lose it.)
inline bool left_with_enter() {
  return ImGui::IsItemDeactivated() && (ImGui::IsKeyPressed(keys::kEnter, false) || ImGui::IsKeyPressed(keys::kKpEnter, false));
}

// Greyed text wrapped at the panel's width (descriptions must not be clipped).
inline void disabled_wrapped(const char* text) {
  ImGui::PushStyleColor(ImGuiCol_Text, ImGui::GetStyle().Colors[ImGuiCol_TextDisabled]);
  ImGui::TextWrapped("%s", text);
  ImGui::PopStyleColor();
}

// Big buttons in rows of `per_row`, full panel width.
inline float button_width(int per_row) {
  const float avail = ImGui::GetContentRegionAvail().x, sp = ImGui::GetStyle().ItemSpacing.x;
  return (avail - sp * float(per_row - 1)) / float(per_row);
}

// Frame padding that makes fields, checkboxes and selectables `height` tall (touch targets).
struct TallFrames {
  explicit TallFrames(float height) {
    const ImGuiStyle& st = ImGui::GetStyle();
    ImGui::PushStyleVar(ImGuiStyleVar_FramePadding,
                        ImVec2(st.FramePadding.x, std::max(st.FramePadding.y, (height - ImGui::GetFontSize()) * 0.5f)));
  }
  ~TallFrames() { ImGui::PopStyleVar(); }
  TallFrames(const TallFrames&) = delete;
  TallFrames& operator=(const TallFrames&) = delete;
};

// A button that shows whether its click tool is on.
inline bool tool_button(const char* label, bool active, ImVec2 size) {
  if (active) ImGui::PushStyleColor(ImGuiCol_Button, ImVec4(0.18f, 0.46f, 0.72f, 1.0f));
  const bool clicked = ImGui::Button(label, size);
  if (active) ImGui::PopStyleColor();
  return clicked;
}

// A text field bound to `value`, `height` tall; true when Enter was pressed in it.
inline bool text_field(const char* id, const char* hint, std::string& value, float width, float height) {
  char buf[512];
  std::snprintf(buf, sizeof buf, "%s", value.c_str());
  TallFrames tall(height);
  ImGui::SetNextItemWidth(width);
  const bool enter = ImGui::InputTextWithHint(id, hint, buf, sizeof buf, ImGuiInputTextFlags_EnterReturnsTrue);
  value = buf;
  return enter;
}

}  // namespace og::app::ui
