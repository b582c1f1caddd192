#pragma once
// What the Navigate panel (ui_nav.cpp) and the overlay over the 3D view (ui_nav_overlay.cpp) share:
// the tolerance colours and the shown rounding.
#include <imgui.h>

#include <array>
#include <cmath>

namespace og::app::ui {

inline const ImVec4 kGreen(0.30f, 0.85f, 0.35f, 1.0f), kYellow(0.95f, 0.90f, 0.25f, 1.0f), kOrange(1.0f, 0.60f, 0.15f, 1.0f),
    kRed(1.0f, 0.30f, 0.25f, 1.0f), kGrey(0.65f, 0.65f, 0.65f, 1.0f);

// The surgeon's colour rule: green < t0 <= yellow < t1 <= orange < t2 <= red.
inline ImVec4 tolerance_color(double d_mm, const std::array<float, 3>& t) {
  if (d_mm < double(t[0])) return kGreen;
  if (d_mm < double(t[1])) return kYellow;
  if (d_mm < double(t[2])) return kOrange;
  return kRed;
}

inline ImU32 u32(const ImVec4& c) { return ImGui::ColorConvertFloat4ToU32(c); }

// v rounded to the 0.1 mm shown, so that a value that rounds to zero reads "+0.0", never "-0.0".
inline double shown_1(double v) {
  const double r = std::round(v * 10.0) / 10.0;
  return r == 0.0 ? 0.0 : r;
}

}  // namespace og::app::ui
