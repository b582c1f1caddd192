// Headless OpenGL through EGL: the one file besides window_glfw.cpp that calls egl*.
// Tries Mesa's surfaceless platform first (no display, no config needed), then the default
// display with a 1x1 pbuffer. Requests a 3.3 core context; rendering goes to framebuffer objects.
#include <epoxy/egl.h>  // EGL through libepoxy too: one loader for EGL and GL
#include <epoxy/gl.h>

#include <cstdio>
#include <stdexcept>
#include <string>

#include "engine/gl_context.h"

namespace og::gfx {

struct HeadlessContext::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  EGLSurface surface = EGL_NO_SURFACE;
};

namespace {
std::string egl_error(const char* what) {
  char buf[64];
  std::snprintf(buf, sizeof buf, " (EGL error 0x%04x)", unsigned(eglGetError()));
  return std::string(what) + buf;
}
}  // namespace

HeadlessContext::HeadlessContext() : impl_(std::make_unique<Impl>()) {
  Impl& d = *impl_;
  auto get_platform_display =
      reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  bool surfaceless = false;
  if (get_platform_display) {
    d.display = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    surfaceless = d.display != EGL_NO_DISPLAY;
  }
  EGLint major = 0, minor = 0;
  if (d.display == EGL_NO_DISPLAY || !eglInitialize(d.display, &major, &minor)) {
    surfaceless = false;
    d.display = eglGetDisplay(EGL_DEFAULT_DISPLAY);
    if (d.display == EGL_NO_DISPLAY || !eglInitialize(d.display, &major, &minor))
      throw std::runtime_error(egl_error("no EGL display for headless rendering"));
  }
  if (!eglBindAPI(EGL_OPENGL_API)) throw std::runtime_error(egl_error("EGL cannot bind the OpenGL API"));

  EGLConfig config = nullptr;
  if (!surfaceless) {
    const EGLint attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                              EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_NONE};
    EGLint n = 0;
    if (!eglChooseConfig(d.display, attribs, &config, 1, &n) || n < 1)
      throw std::runtime_error(egl_error("no EGL config for an OpenGL pbuffer"));
    const EGLint pb[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
    d.surface = eglCreatePbufferSurface(d.display, config, pb);
    if (d.surface == EGL_NO_SURFACE) throw std::runtime_error(egl_error("cannot create an EGL pbuffer"));
  }
  const EGLint ctx_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 3,
                                EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  d.context = eglCreateContext(d.display, surfaceless ? EGL_NO_CONFIG_KHR : config, EGL_NO_CONTEXT, ctx_attribs);
  if (d.context == EGL_NO_CONTEXT) throw std::runtime_error(egl_error("cannot create an OpenGL 3.3 core context"));
  if (!eglMakeCurrent(d.display, d.surface, d.surface, d.context))
    throw std::runtime_error(egl_error("cannot make the EGL context current"));
}

HeadlessContext::~HeadlessContext() {
  Impl& d = *impl_;
  if (d.display != EGL_NO_DISPLAY) {
    eglMakeCurrent(d.display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (d.context != EGL_NO_CONTEXT) eglDestroyContext(d.display, d.context);
    if (d.surface != EGL_NO_SURFACE) eglDestroySurface(d.display, d.surface);
    // No eglTerminate: the display is process-wide and stays initialised for the next context
    // (eglInitialize on it is then a no-op). Terminating unloads Mesa's driver, which reloading
    // costs every later context, and leaves the driver's own allocations behind in an unloaded
    // module, which LeakSanitizer reports and no suppression can name.
  }
}

std::string HeadlessContext::renderer() const {
  const auto* r = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const auto* v = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  return std::string(r ? r : "?") + ", OpenGL " + (v ? v : "?");
}

}  // namespace og::gfx
