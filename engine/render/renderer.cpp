// The OpenGL 3.3 core renderer. GL entry points come through libepoxy (works under GLX and EGL).
#include "engine/renderer.h"

#include <epoxy/gl.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <meshoptimizer.h>

#include <algorithm>
#include <limits>
#include <cmath>
#include <map>
#include <stdexcept>

#include "engine/error.h"
#include "engine/mesh_ops.h"
#include "gl_types.h"

namespace og::gfx {
namespace {

constexpr const char* kMeshVS = R"(#version 330 core
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_nrm;
layout(location = 2) in vec4 a_center_radius;  // spheres only
layout(location = 3) in vec4 a_color;          // spheres only
uniform mat4 u_model;
uniform mat4 u_view;
uniform mat4 u_proj;
uniform mat3 u_normal_view;
uniform vec4 u_color;
uniform int u_instanced;
out vec3 v_nrm;
out vec3 v_pos;
out vec4 v_color;
void main() {
  vec4 pw;
  vec3 n;
  if (u_instanced == 1) {
    pw = vec4(a_center_radius.xyz + a_center_radius.w * a_pos, 1.0);
    n = mat3(u_view) * a_nrm;
    v_color = a_color;
  } else {
    pw = u_model * vec4(a_pos, 1.0);
    n = u_normal_view * a_nrm;
    v_color = u_color;
  }
  vec4 pv = u_view * pw;
  v_pos = pv.xyz;
  v_nrm = n;
  gl_Position = u_proj * pv;
}
)";

// Two lights fixed to the camera (key from the upper left, fill from the right) with a little
// specular: reads well on bone. Back faces (inside a cut or a see-through segment) are darker.
constexpr const char* kMeshFS = R"(#version 330 core
in vec3 v_nrm;
in vec3 v_pos;
in vec4 v_color;
out vec4 o_color;
uniform float u_flash;
void main() {
  vec3 n = normalize(v_nrm);
  if (!gl_FrontFacing) n = -n;
  vec3 v = normalize(-v_pos);
  if (u_flash > 0.5) {
    // One light at the eye (an on-camera flash): shading symmetric about the view direction.
    o_color = vec4(v_color.rgb * (0.35 + 0.65 * max(dot(n, v), 0.0)), v_color.a);
    return;
  }
  vec3 l1 = normalize(vec3(-0.45, 0.55, 0.70));
  vec3 l2 = normalize(vec3(0.65, -0.15, 0.45));
  float diffuse = 0.62 * max(dot(n, l1), 0.0) + 0.28 * max(dot(n, l2), 0.0) + 0.18 * max(dot(n, v), 0.0);
  float ambient = 0.16 + 0.06 * n.y;
  float spec = 0.22 * pow(max(dot(n, normalize(l1 + v)), 0.0), 40.0);
  vec3 c = v_color.rgb * (ambient + diffuse) + vec3(spec);
  if (!gl_FrontFacing) c *= 0.55;
  o_color = vec4(c, v_color.a);
}
)";

constexpr const char* kLineVS = R"(#version 330 core
layout(location = 0) in vec3 a_pos;
uniform mat4 u_view_proj;
void main() { gl_Position = u_view_proj * vec4(a_pos, 1.0); }
)";

// Expands each segment into a screen-space quad of u_width_px.
constexpr const char* kLineGS = R"(#version 330 core
layout(lines) in;
layout(triangle_strip, max_vertices = 4) out;
uniform vec2 u_viewport_px;
uniform float u_width_px;
void main() {
  vec4 p0 = gl_in[0].gl_Position, p1 = gl_in[1].gl_Position;
  if (p0.w <= 0.0 && p1.w <= 0.0) return;
  // Clip to the near side so both ends have positive w.
  const float eps = 1e-4;
  if (p0.w < eps) p0 = mix(p0, p1, (eps - p0.w) / (p1.w - p0.w));
  if (p1.w < eps) p1 = mix(p1, p0, (eps - p1.w) / (p0.w - p1.w));
  // Depth-tested lines mostly lie on surfaces (cut outlines, collision lines): pull them toward the
  // eye by a small depth offset so that the surface under them does not hide half their pixels.
  p0.z -= 2e-4 * p0.w;
  p1.z -= 2e-4 * p1.w;
  vec2 s0 = p0.xy / p0.w * u_viewport_px, s1 = p1.xy / p1.w * u_viewport_px;
  vec2 d = s1 - s0;
  float len = length(d);
  vec2 dir = len > 1e-6 ? d / len : vec2(1.0, 0.0);
  vec2 off = vec2(-dir.y, dir.x) * u_width_px / u_viewport_px;  // NDC spans 2 over the viewport
  gl_Position = vec4(p0.xy + off * p0.w, p0.zw); EmitVertex();
  gl_Position = vec4(p0.xy - off * p0.w, p0.zw); EmitVertex();
  gl_Position = vec4(p1.xy + off * p1.w, p1.zw); EmitVertex();
  gl_Position = vec4(p1.xy - off * p1.w, p1.zw); EmitVertex();
  EndPrimitive();
}
)";

constexpr const char* kFlatFS = R"(#version 330 core
uniform vec4 u_color;
out vec4 o_color;
void main() { o_color = u_color; }
)";

constexpr const char* kQuadVS = R"(#version 330 core
const vec2 corners[4] = vec2[](vec2(-1, -1), vec2(1, -1), vec2(-1, 1), vec2(1, 1));
void main() { gl_Position = vec4(corners[gl_VertexID], 0.0, 1.0); }
)";

// A slice through the volume: pixel -> CT frame -> voxel index -> HU -> grey by window/level.
constexpr const char* kSliceFS = R"(#version 330 core
uniform sampler3D u_volume;
uniform mat4 u_ijk_from_ct;
uniform vec3 u_dims;
uniform vec3 u_origin_mm;  // CT point at the top-left pixel corner
uniform vec3 u_dx_mm;      // per pixel to the right
uniform vec3 u_dy_mm;      // per pixel down
uniform float u_height_px;
uniform float u_window;
uniform float u_level;
out vec4 o_color;
void main() {
  vec2 px = vec2(gl_FragCoord.x, u_height_px - gl_FragCoord.y);
  vec3 p = u_origin_mm + px.x * u_dx_mm + px.y * u_dy_mm;
  vec3 ijk = (u_ijk_from_ct * vec4(p, 1.0)).xyz;
  vec3 t = (ijk + 0.5) / u_dims;
  if (any(lessThan(t, vec3(0.0))) || any(greaterThan(t, vec3(1.0)))) { o_color = vec4(0.0, 0.0, 0.0, 1.0); return; }
  float hu = texture(u_volume, t).r * 32767.0;
  float g = clamp((hu - (u_level - 0.5 * u_window)) / u_window, 0.0, 1.0);
  o_color = vec4(g, g, g, 1.0);
}
)";

unsigned compile(GLenum type, const char* src) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    glDeleteShader(s);
    throw std::runtime_error(std::string("shader compile failed: ") + log);
  }
  return s;
}

unsigned link(const char* vs, const char* fs, const char* gs = nullptr) {
  const GLuint p = glCreateProgram();
  const GLuint v = compile(GL_VERTEX_SHADER, vs), f = compile(GL_FRAGMENT_SHADER, fs);
  GLuint g = 0;
  glAttachShader(p, v);
  glAttachShader(p, f);
  if (gs) {
    g = compile(GL_GEOMETRY_SHADER, gs);
    glAttachShader(p, g);
  }
  glLinkProgram(p);
  glDeleteShader(v);
  glDeleteShader(f);
  if (g) glDeleteShader(g);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetProgramInfoLog(p, sizeof log, nullptr, log);
    glDeleteProgram(p);
    throw std::runtime_error(std::string("shader link failed: ") + log);
  }
  return p;
}

struct GpuMesh {
  GLuint vao = 0, vbo = 0, ebo = 0;  // interleaved MeshVertex, triangle indices
  GLsizei index_count = 0;
  Box3 bounds;  // object frame
  bool closed = false;  // watertight, counter-clockwise from outside: back faces may be culled
};

// Uniform uploads (GLM values: gl_types.h converts).
void set_mat4(GLuint prog, const char* name, const glm::mat4& m) {
  glUniformMatrix4fv(glGetUniformLocation(prog, name), 1, GL_FALSE, glm::value_ptr(m));
}
void set_mat3(GLuint prog, const char* name, const glm::mat3& m) {
  glUniformMatrix3fv(glGetUniformLocation(prog, name), 1, GL_FALSE, glm::value_ptr(m));
}
void set_vec4(GLuint prog, const char* name, const glm::vec4& v) { glUniform4fv(glGetUniformLocation(prog, name), 1, glm::value_ptr(v)); }
void set_vec3(GLuint prog, const char* name, const glm::vec3& v) { glUniform3fv(glGetUniformLocation(prog, name), 1, glm::value_ptr(v)); }

}  // namespace

// ---------------------------------------------------------------------------------------------
RenderTarget::RenderTarget() = default;
RenderTarget::~RenderTarget() {
  if (fbo_) glDeleteFramebuffers(1, &fbo_);
  if (color_) glDeleteTextures(1, &color_);
  if (depth_) glDeleteRenderbuffers(1, &depth_);
}

void RenderTarget::resize(int width, int height) {
  width = std::max(1, width);
  height = std::max(1, height);
  if (fbo_ && width == w_ && height == h_) return;
  w_ = width;
  h_ = height;
  if (!fbo_) {
    glGenFramebuffers(1, &fbo_);
    glGenTextures(1, &color_);
    glGenRenderbuffers(1, &depth_);
  }
  glBindTexture(GL_TEXTURE_2D, color_);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, w_, h_, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glBindRenderbuffer(GL_RENDERBUFFER, depth_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH24_STENCIL8, w_, h_);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, color_, 0);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, depth_);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw std::runtime_error("offscreen framebuffer is incomplete");
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
}

void RenderTarget::bind() const {
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glViewport(0, 0, w_, h_);
}

Image RenderTarget::read() const {
  Image img;
  img.width = w_;
  img.height = h_;
  img.rgba.resize(size_t(w_) * size_t(h_) * 4);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, w_, h_, GL_RGBA, GL_UNSIGNED_BYTE, img.rgba.data());
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  flip_vertically(img);
  return img;
}

Texture2D::Texture2D(const Image& image) { upload(image); }
Texture2D::~Texture2D() {
  if (id_) glDeleteTextures(1, &id_);
}
void Texture2D::upload(const Image& image) {
  if (!id_) glGenTextures(1, &id_);
  w_ = image.width;
  h_ = image.height;
  glBindTexture(GL_TEXTURE_2D, id_);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, w_, h_, 0, GL_RGBA, GL_UNSIGNED_BYTE, image.rgba.data());
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
}

// ---------------------------------------------------------------------------------------------
struct Renderer::Impl {
  GLuint mesh_prog = 0, line_prog = 0, flat_prog = 0, slice_prog = 0;
  std::map<MeshId, GpuMesh> meshes;
  MeshId next_id = 1;
  GpuMesh sphere;
  GLuint sphere_instances = 0;
  GLuint line_vao = 0, line_vbo = 0;
  GLuint empty_vao = 0;
  GLuint volume_tex = 0;
  Eigen::Vector3f volume_dims{0, 0, 0};
  Eigen::Matrix4f ijk_from_ct = Eigen::Matrix4f::Identity();

  GpuMesh make_gpu(const Mesh& m) {
    GpuMesh g;
    glGenVertexArrays(1, &g.vao);
    glBindVertexArray(g.vao);
    // Triangles in vertex-cache order, then vertices in the order the triangles first use them
    // (meshoptimizer): the same triangles over the same vertices, fetched and shaded fewer times.
    std::vector<MeshVertex> unordered(m.positions_mm.size());
    for (size_t i = 0; i < unordered.size(); ++i) unordered[i] = {to_glm(m.positions_mm[i]), to_glm(m.normals[i])};
    std::vector<uint32_t> indices(m.triangles.size() * 3);
    std::vector<MeshVertex> vertices(unordered.size());
    if (!indices.empty()) {
      meshopt_optimizeVertexCache(indices.data(), m.triangles.front().data(), indices.size(), unordered.size());
      vertices.resize(meshopt_optimizeVertexFetch(vertices.data(), indices.data(), indices.size(), unordered.data(), unordered.size(),
                                                  sizeof(MeshVertex)));
    }
    glGenBuffers(1, &g.vbo);
    glBindBuffer(GL_ARRAY_BUFFER, g.vbo);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(vertices.size() * sizeof(MeshVertex)), vertices.data(), GL_STATIC_DRAW);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(MeshVertex), reinterpret_cast<void*>(offsetof(MeshVertex, position_mm)));
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(MeshVertex), reinterpret_cast<void*>(offsetof(MeshVertex, normal)));
    glGenBuffers(1, &g.ebo);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, g.ebo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(indices.size() * sizeof(uint32_t)), indices.data(), GL_STATIC_DRAW);
    g.index_count = GLsizei(m.triangles.size() * 3);
    glBindVertexArray(0);
    if (!m.positions_mm.empty()) {
      g.bounds.min_mm = g.bounds.max_mm = m.positions_mm[0];
      for (const auto& p : m.positions_mm) {
        g.bounds.min_mm = g.bounds.min_mm.cwiseMin(p);
        g.bounds.max_mm = g.bounds.max_mm.cwiseMax(p);
      }
    }
    return g;
  }
  static void free_gpu(GpuMesh& g) {
    glDeleteBuffers(1, &g.vbo);
    glDeleteBuffers(1, &g.ebo);
    glDeleteVertexArrays(1, &g.vao);
  }
};

Renderer::Renderer() : impl_(std::make_unique<Impl>()) {
  Impl& d = *impl_;
  d.mesh_prog = link(kMeshVS, kMeshFS);
  d.line_prog = link(kLineVS, kFlatFS, kLineGS);
  d.flat_prog = link(kLineVS, kFlatFS);
  d.slice_prog = link(kQuadVS, kSliceFS);
  // Drawn per instance as centre + radius * position and lit by its normals, which for a unit
  // sphere about the origin are the positions themselves. Two subdivisions (320 triangles) are
  // what the golden pictures were made with.
  d.sphere = d.make_gpu(make_icosphere(2, 1.0f));
  glBindVertexArray(d.sphere.vao);
  glGenBuffers(1, &d.sphere_instances);
  glBindBuffer(GL_ARRAY_BUFFER, d.sphere_instances);
  glEnableVertexAttribArray(2);
  glVertexAttribPointer(2, 4, GL_FLOAT, GL_FALSE, sizeof(SphereInstance), reinterpret_cast<void*>(offsetof(SphereInstance, center_radius_mm)));
  glVertexAttribDivisor(2, 1);
  glEnableVertexAttribArray(3);
  glVertexAttribPointer(3, 4, GL_FLOAT, GL_FALSE, sizeof(SphereInstance), reinterpret_cast<void*>(offsetof(SphereInstance, color)));
  glVertexAttribDivisor(3, 1);
  glBindVertexArray(0);
  glGenVertexArrays(1, &d.line_vao);
  glGenBuffers(1, &d.line_vbo);
  glBindVertexArray(d.line_vao);
  glBindBuffer(GL_ARRAY_BUFFER, d.line_vbo);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(LineVertex), nullptr);
  glBindVertexArray(0);
  glGenVertexArrays(1, &d.empty_vao);
}

Renderer::~Renderer() {
  Impl& d = *impl_;
  for (auto& [id, g] : d.meshes) Impl::free_gpu(g);
  Impl::free_gpu(d.sphere);
  glDeleteBuffers(1, &d.sphere_instances);
  glDeleteBuffers(1, &d.line_vbo);
  glDeleteVertexArrays(1, &d.line_vao);
  glDeleteVertexArrays(1, &d.empty_vao);
  if (d.volume_tex) glDeleteTextures(1, &d.volume_tex);
  for (GLuint p : {d.mesh_prog, d.line_prog, d.flat_prog, d.slice_prog}) glDeleteProgram(p);
}

MeshId Renderer::upload(const Mesh& mesh, bool closed) {
  if (mesh.normals.size() != mesh.positions_mm.size()) {
    Mesh copy = mesh;
    compute_vertex_normals(copy);
    return upload(copy, closed);
  }
  const MeshId id = impl_->next_id++;
  impl_->meshes[id] = impl_->make_gpu(mesh);
  impl_->meshes[id].closed = closed;
  return id;
}

void Renderer::release(MeshId id) {
  auto it = impl_->meshes.find(id);
  if (it == impl_->meshes.end()) return;
  Impl::free_gpu(it->second);
  impl_->meshes.erase(it);
}

Box3 Renderer::bounds(MeshId id, const Eigen::Matrix4f& T) const {
  auto it = impl_->meshes.find(id);
  if (it == impl_->meshes.end()) throw ArgumentError("no mesh with id " + std::to_string(id));
  const Box3& b = it->second.bounds;
  Box3 out;
  bool first = true;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3f p((c & 1) ? b.max_mm.x() : b.min_mm.x(), (c & 2) ? b.max_mm.y() : b.min_mm.y(),
                            (c & 4) ? b.max_mm.z() : b.min_mm.z());
    const Eigen::Vector3f q = (T * p.homogeneous()).head<3>();
    out.min_mm = first ? q : out.min_mm.cwiseMin(q);
    out.max_mm = first ? q : out.max_mm.cwiseMax(q);
    first = false;
  }
  return out;
}

std::vector<ProjectedLabel> Renderer::render_3d(RenderTarget& target, const Scene3D& scene, const Camera& camera) {
  Impl& d = *impl_;
  stats_ = {};
  target.bind();
  glClearColor(scene.background.x(), scene.background.y(), scene.background.z(), scene.background.w());
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LEQUAL);
  glDisable(GL_CULL_FACE);

  const float aspect = float(target.width()) / float(target.height());
  // Scene radius around the target, for the depth range.
  float radius = 1.0f;
  auto grow = [&](const Eigen::Vector3f& p, float r) { radius = std::max(radius, (p - camera.target_mm).norm() + r); };
  for (const DrawMesh& m : scene.meshes) {
    auto it = d.meshes.find(m.mesh);
    if (it == d.meshes.end()) continue;
    const Box3 b = bounds(m.mesh, m.T_world_object);
    grow(b.min_mm, 0);
    grow(b.max_mm, 0);
  }
  for (const DrawSphere& s : scene.spheres) grow(s.center_mm, s.radius_mm);
  for (const DrawPlane& p : scene.planes) grow(p.center_mm, p.half_size_mm * 1.5f);
  for (const DrawPolyline& l : scene.polylines)
    for (const auto& p : l.points_mm) grow(p, 0);
  const Eigen::Matrix4f V = camera.view();  // view z for the transparent sort; the normal matrices
  const Eigen::Matrix4f P = camera.projection(aspect, radius);
  const glm::mat4 V_gl = to_glm(V), P_gl = to_glm(P);

  // Meshes: opaque first, then transparent back to front.
  std::vector<std::pair<float, const DrawMesh*>> transparent;
  glUseProgram(d.mesh_prog);
  set_mat4(d.mesh_prog, "u_view", V_gl);
  set_mat4(d.mesh_prog, "u_proj", P_gl);
  glUniform1i(glGetUniformLocation(d.mesh_prog, "u_instanced"), 0);
  glUniform1f(glGetUniformLocation(d.mesh_prog, "u_flash"), scene.flash ? 1.0f : 0.0f);
  auto draw_mesh = [&](const DrawMesh& m) {
    const GpuMesh& g = d.meshes.at(m.mesh);
    set_mat4(d.mesh_prog, "u_model", to_glm(m.T_world_object));
    const Eigen::Matrix3f nv = (V.topLeftCorner<3, 3>() * m.T_world_object.topLeftCorner<3, 3>()).inverse().transpose();
    set_mat3(d.mesh_prog, "u_normal_view", to_glm(nv));
    set_vec4(d.mesh_prog, "u_color", to_glm(m.color));
    glBindVertexArray(g.vao);
    // Back faces of a closed, opaque mesh cannot show unless the near plane cuts into it: culled
    // when its whole box lies beyond the near plane. Not under a mirroring transform: it turns the
    // winding, and such a mesh is drawn (and shaded) as before, every face.
    bool cull = false;
    if (g.closed && m.color.w() >= 1.0f && m.T_world_object.topLeftCorner<3, 3>().determinant() > 0.0f) {
      const bool perspective = P(3, 3) == 0.0f;
      const float near_mm = perspective ? P(2, 3) / (P(2, 2) - 1.0f) : (P(2, 3) + 1.0f) / P(2, 2);
      const Eigen::Matrix4f VM = V * m.T_world_object;
      float nearest_depth_mm = std::numeric_limits<float>::max();
      for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3f p((c & 1) ? g.bounds.max_mm.x() : g.bounds.min_mm.x(), (c & 2) ? g.bounds.max_mm.y() : g.bounds.min_mm.y(),
                                (c & 4) ? g.bounds.max_mm.z() : g.bounds.min_mm.z());
        nearest_depth_mm = std::min(nearest_depth_mm, -(VM * p.homogeneous()).z());
      }
      cull = nearest_depth_mm > near_mm + 1e-3f * std::abs(near_mm) + 1e-3f;
    }
    if (cull) {
      glEnable(GL_CULL_FACE);
      glCullFace(GL_BACK);
    }
    glDrawElements(GL_TRIANGLES, g.index_count, GL_UNSIGNED_INT, nullptr);
    if (cull) glDisable(GL_CULL_FACE);
    stats_.triangles += size_t(g.index_count / 3);
    ++stats_.draw_calls;
  };
  for (const DrawMesh& m : scene.meshes) {
    if (!d.meshes.count(m.mesh) || m.color.w() <= 0.0f) continue;
    if (m.color.w() < 1.0f) {
      const Eigen::Vector3f c = bounds(m.mesh, m.T_world_object).center();
      transparent.push_back({(V * c.homogeneous()).z(), &m});
      continue;
    }
    draw_mesh(m);
  }

  // Spheres (instanced).
  if (!scene.spheres.empty()) {
    std::vector<SphereInstance> inst;
    inst.reserve(scene.spheres.size());
    bool any_transparent = false;
    for (const DrawSphere& s : scene.spheres) {
      inst.push_back({glm::vec4(to_glm(s.center_mm), s.radius_mm), to_glm(s.color)});
      any_transparent |= s.color.w() < 1.0f;
    }
    glUniform1i(glGetUniformLocation(d.mesh_prog, "u_instanced"), 1);
    glBindVertexArray(d.sphere.vao);
    glBindBuffer(GL_ARRAY_BUFFER, d.sphere_instances);
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(inst.size() * sizeof(SphereInstance)), inst.data(), GL_STREAM_DRAW);
    if (any_transparent) {
      glEnable(GL_BLEND);
      glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    }
    glDrawElementsInstanced(GL_TRIANGLES, d.sphere.index_count, GL_UNSIGNED_INT, nullptr, GLsizei(scene.spheres.size()));
    glDisable(GL_BLEND);
    stats_.triangles += size_t(d.sphere.index_count / 3) * scene.spheres.size();
    ++stats_.draw_calls;
    glUniform1i(glGetUniformLocation(d.mesh_prog, "u_instanced"), 0);
  }

  // Transparent meshes, farthest first (view z is negative in front of the camera).
  std::sort(transparent.begin(), transparent.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  if (!transparent.empty()) {
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    glDepthMask(GL_FALSE);
    for (const auto& [z, m] : transparent) draw_mesh(*m);
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
  }

  // Planes: translucent quads with an outline.
  const glm::mat4 VP = P_gl * V_gl;
  std::vector<DrawPolyline> outlines;
  if (!scene.planes.empty()) {
    glUseProgram(d.flat_prog);
    set_mat4(d.flat_prog, "u_view_proj", VP);
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    glDepthMask(GL_FALSE);
    glBindVertexArray(d.line_vao);
    glBindBuffer(GL_ARRAY_BUFFER, d.line_vbo);
    for (const DrawPlane& p : scene.planes) {
      const Eigen::Vector3f n = p.normal.normalized();
      const Eigen::Vector3f u = n.unitOrthogonal(), v = n.cross(u);
      const float s = p.half_size_mm;
      const Eigen::Vector3f q[4] = {p.center_mm - s * u - s * v, p.center_mm + s * u - s * v, p.center_mm - s * u + s * v,
                                    p.center_mm + s * u + s * v};
      const LineVertex quad[4] = {to_glm(q[0]), to_glm(q[1]), to_glm(q[2]), to_glm(q[3])};
      glBufferData(GL_ARRAY_BUFFER, sizeof quad, quad, GL_STREAM_DRAW);
      set_vec4(d.flat_prog, "u_color", to_glm(p.color));
      glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
      ++stats_.draw_calls;
      DrawPolyline o;
      o.points_mm = {q[0], q[1], q[3], q[2]};
      o.closed = true;
      o.color = Eigen::Vector4f(p.color.x(), p.color.y(), p.color.z(), 1.0f);
      o.width_px = 2.0f;
      outlines.push_back(std::move(o));
    }
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
  }

  // Polylines: depth-tested ones, then those on top.
  glUseProgram(d.line_prog);
  set_mat4(d.line_prog, "u_view_proj", VP);
  glUniform2f(glGetUniformLocation(d.line_prog, "u_viewport_px"), float(target.width()), float(target.height()));
  glBindVertexArray(d.line_vao);
  glBindBuffer(GL_ARRAY_BUFFER, d.line_vbo);
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  auto draw_lines = [&](const DrawPolyline& l) {
    if (l.points_mm.size() < 2) return;
    std::vector<LineVertex> seg;
    if (l.segments) {
      const size_t n = l.points_mm.size() & ~size_t(1);
      seg.reserve(n);
      for (size_t i = 0; i < n; ++i) seg.push_back(to_glm(l.points_mm[i]));
    } else {
      const size_t n = l.points_mm.size(), segs = l.closed ? n : n - 1;
      seg.reserve(2 * segs);
      for (size_t i = 0; i < segs; ++i) {
        seg.push_back(to_glm(l.points_mm[i]));
        seg.push_back(to_glm(l.points_mm[(i + 1) % n]));
      }
    }
    glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(seg.size() * sizeof(LineVertex)), seg.data(), GL_STREAM_DRAW);
    set_vec4(d.line_prog, "u_color", to_glm(l.color));
    glUniform1f(glGetUniformLocation(d.line_prog, "u_width_px"), l.width_px);
    glDrawArrays(GL_LINES, 0, GLsizei(seg.size()));
    ++stats_.draw_calls;
  };
  for (const auto& l : outlines) draw_lines(l);
  for (const auto& l : scene.polylines)
    if (!l.on_top) draw_lines(l);
  glDisable(GL_DEPTH_TEST);
  for (const auto& l : scene.polylines)
    if (l.on_top) draw_lines(l);
  glDisable(GL_BLEND);
  glBindVertexArray(0);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);

  std::vector<ProjectedLabel> labels;
  for (const Label3D& l : scene.labels) {
    ProjectedLabel p;
    p.text = l.text;
    p.in_front = camera.project(l.anchor_mm, float(target.width()), float(target.height()), p.position_px) &&
                 p.position_px.x() >= 0 && p.position_px.y() >= 0 && p.position_px.x() < float(target.width()) &&
                 p.position_px.y() < float(target.height());
    labels.push_back(std::move(p));
  }
  return labels;
}

void Renderer::set_volume(const Volume& volume) {
  Impl& d = *impl_;
  volume.validate();
  GLint max3d = 0;
  glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &max3d);
  for (int a = 0; a < 3; ++a)
    if (volume.dims[size_t(a)] > max3d)
      throw ArgumentError("volume dimension " + std::to_string(volume.dims[size_t(a)]) + " exceeds the GPU's 3D texture limit " +
                          std::to_string(max3d));
  if (!d.volume_tex) glGenTextures(1, &d.volume_tex);
  glBindTexture(GL_TEXTURE_3D, d.volume_tex);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 2);
  glTexImage3D(GL_TEXTURE_3D, 0, GL_R16_SNORM, volume.dims[0], volume.dims[1], volume.dims[2], 0, GL_RED, GL_SHORT,
               volume.voxels.data());
  glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  for (GLenum w : {GL_TEXTURE_WRAP_S, GL_TEXTURE_WRAP_T, GL_TEXTURE_WRAP_R}) glTexParameteri(GL_TEXTURE_3D, w, GL_CLAMP_TO_EDGE);
  glBindTexture(GL_TEXTURE_3D, 0);
  d.volume_dims = Eigen::Vector3f(float(volume.dims[0]), float(volume.dims[1]), float(volume.dims[2]));
  d.ijk_from_ct = volume.T_ct_ijk().inverse().cast<float>();
}

bool Renderer::has_volume() const { return impl_->volume_tex != 0; }

void Renderer::render_slice(RenderTarget& target, const SliceView& view) {
  Impl& d = *impl_;
  target.bind();
  glDisable(GL_DEPTH_TEST);
  glClearColor(0, 0, 0, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  if (!d.volume_tex) return;
  SliceView v = view;
  v.width_px = float(target.width());
  v.height_px = float(target.height());
  glUseProgram(d.slice_prog);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_3D, d.volume_tex);
  glUniform1i(glGetUniformLocation(d.slice_prog, "u_volume"), 0);
  set_mat4(d.slice_prog, "u_ijk_from_ct", to_glm(d.ijk_from_ct));
  set_vec3(d.slice_prog, "u_dims", to_glm(d.volume_dims));
  set_vec3(d.slice_prog, "u_origin_mm", to_glm(v.to_world(0, 0)));
  set_vec3(d.slice_prog, "u_dx_mm", to_glm(Eigen::Vector3f(v.right() * v.mm_per_px())));
  set_vec3(d.slice_prog, "u_dy_mm", to_glm(Eigen::Vector3f(-v.up() * v.mm_per_px())));
  glUniform1f(glGetUniformLocation(d.slice_prog, "u_height_px"), v.height_px);
  glUniform1f(glGetUniformLocation(d.slice_prog, "u_window"), std::max(1.0f, v.window_hu));
  glUniform1f(glGetUniformLocation(d.slice_prog, "u_level"), v.level_hu);
  glBindVertexArray(d.empty_vao);
  glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
  glBindVertexArray(0);
  glBindTexture(GL_TEXTURE_3D, 0);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
}

}  // namespace og::gfx
