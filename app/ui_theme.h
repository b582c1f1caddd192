#pragma once
// The touch-friendly look: a large TTF font and big hit targets, scaled by the UI scale setting.
#include <imgui.h>

namespace og::app {

/// The window's parts are fixed panels laid out by Session::frame (no floating windows).
inline constexpr ImGuiWindowFlags kFixedPanel = ImGuiWindowFlags_NoTitleBar | ImGuiWindowFlags_NoResize |
                                                ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoCollapse |
                                                ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoBringToFrontOnFocus;
/// A panel that shows a rendered view: no padding-driven scrolling, the wheel goes to the view.
inline constexpr ImGuiWindowFlags kFixedView = kFixedPanel | ImGuiWindowFlags_NoScrollbar | ImGuiWindowFlags_NoScrollWithMouse;

/// Loads the fonts at `scale` (DejaVu Sans from fonts-dejavu-core; ImGui's bitmap font if it is
/// missing) and sets the style. Call before the first frame and whenever the scale changes
/// (then re-create the renderer backend's font texture).
void apply_theme(float scale);
/// The large font for numbers read from a distance (falls back to the default font).
void* big_font();
/// The small font for captions under buttons (null when the TTF is missing).
void* small_font();

}  // namespace og::app
