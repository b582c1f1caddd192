#pragma once
// What the renderer hands OpenGL, in GLM (as OpenGL code conventionally writes it): the vertex
// and instance layouts of its buffers, and the matrices and vectors of its uniforms. Geometry and
// numerics stay Eigen everywhere else (meshes, cameras, transforms); this file is the one place
// they become GLM. Both are column-major, so a conversion is a copy of the same floats.
#include <Eigen/Core>
#include <glm/glm.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <cstddef>

namespace og::gfx {

inline glm::mat4 to_glm(const Eigen::Matrix4f& m) { return glm::make_mat4(m.data()); }
inline glm::mat3 to_glm(const Eigen::Matrix3f& m) { return glm::make_mat3(m.data()); }
inline glm::vec3 to_glm(const Eigen::Vector3f& v) { return {v.x(), v.y(), v.z()}; }
inline glm::vec4 to_glm(const Eigen::Vector4f& v) { return {v.x(), v.y(), v.z(), v.w()}; }

/// One vertex of an uploaded mesh (attributes 0 and 1), interleaved.
struct MeshVertex {
  glm::vec3 position_mm;  ///< object frame
  glm::vec3 normal;
};
/// One sphere of the instanced draw (attributes 2 and 3).
struct SphereInstance {
  glm::vec4 center_radius_mm;  ///< xyz centre (world frame), w radius
  glm::vec4 color;             ///< rgba
};
/// A polyline or plane vertex (attribute 0), world frame.
using LineVertex = glm::vec3;

static_assert(sizeof(MeshVertex) == 6 * sizeof(float) && offsetof(MeshVertex, normal) == 3 * sizeof(float));
static_assert(sizeof(SphereInstance) == 8 * sizeof(float) && offsetof(SphereInstance, color) == 4 * sizeof(float));
static_assert(sizeof(LineVertex) == 3 * sizeof(float));

}  // namespace og::gfx
