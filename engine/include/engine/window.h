#pragma once
// The on-screen window (GLFW): the only place besides gl_context_egl.cpp with platform calls.
// It owns the OpenGL context and Dear ImGui's platform side (input, cursors, clipboard).
#include <memory>
#include <string>

namespace og::gfx {

class Window {
 public:
  /// Opens a window with an OpenGL 3.3 core context, made current, vsync on. Throws
  /// std::runtime_error when there is no display or the context cannot be made.
  Window(int width, int height, const std::string& title);
  ~Window();
  Window(const Window&) = delete;
  Window& operator=(const Window&) = delete;

  /// Whether a display is there to open windows on (GLFW initialises).
  static bool display_available();

  bool should_close() const;
  void request_close();
  /// Waits for events at most `timeout_s` (0 = poll), then dispatches them (to ImGui).
  void poll_events(double timeout_s = 0.0);
  void swap_buffers();
  void framebuffer_size(int& w, int& h) const;
  /// Content scale (HiDPI factor) of the monitor the window is on.
  float content_scale() const;

  /// ImGui platform backend for this window: call init once after ImGui::CreateContext, new_frame
  /// before each ImGui::NewFrame, shutdown before ImGui::DestroyContext.
  void imgui_init();
  void imgui_new_frame();
  void imgui_shutdown();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace og::gfx
