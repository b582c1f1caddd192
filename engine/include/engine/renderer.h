#pragma once
// The lean OpenGL 3.3 core renderer: meshes (per-object transform, colour, opacity; transparent
// objects sorted back to front), instanced spheres, screen-width polylines (depth-tested or on
// top), plane gizmos, CT slices with window/level, and RGBA textures. It draws into offscreen
// targets; the UI shows their textures. Needs a current OpenGL context (HeadlessContext or Window).
//
// All geometry is in the world frame (the CT frame, LPS mm) unless a transform says otherwise.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "engine/camera.h"
#include "engine/image.h"
#include "engine/mesh.h"
#include "engine/slice_view.h"
#include "engine/volume.h"

namespace og::gfx {

/// A colour + depth framebuffer whose colour texture can be shown (ImGui::Image) or read back.
class RenderTarget {
 public:
  RenderTarget();
  ~RenderTarget();
  RenderTarget(const RenderTarget&) = delete;
  RenderTarget& operator=(const RenderTarget&) = delete;
  /// (Re)allocates when the size changes; sizes are clamped to >= 1.
  void resize(int width, int height);
  void bind() const;  ///< binds the framebuffer and sets the viewport to it
  int width() const { return w_; }
  int height() const { return h_; }
  unsigned texture() const { return color_; }
  /// Reads the colour buffer back as an RGBA8 image, top row first.
  Image read() const;

 private:
  unsigned fbo_ = 0, color_ = 0, depth_ = 0;
  int w_ = 0, h_ = 0;
};

/// An RGBA8 2D texture (photographs, icons).
class Texture2D {
 public:
  Texture2D() = default;
  explicit Texture2D(const Image& image);
  ~Texture2D();
  Texture2D(const Texture2D&) = delete;
  Texture2D& operator=(const Texture2D&) = delete;
  void upload(const Image& image);
  unsigned id() const { return id_; }
  int width() const { return w_; }
  int height() const { return h_; }

 private:
  unsigned id_ = 0;
  int w_ = 0, h_ = 0;
};

using MeshId = int;

struct DrawMesh {
  MeshId mesh = -1;
  Eigen::Matrix4f T_world_object = Eigen::Matrix4f::Identity();
  Eigen::Vector4f color{0.93f, 0.89f, 0.80f, 1.0f};  ///< rgba; a < 1 draws see-through
  bool operator==(const DrawMesh&) const = default;
};
struct DrawSphere {
  Eigen::Vector3f center_mm;
  float radius_mm = 1.0f;
  Eigen::Vector4f color{1, 0, 0, 1};
  bool operator==(const DrawSphere&) const = default;
};
struct DrawPolyline {
  std::vector<Eigen::Vector3f> points_mm;
  Eigen::Vector4f color{1, 1, 0, 1};
  float width_px = 2.0f;
  bool closed = false;
  bool on_top = false;  ///< drawn over everything (no depth test)
  bool segments = false;  ///< points are taken in pairs, each pair one segment (closed ignored)
  bool operator==(const DrawPolyline&) const = default;
};
struct DrawPlane {
  Eigen::Vector3f center_mm;
  Eigen::Vector3f normal;
  float half_size_mm = 40.0f;
  Eigen::Vector4f color{0.2f, 0.6f, 1.0f, 0.25f};
  bool operator==(const DrawPlane&) const = default;
};
/// A text label anchored to a 3D point; the renderer projects it, the UI draws the text.
struct Label3D {
  Eigen::Vector3f anchor_mm;
  std::string text;
  bool operator==(const Label3D&) const = default;
};
struct ProjectedLabel {
  std::string text;
  Eigen::Vector2f position_px;  ///< in the target, origin top-left
  bool in_front = false;        ///< in front of the camera and inside the target
};

struct Scene3D {
  std::vector<DrawMesh> meshes;
  std::vector<DrawSphere> spheres;
  std::vector<DrawPolyline> polylines;
  std::vector<DrawPlane> planes;
  std::vector<Label3D> labels;
  Eigen::Vector4f background{0.11f, 0.12f, 0.14f, 1.0f};
  /// Light as from an on-camera flash (one light at the eye, shading symmetric about the view
  /// direction) instead of the two camera-fixed lights: for simulated photographs.
  bool flash = false;
  /// Value equality: a view whose scene, camera and size equal the last ones needs no new render
  /// (mesh ids name uploads, which are never reused for other geometry).
  bool operator==(const Scene3D&) const = default;
};

/// Frame statistics of the last render_3d call.
struct RenderStats {
  size_t triangles = 0;
  size_t draw_calls = 0;
};

class Renderer {
 public:
  Renderer();  ///< compiles the shaders; throws std::runtime_error with the GL log on failure
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Uploads a mesh (positions, normals; computed if missing). Returns its id. The triangles are
  /// reordered for the vertex cache and the vertices for fetching (meshoptimizer): the same
  /// surface, about 1.4x faster to draw on llvmpipe. `closed`: the mesh is watertight and wound
  /// counter-clockwise seen from outside (extract_isosurface with a padded border): an opaque draw
  /// of it then culls back faces, which can only show where the near plane cuts into it, so the
  /// culling is off whenever the mesh's box reaches the near plane (and under a mirroring transform).
  MeshId upload(const Mesh& mesh, bool closed = false);
  void release(MeshId id);
  /// World-frame bounds of a mesh under a transform.
  Box3 bounds(MeshId id, const Eigen::Matrix4f& T_world_object = Eigen::Matrix4f::Identity()) const;

  /// Draws the scene into `target` through `camera`; returns the projected labels.
  std::vector<ProjectedLabel> render_3d(RenderTarget& target, const Scene3D& scene, const Camera& camera);
  const RenderStats& stats() const { return stats_; }

  /// Uploads a CT for slice views (replaces the previous one).
  void set_volume(const Volume& volume);
  bool has_volume() const;
  /// Draws a slice of the volume into `target` as `view` maps it (grey by window/level, black
  /// outside the volume).
  void render_slice(RenderTarget& target, const SliceView& view);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  RenderStats stats_;
};

}  // namespace og::gfx
