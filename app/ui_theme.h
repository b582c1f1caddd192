#pragma once
// The touch-friendly look: a large TTF font and big hit targets, scaled by the UI scale setting.
namespace og::app {

/// Loads the fonts at `scale` (DejaVu Sans from fonts-dejavu-core; ImGui's bitmap font if it is
/// missing) and sets the style. Call before the first frame and whenever the scale changes
/// (then re-create the renderer backend's font texture).
void apply_theme(float scale);
/// The large font for numbers read from a distance (falls back to the default font).
void* big_font();

}  // namespace og::app
