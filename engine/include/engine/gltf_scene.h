#pragma once
// A glTF 2.0 binary scene (.glb) of several meshes: named meshes with a colour each, a tree of
// named nodes with their own transforms, and keyframe animations of node translations and
// rotations. It knows nothing of what the meshes are; units and axes are the caller's choice
// (glTF itself is y-up and in metres: a caller with other data puts the conversion on a root node).
//
// The file holds one buffer: per mesh its float positions (accessor min/max set, as glTF asks),
// float normals when the mesh has them and uint32 indices; then per animation its float key times
// and float translation (VEC3) and rotation (VEC4, x y z w) outputs. One material per mesh
// (metallic 0, roughness 0.7, base colour = the mesh's rgba; alpha < 1 gives alphaMode BLEND).
// Written through tinygltf and og::write_file_atomic.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <utility>
#include <vector>

#include "engine/mesh.h"

namespace og {

/// One mesh of a scene. The vertex data are written as they are (in the mesh's own unit).
struct GltfSceneMesh {
  std::string name;
  const Mesh* mesh = nullptr;                       ///< not owned; non-null, at least one triangle
  Eigen::Vector4f rgba{0.8f, 0.8f, 0.8f, 1.0f};     ///< base colour factor (linear), each in [0, 1]
};

/// A node. Its local transform is T_parent_node = translate(translation) * rotation * scale(scale).
struct GltfSceneNode {
  std::string name;
  int parent = -1;  ///< index of an earlier node (parents come first), or -1 for a root of the scene
  int mesh = -1;    ///< index into GltfScene::meshes, or -1 for a node without a mesh
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  ///< unit (within 1e-6)
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();               ///< each finite and non-zero
};

/// The keyframes of one node: its translation and/or rotation at each of the animation's times.
struct GltfNodeKeyframes {
  int node = 0;                                ///< index into GltfScene::nodes
  std::vector<Eigen::Vector3d> translations;   ///< one per key time, or empty (not animated)
  std::vector<Eigen::Quaterniond> rotations;   ///< one per key time (unit), or empty (not animated)
};

/// A keyframe animation: LINEAR samplers (viewers interpolate translations linearly and slerp
/// rotations), one per animated property of each node.
struct GltfAnimation {
  std::string name;
  std::vector<double> times_s;              ///< at least 2, finite, >= 0, strictly increasing
  std::vector<GltfNodeKeyframes> channels;  ///< each node at most once
};

/// What write_gltf_scene() writes.
struct GltfScene {
  std::vector<GltfSceneMesh> meshes;
  std::vector<GltfSceneNode> nodes;
  std::vector<GltfAnimation> animations;
  /// Key/value strings recorded in the file's asset.extras (e.g. {"units", "mm"}).
  std::vector<std::pair<std::string, std::string>> asset_extras;
};

/// A node's local transform T_parent_node as a 4x4 matrix (translation * rotation * scale).
Eigen::Matrix4d gltf_node_matrix(const GltfSceneNode& node);

/// Writes `scene` as a .glb at `path`, atomically (see engine/file_io.h). Throws og::ArgumentError
/// naming the path and the offending mesh, node or animation when the scene is inconsistent (an
/// index out of range, a parent that does not come first, a null or empty mesh, a mesh with
/// out-of-range indices or a wrong number of normals, a non-finite or non-unit value, key times not
/// increasing, keyframe counts that differ from the key times, a node animated twice), and
/// og::IoError(path, problem) when the file cannot be written.
void write_gltf_scene(const GltfScene& scene, const std::string& path);

}  // namespace og
