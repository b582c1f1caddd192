// The GLFW window backend: the only file besides gl_context_egl.cpp that calls glfw*.
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_impl_glfw.h>

#include <stdexcept>

#include "engine/window.h"

namespace og::gfx {

struct Window::Impl {
  GLFWwindow* window = nullptr;
};

namespace {
std::string glfw_error() {
  const char* d = nullptr;
  glfwGetError(&d);
  return d ? d : "unknown GLFW error";
}
}  // namespace

bool Window::display_available() {
  glfwSetErrorCallback(nullptr);
  if (!glfwInit()) return false;
  // Keep GLFW initialised: a Window will be opened next (glfwInit is cheap to repeat).
  return true;
}

Window::Window(int width, int height, const std::string& title) : impl_(std::make_unique<Impl>()) {
  if (!glfwInit()) throw std::runtime_error("no display: " + glfw_error());
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_SCALE_TO_MONITOR, GLFW_TRUE);
  impl_->window = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
  if (!impl_->window) throw std::runtime_error("cannot open an OpenGL 3.3 window: " + glfw_error());
  glfwMakeContextCurrent(impl_->window);
  glfwSwapInterval(1);
}

Window::~Window() {
  if (impl_->window) glfwDestroyWindow(impl_->window);
  glfwTerminate();
}

bool Window::should_close() const { return glfwWindowShouldClose(impl_->window) != 0; }
void Window::request_close() { glfwSetWindowShouldClose(impl_->window, GLFW_TRUE); }
void Window::poll_events(double timeout_s) {
  if (timeout_s > 0) glfwWaitEventsTimeout(timeout_s);
  else glfwPollEvents();
}
void Window::swap_buffers() { glfwSwapBuffers(impl_->window); }
void Window::framebuffer_size(int& w, int& h) const { glfwGetFramebufferSize(impl_->window, &w, &h); }
float Window::content_scale() const {
  float x = 1, y = 1;
  glfwGetWindowContentScale(impl_->window, &x, &y);
  return x > 0 ? x : 1.0f;
}
void Window::imgui_init() { ImGui_ImplGlfw_InitForOpenGL(impl_->window, true); }
void Window::imgui_new_frame() { ImGui_ImplGlfw_NewFrame(); }
void Window::imgui_shutdown() { ImGui_ImplGlfw_Shutdown(); }

}  // namespace og::gfx
