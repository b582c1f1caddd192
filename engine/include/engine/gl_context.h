#pragma once
// A headless OpenGL 3.3 core context (EGL; Mesa llvmpipe works with no display). Construction
// makes it current on the calling thread; rendering goes into framebuffer objects.
#include <memory>
#include <string>

namespace og::gfx {

class HeadlessContext {
 public:
  /// Throws std::runtime_error naming the EGL step that failed.
  HeadlessContext();
  ~HeadlessContext();
  HeadlessContext(const HeadlessContext&) = delete;
  HeadlessContext& operator=(const HeadlessContext&) = delete;
  /// "GL_RENDERER, OpenGL GL_VERSION" of the current context.
  std::string renderer() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace og::gfx
