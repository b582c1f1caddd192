#include "ui_theme.h"

#include <imgui.h>

#include <filesystem>

namespace og::app {
namespace {
ImFont* g_big = nullptr;
ImFont* g_small = nullptr;
const char* kFontPaths[] = {"/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                            "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf"};
const char* kBoldPaths[] = {"/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf",
                            "/usr/share/fonts/truetype/noto/NotoSans-Bold.ttf"};
}  // namespace

void* big_font() { return g_big; }
void* small_font() { return g_small; }

void apply_theme(float scale) {
  ImGuiIO& io = ImGui::GetIO();
  io.Fonts->Clear();
  static const ImWchar ranges[] = {0x0020, 0x00FF, 0x0394, 0x0394, 0x00B2, 0x00B3, 0x2013, 0x2014, 0x2190, 0x2193, 0x2212, 0x2212, 0x2713, 0x2713, 0x25B6, 0x25B6, 0x25C0, 0x25C0, 0};
  ImFont* regular = nullptr;
  for (const char* p : kFontPaths)
    if (std::filesystem::exists(p) && (regular = io.Fonts->AddFontFromFileTTF(p, 19.0f * scale, nullptr, ranges))) break;
  if (!regular) {
    ImFontConfig cfg;
    cfg.SizePixels = 13.0f * scale;
    io.Fonts->AddFontDefault(&cfg);
  }
  g_big = nullptr;
  for (const char* p : kBoldPaths)
    if (std::filesystem::exists(p) && (g_big = io.Fonts->AddFontFromFileTTF(p, 30.0f * scale, nullptr, ranges))) break;
  g_small = nullptr;
  for (const char* p : kFontPaths)
    if (std::filesystem::exists(p) && (g_small = io.Fonts->AddFontFromFileTTF(p, 13.0f * scale, nullptr, ranges))) break;
  io.Fonts->Build();

  ImGuiStyle style;
  ImGui::StyleColorsDark(&style);
  style.WindowRounding = 0;
  style.FrameRounding = 6;
  style.GrabRounding = 6;
  style.WindowPadding = ImVec2(14, 12);
  style.FramePadding = ImVec2(12, 10);   // with a 19 px font: >= 48 px tall buttons where it matters
  style.ItemSpacing = ImVec2(10, 10);
  style.ItemInnerSpacing = ImVec2(8, 8);
  style.ScrollbarSize = 24;
  style.GrabMinSize = 28;
  style.WindowBorderSize = 0;
  ImVec4* c = style.Colors;
  c[ImGuiCol_WindowBg] = ImVec4(0.09f, 0.10f, 0.12f, 1.0f);
  c[ImGuiCol_ChildBg] = ImVec4(0.11f, 0.12f, 0.14f, 1.0f);
  c[ImGuiCol_Button] = ImVec4(0.20f, 0.25f, 0.32f, 1.0f);
  c[ImGuiCol_ButtonHovered] = ImVec4(0.26f, 0.36f, 0.48f, 1.0f);
  c[ImGuiCol_ButtonActive] = ImVec4(0.18f, 0.46f, 0.72f, 1.0f);
  c[ImGuiCol_Header] = ImVec4(0.20f, 0.25f, 0.32f, 1.0f);
  c[ImGuiCol_FrameBg] = ImVec4(0.16f, 0.18f, 0.22f, 1.0f);
  c[ImGuiCol_PlotHistogram] = ImVec4(0.18f, 0.60f, 0.95f, 1.0f);
  c[ImGuiCol_Text] = ImVec4(0.93f, 0.94f, 0.96f, 1.0f);
  c[ImGuiCol_TextDisabled] = ImVec4(0.60f, 0.63f, 0.68f, 1.0f);
  style.ScaleAllSizes(scale);
  ImGui::GetStyle() = style;
}

}  // namespace og::app
