#pragma once
// Ray picking against triangle meshes through Embree 3. Each object is a mesh with its own rigid
// transform (T_world_object) and visibility; a pick returns the nearest visible hit.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "engine/camera.h"
#include "engine/mesh.h"

namespace og {

struct PickHit {
  int object = -1;               ///< id returned by Picker::add_mesh
  uint32_t triangle = 0;         ///< index into that mesh's triangles
  Eigen::Vector3f point_mm;      ///< world frame
  Eigen::Vector3f normal;        ///< unit, world frame: the triangle's geometric normal as stored (right-hand,
                                 ///< i.e. outward for a counter-clockwise mesh), not flipped towards the ray
  float distance_mm = 0;         ///< along the ray from its origin
  Eigen::Vector2f barycentric;   ///< (u, v): point = (1-u-v) v0 + u v1 + v v2 of the triangle (object frame)
};

/// Not thread-safe: modify and pick from one thread; pick_many runs rays in parallel itself.
/// Invalid ids and malformed meshes or rays throw og::ArgumentError naming the problem; Embree
/// failures throw std::runtime_error (og::ArgumentError for Embree's invalid-argument errors).
class Picker {
 public:
  Picker();
  ~Picker();
  Picker(const Picker&) = delete;
  Picker& operator=(const Picker&) = delete;

  /// Adds a mesh (copied into Embree's buffers) with the identity transform, visible. Returns its id.
  int add_mesh(const Mesh& mesh);
  /// Replaces the geometry of object `id` (e.g. after a cut).
  void update_mesh(int id, const Mesh& mesh);
  void remove(int id);
  void set_transform(int id, const Eigen::Matrix4f& T_world_object);
  void set_visible(int id, bool visible);
  /// Nearest visible hit along the ray within [0, max_distance_mm], or nothing. The direction need
  /// not be unit (it is normalised; distances are in mm). Commits pending
  /// changes first (cheap: only the top-level scene is rebuilt after a transform change).
  std::optional<PickHit> pick(const Ray& ray, float max_distance_mm = 1e30f);
  /// Many rays at once (benchmarks, batch jobs); `threads` <= 0 uses all cores.
  std::vector<std::optional<PickHit>> pick_many(const std::vector<Ray>& rays, int threads = 1);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace og
